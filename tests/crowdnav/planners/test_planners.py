"""SICNav planner tests: qualitative scenarios, fallback cascade, certificates, limits."""

from __future__ import annotations

import math

import crowdnav.sim  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from crowdnav.experiments.bench_planner import planner_episode
from crowdnav.planners import BRANCHES, SICNavPlanner, make_planner
from crowdnav.planners.warm_start import certify
from crowdnav.robot import UnicycleLimits
from crowdnav.sim.metrics import episode_metrics, summarize

LIM = UnicycleLimits()
DT = 0.25


def _env(scenario_set=None, humans=3):
    if scenario_set:
        return gym.make("crowdnav/Doorway-v0", humans=humans, scenario_set=scenario_set)
    return gym.make("crowdnav/Doorway-v0", humans=humans, split="test")


def _check_limits(results, v0=0.0):
    v_prev = v0
    for r in results:
        v, w = r.command
        assert np.all(np.isfinite(r.command))
        assert r.branch in BRANCHES
        lo, hi = LIM.velocity_bounds(v_prev, DT)
        assert lo - 1e-9 <= v <= hi + 1e-9
        assert abs(w) <= LIM.w_max + 1e-9
        v_prev = v


def _episode(name, scenario_set, max_steps, **cfg):
    env = _env(scenario_set)
    planner = make_planner(name, **cfg)
    results, record = planner_episode(planner, env, 0, max_steps)
    return results, episode_metrics(record), record.meta["terminated"]


def test_blocked_goal_sicnav_p_reaches_goal():
    results, m, terminated = _episode("sicnav-p", "blocked-goal", 70)
    _check_limits(results)
    assert terminated and m.success
    assert m.collision_steps == 0
    assert np.mean([r.branch == "solver" for r in results]) > 0.5


@pytest.mark.parametrize("solve_mode", ["mpcc", "active_set", "realtime"])
def test_doorway_blocked_sicnav_p_reaches_goal(solve_mode):
    """What our runs show (docs/planner.md): the robot waits beside the door and passes after
    the walkers without contact (19 steps by default, 22 with the active-set solve first).
    The penalty MPCC alone (no second solve) brushed a walker for one step; before the route
    carrot (through the door, not to its centre) the robot deadlocked in the doorway."""
    results, m, terminated = _episode("sicnav-p", "doorway-blocked", 70, solve_mode=solve_mode)
    _check_limits(results)
    assert terminated and m.success
    assert m.collision_steps == 0


def test_realtime_mode_answers_by_its_iterations_and_certifies_them():
    """N = 3 doorway test scene 0: most calls are answered by the real-time iterations (the
    IPOPT branch solve is only the fallback); every answer passes the certificate; the
    iterations' own stats are reported for every call that ran them, answered or not."""
    env = _env(humans=3)
    planner = make_planner("sicnav-p", solve_mode="realtime")
    cfg = planner.config
    results, _ = planner_episode(planner, env, 0, 25)
    _check_limits(results)
    by = [r.status.split(":")[0] for r in results if r.branch == "solver"]
    assert by.count("realtime") >= 0.6 * len(results), by
    cap = cfg.iterations * (1 + cfg.active_set_rounds)
    for r in results:
        if r.branch == "solver":
            assert r.certified
        st = r.info["realtime_stats"]
        assert st, "every call ran the real-time iterations first"
        assert 1 <= st["iterations"] <= cap
        if r.status.startswith("realtime"):  # answered by them: converged, feasible
            assert st["converged"] and st["primal_residual"] <= cfg.tol
        else:  # they did not converge, and the fallback solve answered
            assert not st["converged"]


@pytest.mark.parametrize("scenario_set", ["blocked-goal", "doorway-blocked"])
def test_mpc_cvmm_runs_and_is_reported(scenario_set):
    results, m, terminated = _episode("mpc-cvmm", scenario_set, 40)
    _check_limits(results)
    assert all(r.predictions.shape == (3, 4, 2) for r in results)
    # What our runs show (docs/planner.md): unlike the paper's Figs. 5 and 6, MPC-CVMM gets
    # through both (blocked-goal in 18 steps, doorway-blocked in 22, no contact): our humans
    # are ORCA agents that yield to the robot's actual motion, so constant-velocity planning
    # is not punished by a human who holds its line.
    assert terminated and m.success
    assert m.collision_steps == 0


