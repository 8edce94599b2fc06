"""Unit tests of the planner's parts on one real doorway call: the declared model (dynamics,
constant-velocity humans, index maps), the ORCA warm start, and the solve order each
``solve_mode`` configures."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from crowdnav.planners import make_planner
from crowdnav.planners.warm_start import certify


def _call(**cfg):
    env = gym.make("crowdnav/Doorway-v0", humans=3, split="test")
    obs, info = env.reset(options={"scenario": 0})
    planner = make_planner("sicnav-p", **cfg)
    planner(obs, info)
    res = planner.last
    built, p, w0 = res.info["instance"]
    return planner, res, built, p, w0


@pytest.fixture(scope="module")
def call():
    return _call()


def test_filled_states_follow_the_unicycle_dynamics(call):
    _, _, built, p, w0 = call
    m = built.model
    T, dt = m.key.horizon, m.cfg.dt
    w = w0.copy()
    controls = np.array([[0.3, 0.2], [0.5, -0.1], [0.6, 0.0], [0.4, 0.3]])[:T]
    w[m.u_index] = controls.ravel()
    m.fill_lifted(w, p, passes=T)
    U, X, _ = m.unpack(w, p)
    np.testing.assert_array_equal(U, controls)
    np.testing.assert_allclose(X[0], m.layout.robot_state(p)[:3])
    for t in range(T):  # heading first, then the move along the new heading
        th = X[t, 2] + dt * U[t, 1]
        np.testing.assert_allclose(X[t + 1], [X[t, 0] + dt * U[t, 0] * np.cos(th),
                                              X[t, 1] + dt * U[t, 0] * np.sin(th), th],
                                   atol=1e-12)


def test_constant_velocity_humans_move_straight():
    _, res, built, p, w0 = _call(interactive_neighbours=1)
    m = built.model
    assert m.key.n_orca == 1 and m.key.n_cv == 2
    _, _, H = m.unpack(w0, p)
    scene = res.info["scene"]
    for j in (1, 2):  # model order: the ORCA human first
        t = np.arange(m.key.horizon + 1)[:, None] * m.cfg.dt
        np.testing.assert_allclose(H[j], scene.human_p[j] + t * scene.human_v[j], atol=1e-12)


def test_index_maps_cover_the_decision_vector_once(call):
    _, _, built, _, _ = call
    m = built.model
    named = np.concatenate([m.u_index, m.slack_index,
                            *[i for row in m.velocity_index for i in row]])
    assert len(np.unique(named)) == named.size  # no position claimed twice
    assert named.max() < m.n_w and m.u_index.size == 2 * m.key.horizon
    assert m.slack_index.size == m.n_sh + m.n_so


def test_warm_start_is_feasible_and_predicts_by_relaxed_orca(call):
    _, res, built, p, w0 = call
    m, lim = built.model, built.model.limits
    U, X, H = m.unpack(w0, p)
    assert np.all(U[:, 0] >= lim.v_min - 1e-12) and np.all(U[:, 0] <= lim.v_max + 1e-12)
    assert np.all(np.abs(U[:, 1]) <= lim.w_max + 1e-12)
    _, violation, complementarity = built.nlp.evaluate(w0, p)
    assert violation <= 1e-5 and complementarity <= 1e-5  # feasible for the MPCC
    assert certify(m, w0, p, res.info["scene"]) <= 1e-6  # humans: the numeric relaxed ORCA


@pytest.mark.parametrize("mode,first", [("realtime", "realtime"), ("active_set", "active_set"),
                                        ("mpcc", "mpcc")])
def test_solve_mode_chooses_the_first_solve(mode, first):
    _, res, _, _, _ = _call(solve_mode=mode)
    assert res.branch == "solver"
    assert res.status.split(":")[0] == first  # answered by the configured first solve
