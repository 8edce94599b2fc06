"""The Policy protocol, its adapters and the registry; every cheap policy on doorway scenes."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from crowdnav.planners import PRESETS
from crowdnav.policies import (
    BASELINES,
    PLANNERS,
    POLICY_NAMES,
    RL_POLICIES,
    TRIVIAL,
    FunctionPolicy,
    PlannerPolicy,
    Policy,
    PolicyError,
    as_policy,
    make_policy,
)
from crowdnav.robot import UnicycleLimits
from crowdnav.sim.errors import ConfigError

from .helpers import doorway_actions, observation

try:  # the RL baselines need the [rl] extra
    import stable_baselines3  # noqa: F401
    import torch  # noqa: F401

    CHEAP = BASELINES + TRIVIAL
except ImportError:
    CHEAP = tuple(b for b in BASELINES if b not in RL_POLICIES) + TRIVIAL
LIMITS = UnicycleLimits()


def test_registry_names_cover_planners_baselines_and_trivial_policies():
    assert set(POLICY_NAMES) == set(PLANNERS) | set(BASELINES) | set(TRIVIAL)
    assert set(PLANNERS) == set(PRESETS)
    assert {"orca", "dwa", "sicnav-p", "sicnav-np", "mpc-cvmm", "go_straight"} <= set(POLICY_NAMES)


def test_unknown_policy_name_is_named_in_the_error():
    with pytest.raises(ConfigError, match="'ppo'"):
        make_policy("ppo")
    with pytest.raises(ConfigError, match="takes no options"):
        make_policy("stand_still", speed=1.0)


def test_planner_factory_builds_a_planner_that_is_a_policy():
    from crowdnav.planners import SICNavPlanner

    policy = make_policy("mpc-cvmm", horizon=3)
    assert isinstance(policy, SICNavPlanner) and isinstance(policy, Policy)
    assert policy.config.horizon == 3 and policy.name == "mpc-cvmm"
    assert as_policy(policy) is policy  # no adapter needed
    assert policy.annotations() == {}  # nothing planned yet


class _FakePlanner:
    """Records its calls: proves the adapter forwards obs, privileged input and reset."""

    def __init__(self, answer):
        self.answer, self.calls, self.resets, self.last = answer, [], 0, None

    def reset(self):
        self.resets += 1

    def __call__(self, obs, info=None):
        self.calls.append((obs, info))
        self.last = ("plan", len(self.calls))
        return self.answer


def test_planner_adapter_forwards_and_checks_the_command():
    fake = _FakePlanner(np.array([0.3, -0.2]))
    policy = as_policy(fake)
    assert isinstance(policy, PlannerPolicy)
    policy.reset()
    obs, info = observation(), {"human_goals": np.zeros((0, 2))}
    assert policy.act(obs, info) == (0.3, -0.2)
    assert fake.resets == 1 and fake.calls[0][1] is info and policy.last == ("plan", 1)
    fake.answer = np.array([np.nan, 0.0])
    with pytest.raises(PolicyError, match="nan"):
        policy.act(obs, info)


def test_function_adapter_and_policy_passthrough():
    policy = as_policy(lambda obs: [0.1, 0.2], name="const")
    assert isinstance(policy, FunctionPolicy) and policy.act(observation()) == (0.1, 0.2)
    dwa = make_policy("dwa")
    assert as_policy(dwa) is dwa
    with pytest.raises(TypeError, match="not a policy"):
        as_policy(3)


@pytest.mark.parametrize("name", ["orca", "dwa"])
@pytest.mark.parametrize("key", ["robot_position", "human_velocities", "robot_command"])
def test_non_finite_observation_is_refused_naming_the_field(name, key):
    obs = observation(humans=[(2.0, 0.0)])
    obs[key] = np.full_like(obs[key], np.nan)
    with pytest.raises(PolicyError, match=key):
        make_policy(name).act(obs)


@pytest.mark.parametrize("name", ["orca", "dwa"])
def test_missing_observation_key_is_named(name):
    obs = observation()
    del obs["robot_goal"]
    with pytest.raises(PolicyError, match="robot_goal"):
        make_policy(name).act(obs)


@pytest.mark.parametrize("name", CHEAP)
@pytest.mark.parametrize("scenario", [0, 7, 23])
def test_actions_finite_within_limits_and_deterministic(name, scenario):
    first, _ = doorway_actions(make_policy(name), scenario)
    again, _ = doorway_actions(make_policy(name), scenario)
    assert np.all(np.isfinite(first))
    assert np.all(first[:, 0] >= LIMITS.v_min - 1e-12) and np.all(first[:, 0] <= LIMITS.v_max)
    assert np.all(np.abs(first[:, 1]) <= LIMITS.w_max)
    np.testing.assert_array_equal(first, again)


@pytest.mark.parametrize("name", ["orca", "dwa"])
@pytest.mark.parametrize("n", [0, 40])
def test_zero_and_many_humans(name, n):
    rng = np.random.default_rng(n)
    humans = rng.uniform(-4.0, 4.0, (n, 2))
    humans = humans[np.linalg.norm(humans, axis=1) > 1.0]
    obs = observation(command=(0.5, 0.1), humans=humans,
                      human_velocities=rng.uniform(-1, 1, humans.shape))
    v, w = make_policy(name).act(obs)
    assert np.isfinite(v) and np.isfinite(w)
    assert LIMITS.v_min <= v <= LIMITS.v_max and abs(w) <= LIMITS.w_max


@pytest.mark.parametrize("name", RL_POLICIES)
def test_rl_policies_without_torch_say_to_install_the_extra(name, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now fails
    with pytest.raises(ConfigError, match=r"needs PyTorch.*\[rl\]"):
        make_policy(name)


def test_cli_train_without_torch_exits_2(monkeypatch, capsys):
    from crowdnav.cli import main

    monkeypatch.setitem(sys.modules, "torch", None)
    assert main(["train", "--policy", "sarl", "--humans", "3"]) == 2
    assert '.[rl]' in capsys.readouterr().err