@pytest.mark.parametrize("force", ["failure", "timeout"])
def test_forced_failures_brake_safely_and_episode_continues(force):
    env = _env()
    planner = make_planner("sicnav-p", force=force)
    results, _ = planner_episode(planner, env, 0, 12)
    assert len(results) == 12  # the episode went on
    assert all(r.branch != "solver" for r in results)
    _check_limits(results)


def test_tiny_time_budget_starts_no_solve_and_falls_back():
    """A budget the warm start alone uses up: no solve starts past the deadline (IPOPT cut short
    mid-solve is test_safety.py's), and every call still answers within the limits."""
    env = _env()
    planner = make_planner("sicnav-p", time_budget=1e-3)
    results, _ = planner_episode(planner, env, 0, 4)
    assert len(results) == 4
    assert all(r.branch in ("warm_start", "shifted", "brake") for r in results)
    assert all(r.status == "deadline: not started" for r in results), [r.status for r in results]
    _check_limits(results)


def test_warm_start_failure_falls_to_shifted_then_brake(monkeypatch):
    env = _env()
    planner = make_planner("sicnav-p")
    obs, info = env.reset(options={"scenario": 0})
    for _ in range(3):  # a few normal steps so that a previous plan exists
        a = planner(obs, info)
        obs, *_, info = env.step(a)
    planner.config = planner.config.with_(force="failure")
    from crowdnav.planners import sicnav

    real_run = sicnav.Rollout.run

    def broken(self, p, scene, controls=None):
        w = real_run(self, p, scene, controls)
        if controls is None:
            w[:] = np.nan  # the ORCA warm start is broken
        return w

    monkeypatch.setattr(sicnav.Rollout, "run", broken)
    a = planner(obs, info)
    assert planner.last.branch == "shifted"
    obs, *_, info = env.step(a)

    def all_broken(self, p, scene, controls=None):
        return np.full(self.model.n_w, np.nan)

    monkeypatch.setattr(sicnav.Rollout, "run", all_broken)
    v_prev = float(obs["robot_command"][0])
    a = planner(obs, info)
    assert planner.last.branch == "brake"
    assert a[0] == pytest.approx(max(0.0, v_prev - LIM.deceleration * DT))
    env.step(a)


def test_certificates_predictions_are_relaxed_orca_argmins():
    env = _env(humans=3)
    planner = make_planner("sicnav-p", certify=False)
    checked = 0
    for scenario in (1, 2):
        planner.reset()
        obs, info = env.reset(options={"scenario": scenario})
        for _ in range(6):
            a = planner(obs, info)
            r = planner.last
            b, p, _w0 = r.info["instance"]
            if r.branch == "solver":
                # independent numeric relaxed ORCA (RVO2 line construction) at the predicted
                # states of the accepted plan
                dev = certify(b.model, r.info["w"], p, r.info["scene"])
                assert dev <= 1e-3
                checked += 1
            obs, *_, info = env.step(a)
    assert checked >= 6


def test_planner_never_returns_nan_on_bad_input():
    env = _env()
    obs, info = env.reset(options={"scenario": 0})
    planner = SICNavPlanner("sicnav-p")
    bad = dict(obs)
    bad["human_positions"] = np.full_like(obs["human_positions"], np.nan)
    a = planner(bad, info)
    assert np.all(np.isfinite(a)) and planner.last.branch == "brake"


def test_structure_cache_reused():
    env = _env()
    planner = make_planner("sicnav-np")
    obs, info = env.reset(options={"scenario": 0})
    planner(obs, info)
    d1 = planner.last.info["structure"]
    obs, *_ = env.step(planner.last.command)
    planner(obs, info)
    assert planner.last.info["structure"] == d1
    assert planner.last.info["start"] in ("warm_start", "shifted")


