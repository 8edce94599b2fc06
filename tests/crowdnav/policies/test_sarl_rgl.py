"""SARL and RGL: the networks, the policies on random observations, the shipped weights.

Skipped as a whole without the [rl] extra (torch, stable-baselines3)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from crowdnav.policies import PolicyError, make_policy  # noqa: E402
from crowdnav.policies.rgl import RGLNetwork, RGLPolicy  # noqa: E402
from crowdnav.policies.sarl import SARLNetwork, SARLPolicy  # noqa: E402
from crowdnav.policies.training import evaluate  # noqa: E402
from crowdnav.policies.value_rl import (  # noqa: E402
    WEIGHTS_DIR,
    load_network,
    save_network,
    shipped_weights,
    transform,
)
from crowdnav.robot import UnicycleLimits  # noqa: E402
from crowdnav.sim.scenarios.doorway import doorway_walls  # noqa: E402

from .helpers import observation  # noqa: E402

LIMITS = UnicycleLimits()
KINDS = {"sarl": SARLPolicy, "rgl": RGLPolicy}
OUTCOMES = WEIGHTS_DIR / "val_outcomes.json"


def test_transform_is_the_robot_centred_unrotated_state():
    robot = torch.tensor([[1.0, 2.0, 0.3, -0.4, 0.25, 4.0, 6.0, 1.0, 0.7]])
    humans = torch.tensor([[[4.0, 6.0, -1.0, 0.5, 0.3]]])
    got = transform(robot, humans)[0, 0].tolist()
    expected = [3.0, 4.0, 1.0, 0.25, 0.3, -0.4, 3.0, 4.0, -1.0, 0.5, 0.3, 5.0, 0.55]
    assert got == pytest.approx(expected)


@pytest.mark.parametrize("net_class", [SARLNetwork, RGLNetwork])
def test_value_is_invariant_to_the_order_of_the_humans(net_class):
    torch.manual_seed(0)
    net = net_class().eval()
    state = torch.randn(4, 6, 13)
    perm = torch.tensor([3, 0, 5, 1, 4, 2])
    # the robot's own features (the first 6 of every row) are the same for all humans
    state[:, :, :6] = state[:, :1, :6]
    with torch.no_grad():
        a, b = net(state), net(state[:, perm])
    assert a.shape == (4, 1)
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)


def test_architecture_widths_of_the_original():
    sarl = SARLNetwork()
    widths = lambda seq: [m.out_features for m in seq if isinstance(m, torch.nn.Linear)]
    assert widths(sarl.mlp1) == [150, 100] and widths(sarl.mlp2) == [100, 50]
    assert widths(sarl.attention) == [100, 100, 1] and widths(sarl.mlp3) == [150, 100, 100, 1]
    assert sarl.attention[0].in_features == 200 and sarl.mlp3[0].in_features == 56
    rgl = RGLNetwork()
    assert widths(rgl.w_r) == [64, 32] and widths(rgl.w_h) == [64, 32]
    assert rgl.w_a.shape == (32, 32) and rgl.w1.shape == (32, 32) and rgl.w2.shape == (32, 32)
    assert widths(rgl.value_net) == [150, 100, 100, 1]


def test_save_and_load_round_trip_and_bad_files(tmp_path):
    torch.manual_seed(1)
    net = RGLNetwork()
    path = tmp_path / "net.pt"
    save_network(net, path, {"note": "x"})
    again = load_network(path)
    for (k, a), (_, b) in zip(net.state_dict().items(), again.state_dict().items(), strict=True):
        assert torch.equal(a, b), k
    with pytest.raises(PolicyError, match="does not exist"):
        load_network(tmp_path / "missing.pt")
    with pytest.raises(PolicyError, match="holds a rgl network"):
        SARLPolicy(weights=path)


@pytest.mark.parametrize("kind", ["sarl", "rgl"])
def test_registry_builds_the_policies_with_shipped_weights(kind):
    policy = make_policy(kind)
    assert isinstance(policy, KINDS[kind])
    for n in (3, 5):
        assert shipped_weights(kind, n).is_file()
        assert json.loads(shipped_weights(kind, n).with_suffix(".json").read_text())["seed"] == 0


# --- random observations ------------------------------------------------------------------
coords = st.floats(-3.0, 3.0, allow_nan=False)
speeds = st.floats(-1.5, 1.5, allow_nan=False)


@st.composite
def observations(draw):
    n = draw(st.integers(0, 9))
    humans = [(draw(coords), draw(coords)) for _ in range(n)]
    vels = [(draw(speeds), draw(speeds)) for _ in range(n)]
    v = draw(st.floats(LIMITS.v_min, LIMITS.v_max))
    w = draw(st.floats(-LIMITS.w_max, LIMITS.w_max))
    walls = doorway_walls()[0] if draw(st.booleans()) else ()
    return observation(position=(draw(st.floats(-0.7, 0.7)), draw(coords)),
                       heading=draw(st.floats(-math.pi, math.pi)), command=(v, w),
                       goal=(draw(coords), draw(coords)), humans=humans,
                       human_velocities=vels, obstacles=walls)


@pytest.mark.parametrize("kind", ["sarl", "rgl"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obs=observations())
def test_commands_are_finite_and_within_the_limits_reachable_in_one_step(kind, obs):
    policy = make_policy(kind)
    v, w = policy.act(obs)
    assert math.isfinite(v) and math.isfinite(w)
    v_prev, w_prev = obs["robot_command"]
    lo, hi = LIMITS.velocity_bounds(v_prev, 0.25)
    assert lo - 1e-12 <= v <= hi + 1e-12
    assert abs(w) <= LIMITS.w_max
    assert np.all(np.isfinite(policy.last_q))


@pytest.mark.parametrize("kind", ["sarl", "rgl"])
@pytest.mark.parametrize("n", [0, 40])
def test_zero_and_many_humans(kind, n):
    rng = np.random.default_rng(n)
    humans = rng.uniform(-4.0, 4.0, (n, 2))
    humans = humans[np.linalg.norm(humans, axis=1) > 1.0]
    obs = observation(command=(0.5, 0.1), humans=humans,
                      human_velocities=rng.uniform(-1, 1, humans.shape))
    v, w = make_policy(kind).act(obs)
    assert math.isfinite(v) and math.isfinite(w)
    assert LIMITS.v_min <= v <= LIMITS.v_max and abs(w) <= LIMITS.w_max


def test_non_finite_observation_is_refused():
    obs = observation(humans=[(1.0, 1.0)])
    obs["human_positions"][0, 0] = np.nan
    with pytest.raises(PolicyError, match="human_positions"):
        make_policy("sarl").act(obs)


# --- the shipped weights reproduce their recorded validation outcomes ---------------------
def _recorded():
    return json.loads(OUTCOMES.read_text())


@pytest.mark.parametrize("model", ["sarl_n3", "rgl_n3", "sarl_n5", "rgl_n5"])
def test_shipped_weights_reproduce_the_recorded_validation_outcomes(model):
    """`benchmarks/rl_weights.py outcomes` wrote these outcomes of the shipped weights on the
    first doorway validation scenes; the same weights must give exactly the same ones."""
    record = _recorded()[model]
    kind, n = model.split("_n")
    policy = make_policy(kind, weights=WEIGHTS_DIR / f"{model}.pt")
    got = evaluate(policy, int(n), record["scenarios"])
    assert len(got) == 20
    # success, collision, navigation time, collision steps and episode length, scene by scene
    assert got == record["outcomes"]