def _summary(name, humans, count, family="doorway"):
    env = crowdnav.sim.CrowdNavEnv(family, humans=humans, split="test")
    planner = make_planner(name)
    metrics = []
    for s in range(count):
        _, record = planner_episode(planner, env, s, None)
        metrics.append(episode_metrics(record))
    return summarize(metrics)


@pytest.mark.slow
def test_fifty_doorway_scenarios_n3_the_papers_ordering():
    """The paper-scenarios issue's targets on the first 50 doorway test scenes (ORCA humans):
    SICNav-p success >= 0.98, navigation time <= 4.7 s (paper 4.24 s), frozen <= 0.02, and
    faster than MPC-CVMM on the same scenes. Measured: docs/planner.md, "Doorway test split"."""
    p = _summary("sicnav-p", 3, 50)
    cv = _summary("mpc-cvmm", 3, 50)
    assert p.success_rate >= 0.98 and p.frozen_frequency <= 0.02
    assert p.mean_navigation_time <= 4.7
    assert p.mean_navigation_time < cv.mean_navigation_time
    assert p.collision_frequency <= 0.01 and not math.isnan(p.collision_frequency)


@pytest.mark.slow
def test_fifty_doorway_scenarios_n5_the_papers_ordering():
    """N = 5: SICNav-p success >= 0.98 and faster than MPC-CVMM on the first 50 test scenes."""
    p = _summary("sicnav-p", 5, 50)
    cv = _summary("mpc-cvmm", 5, 50)
    assert p.success_rate >= 0.98
    assert p.mean_navigation_time < cv.mean_navigation_time


def test_planner_works_without_gcc(monkeypatch, caplog):
    """No compiler: the kernels run in CasADi's VM, with a warning, and give the same plan."""
    from crowdnav.planners import sicnav

    import bilevel.kernels as kernels

    def no_gcc(*args, **kwargs):
        raise RuntimeError("compiling kernels failed: gcc: not found")

    env = _env()
    obs, info = env.reset(options={"scenario": 0})
    compiled = make_planner("sicnav-p")
    compiled(obs, info)
    monkeypatch.setattr(kernels, "compile_functions", no_gcc)
    monkeypatch.setattr(sicnav, "_CACHE", type(sicnav._CACHE)())  # restored afterwards
    with caplog.at_level("WARNING"):
        vm = make_planner("sicnav-p")
        vm(obs, info)
    assert any("kernel compilation failed" in r.message for r in caplog.records)
    # the default (implicit) mode's derivatives and the MPCC's evaluation fell back too
    assert vm.last.status.startswith("implicit")
    failed = {r.name for r in caplog.records if "kernel compilation failed" in r.message}
    assert {"bilevel.kernels", "bilevel.mpcc"} <= failed, failed
    assert vm.last.branch == compiled.last.branch == "solver"
    np.testing.assert_allclose(vm.last.controls, compiled.last.controls, atol=1e-8)


def test_active_set_mode_without_side_slacks_solves_the_penalty_mpcc():
    """No side slacks means no active-set solve: the planner must still solve (not brake)."""
    env = _env()
    obs, info = env.reset(options={"scenario": 0})
    planner = make_planner("sicnav-p", solve_mode="active_set", side_slacks=False)
    planner(obs, info)
    assert planner.last.branch == "solver"
    assert planner.last.status.startswith("mpcc:")


@pytest.mark.slow
def test_twenty_validation_scenes_n5_without_freezing():
    """The planner-quality issue's slow test: SICNav-p on doorway validation scenes 0-19, N = 5,
    reaches every goal and is frozen in at most 5 % of its steps (measured on scenes 0-29 with
    the then default real-time mode: success 1.00, frozen 0.035; docs/planner_quality.md)."""
    env = crowdnav.sim.CrowdNavEnv("doorway", humans=5, split="val")
    planner = make_planner("sicnav-p")
    metrics = []
    for s in range(20):
        _, record = planner_episode(planner, env, s, None)
        metrics.append(episode_metrics(record))
    summary = summarize(metrics)
    assert summary.success_rate == 1.0
    assert summary.frozen_frequency <= 0.05
