"""Issue 11's planner items: privileged info, a fallback that keeps clearance, warnings when it
happens, a time budget for the whole call, preferred speed 0, and bad arguments refused."""

from __future__ import annotations

import logging
import math
import re
import time
import warnings

import casadi as ca
import crowdnav.sim
import numpy as np
import pytest
from crowdnav.experiments.bench_planner import bench_planner, planner_episode
from crowdnav.experiments.demo import run_demo
from crowdnav.planners import PlannerConfig, make_planner
from crowdnav.planners.solver import DeadlineStop
from crowdnav.planners.warm_start import keeps_clearance
from crowdnav.robot import UnicycleLimits
from crowdnav.sim.geometry import point_segment_distance
from crowdnav.sim.metrics import episode_metrics

import bilevel as bl

LIM = UnicycleLimits()
DT = 0.25
MOVING = 0.05
"""A robot step faster than this (m/s) counts as the robot moving (the issue's threshold)."""


def _env(humans=3):
    return crowdnav.sim.CrowdNavEnv("doorway", humans=humans, split="test")


def moving_contacts(record) -> list[tuple[int, str]]:
    """Steps where the robot moves faster than MOVING and its own move ends in contact with a
    human (surfaces overlap) or a wall (as `metrics.wall_contact_mask`): the contact is closer
    after the robot's move than it would be had the robot stayed, so a human walking into a
    standing or retreating robot does not count."""
    rec = record.without_head_start()
    P, H, r = rec.robot_positions, rec.human_positions, rec.robot_radius
    out = []
    for k in range(1, P.shape[0]):
        if np.linalg.norm(P[k] - P[k - 1]) / rec.dt <= MOVING:
            continue
        gap = np.linalg.norm(H[k] - P[k], axis=1) - r - rec.human_radii
        stayed = np.linalg.norm(H[k] - P[k - 1], axis=1) - r - rec.human_radii
        if np.any((gap < 0) & (gap < stayed)):
            out.append((k, "human"))
        if rec.obstacles.size:
            wall, wall_stayed = point_segment_distance(P[k - 1:k + 1][::-1], rec.obstacles) - r
            if np.any((wall <= 1e-6) & (wall < wall_stayed)):
                out.append((k, "wall"))
    return out


# --- 1. privileged info -----------------------------------------------------------------------
def test_sicnav_p_without_privileged_info_raises_naming_what_is_missing():
    env = _env()
    obs, info = env.reset(options={"scenario": 0})
    planner = make_planner("sicnav-p")
    with pytest.raises(ValueError, match=r"missing: human goals .*and preferred speeds"):
        planner(obs)
    with pytest.raises(ValueError, match=r"missing: preferred speeds \(info\['human_pref"):
        planner(obs, {"human_goals": info["human_goals"]})
    with pytest.raises(ValueError, match=r"human_goals must be 3 finite .* got \[1.0, 2.0\]"):
        planner.plan(obs, [1.0, 2.0], info["human_preferred_speeds"])
    with pytest.raises(ValueError, match=r"human_speeds .* >= 0.* got \[-1.0, 1.0, 1.0\]"):
        planner.plan(obs, info["human_goals"], [-1.0, 1.0, 1.0])
    # SICNav-np and MPC-CVMM need none of it
    make_planner("sicnav-np")(obs)
    make_planner("mpc-cvmm")(obs)


def test_missing_privileged_estimate_plans_as_sicnav_np():
    env = _env()
    obs, _ = env.reset(options={"scenario": 0})
    estimated = make_planner("sicnav-p", missing_privileged="estimate")
    estimated(obs)
    np_planner = make_planner("sicnav-np")
    np_planner(obs)
    np.testing.assert_allclose(estimated.last.controls, np_planner.last.controls, atol=1e-9)
    with pytest.raises(ValueError, match=r"missing_privileged must be one of .* got 'guess'"):
        PlannerConfig(missing_privileged="guess")


# --- 2. the fallback cascade keeps clearance ---------------------------------------------------
def _plan(controls, x0=(0.0, 0.0, 0.0)):
    """Robot states (T + 1, 3) of controls (T, 2) by the model's discretisation."""
    X = [np.array(x0, float)]
    for v, w in controls:
        th = X[-1][2] + DT * w
        X.append(np.array([X[-1][0] + DT * v * math.cos(th), X[-1][1] + DT * v * math.sin(th),
                           th]))
    return np.array(X)


def test_keeps_clearance_refuses_moves_into_humans_and_walls_but_not_backing_off():
    U = np.array([[0.5, 0.0]] * 4)  # 0.125 m, then braking: 0.031 m, then standing
    X = _plan(U)
    no_wall = np.zeros((0, 2, 2))
    far = np.array([[[5.0, 5.0]] * 5])
    check = lambda U, X, H, segs=no_wall: keeps_clearance(  # noqa: E731
        U, X, H, [0.3], segs, 0.25, 0.03, LIM, DT)
    assert check(U, X, far)
    # a standing human needs 0.58 m between the centres
    assert check(U, X, np.array([[[0.74, 0.0]] * 5]))  # stops at 0.156: 0.584 left
    assert not check(U, X, np.array([[[0.70, 0.0]] * 5]))  # 0.575 after the first step
    assert not check(U, X, np.array([[[0.72, 0.0]] * 5]))  # 0.595, then 0.564 braking
    # a wall 0.65 m ahead (0.28 m needed): at 0.9 m/s the first step (0.225 m) and the next
    # (0.356 m) are clear, the third (0.394 m) is not; at 0.5 m/s the robot stops in time
    wall = np.array([[[0.65, -1.0], [0.65, 1.0]]])
    fast = np.array([[0.9, 0.0]] * 4)
    assert not check(fast, _plan(fast), far, wall)
    assert check(U, X, far, wall)
    # a human already inside the margin: standing still, or backing off, is allowed
    close = np.array([[[0.57, 0.0]] * 5])
    stand = np.zeros((4, 2))
    assert check(stand, _plan(stand), close)
    back = np.array([[-0.1, 0.0]] * 4)
    assert check(back, _plan(back), close)
    assert not check(U, X, close)


FORCED_FAILURE_SCENES_SHORT = (0, 7, 15)
"""The issue's scenes 0 and 7, and scene 15, where the ORCA warm start, used unchecked, drove
the robot into a human for 3 steps (docs/planner.md)."""


def _forced_failure_episodes(scenes):
    env = _env()
    planner = make_planner("sicnav-p", force="failure")
    contacts, metrics = {}, []
    for s in scenes:
        results, record = planner_episode(planner, env, s, None)
        assert all(r.branch != "solver" and np.all(np.isfinite(r.command)) for r in results)
        contacts[s] = moving_contacts(record)
        metrics.append(episode_metrics(record))
    return contacts, metrics


def test_forced_failure_never_moves_into_contact_short():
    contacts, _ = _forced_failure_episodes(FORCED_FAILURE_SCENES_SHORT)
    assert contacts == {s: [] for s in FORCED_FAILURE_SCENES_SHORT}


@pytest.mark.slow
def test_forced_failure_never_moves_into_contact_twenty_scenes():
    """The issue's measured goal: doorway test scenes 0-19, N = 3, every solve forced to fail:
    no step where the robot moves (> 0.05 m/s) into contact with a human or a wall."""
    contacts, _ = _forced_failure_episodes(range(20))
    assert contacts == {s: [] for s in range(20)}


def test_moving_contacts_counts_the_robots_moves_only():
    """The metric of the two tests above, on a record it must flag (the robot driving into a
    standing human) and on one it must not (the same human walking into a standing robot)."""
    from crowdnav.sim.record import EpisodeRecord

    robot = np.array([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0]])
    human = np.array([[[0.9, 0.0]], [[0.9, 0.0]], [[0.9, 0.0]]])

    def record(robot, human):
        return EpisodeRecord(dt=DT, robot_radius=0.25, robot_goal=np.array([5.0, 0.0]),
                             robot_positions=robot, robot_headings=np.zeros(3),
                             robot_velocities=np.zeros((3, 2)), robot_controls=np.zeros((2, 2)),
                             human_radii=np.array([0.3]), human_positions=human,
                             human_velocities=np.zeros((3, 1, 2)), obstacles=np.zeros((0, 2, 2)))

    assert moving_contacts(record(robot, human)) == [(2, "human")]
    still = np.zeros((3, 2))
    walking = np.array([[[0.9, 0.0]], [[0.7, 0.0]], [[0.5, 0.0]]])
    assert moving_contacts(record(still, walking)) == []


# --- 3. say it when it happens -----------------------------------------------------------------
def _warnings(caplog, text):
    return [r for r in caplog.records if r.levelno == logging.WARNING and text in r.message]


def test_fallback_warned_once_per_episode(caplog):
    env = _env()
    planner = make_planner("sicnav-p", force="failure")
    with caplog.at_level(logging.WARNING, logger="crowdnav.planners.sicnav"):
        planner_episode(planner, env, 0, 4)
        assert len(_warnings(caplog, "runs on its fallback")) == 1
        planner_episode(planner, env, 1, 4)  # reset() re-arms it
        assert len(_warnings(caplog, "runs on its fallback")) == 2
    assert not _warnings(caplog, "time_budget")


def test_time_budget_below_the_solve_time_warned_once(caplog):
    env = _env()
    planner = make_planner("sicnav-p", time_budget=1e-6)  # below any warm start, let alone solve
    with caplog.at_level(logging.WARNING, logger="crowdnav.planners.sicnav"):
        results, _ = planner_episode(planner, env, 0, 3)
    assert all(r.branch != "solver" and r.info["budget_hit"] for r in results)
    assert all(r.status == "deadline: not started" for r in results)  # no solve started late
    (w,) = _warnings(caplog, "time_budget = 1e-06 s is below the solve time")
    assert "warned once per episode" in w.message


def test_bench_planner_counts_fallbacks():
    out = bench_planner("sicnav-p", 3, 4, 1, max_steps=3, baseline_solves=0, force="failure")
    assert out["fallbacks"] == out["solves"] == 3
    assert out["branches"]["solver"] == 0
    assert sum(out["branches"].values()) == 3 and out["budget_hits"] == 0


# --- 4. the time budget caps the whole call ----------------------------------------------------
def test_deadline_stop_ends_ipopt_at_its_deadline():
    x = ca.SX.sym("x", 3)
    stop = DeadlineStop()
    solver = ca.nlpsol("s", "ipopt", {"x": x, "f": ca.sumsqr(x - 1) + ca.sum1(ca.exp(x))},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                        "iteration_callback": stop})
    solver(x0=np.zeros(3))
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    with stop.until(time.perf_counter() - 1.0):  # a deadline already past
        solver(x0=np.zeros(3))
    assert solver.stats()["return_status"] == "User_Requested_Stop"
    assert solver.stats()["iter_count"] == 0 and stop.deadline is None


@pytest.mark.parametrize("solve_mode", ["mpcc", "realtime", "implicit"])
def test_every_solve_gets_the_calls_deadline(monkeypatch, solve_mode):
    """Each solve of the chain is handed start + budget (not a budget of its own), and IPOPT's
    stop callback holds the same deadline while it runs."""
    seen, stops = [], []

    def spy(cls, name):
        real = getattr(cls, name)

        def wrapped(self, *args, deadline=None, **kwargs):
            seen.append((f"{cls.__name__}.{name}", deadline))
            return real(self, *args, deadline=deadline, **kwargs)
        monkeypatch.setattr(cls, name, wrapped)

    for name in ("solve", "solve_active_set", "solve_realtime"):
        spy(bl.MPCCSolver, name)
    spy(bl.ImplicitSolver, "solve")
    real_until = DeadlineStop.until

    def until(self, deadline):
        stops.append(deadline)
        return real_until(self, deadline)
    monkeypatch.setattr(DeadlineStop, "until", until)
    budget = 5.0
    env = _env()
    planner = make_planner("sicnav-p", time_budget=budget, solve_mode=solve_mode,
                           fallback_solve=True)
    obs, info = env.reset(options={"scenario": 0})
    planner(obs, info)  # builds the structure (inside the call: it may take the budget)
    planner.reset()
    for _ in range(3):
        seen.clear()
        stops.clear()
        a = planner(obs, info)
        res = planner.last
        assert seen, "no solve ran"
        deadline = res.info["call_start"] + budget
        assert res.info["deadline"] == deadline
        assert [d for _, d in seen] == [deadline] * len(seen)
        # the IPOPT solves (not the real-time or implicit iterations) run under the stop
        # callback
        ipopt = ("MPCCSolver.solve", "MPCCSolver.solve_active_set")
        assert stops == [deadline] * sum(name in ipopt for name, _ in seen)
        obs, *_, info = env.step(a)


def test_a_late_answer_is_not_used(monkeypatch, caplog):
    """A solve that answers after the deadline (made late here by waiting for the deadline to
    pass) is not used: the call falls back, says so, and warns about the budget."""
    def made_late(real):
        def late(self, *args, deadline=None, **kwargs):
            r = real(self, *args, **kwargs)  # the real answer, without a deadline
            while deadline is not None and time.perf_counter() <= deadline:
                pass
            return r
        return late
    for name in ("solve", "solve_realtime"):  # the penalty MPCC and the real-time mode
        monkeypatch.setattr(bl.MPCCSolver, name, made_late(getattr(bl.MPCCSolver, name)))
    monkeypatch.setattr(DeadlineStop, "eval", lambda self, arg: [0])  # let IPOPT finish
    env = _env()
    obs, info = env.reset(options={"scenario": 0})
    on_time = make_planner("sicnav-p", solve_mode="realtime", fallback_solve=False)
    on_time(obs, info)
    assert on_time.last.branch == "solver"
    planner = make_planner("sicnav-p", solve_mode="realtime", time_budget=0.5,
                           fallback_solve=False)
    planner(obs, info)  # builds this budget's structure (in the call, so it takes the budget)
    planner.reset()
    with caplog.at_level(logging.WARNING, logger="crowdnav.planners.sicnav"):
        planner(obs, info)
    res = planner.last
    assert res.info["late"] and res.info["budget_hit"] and res.converged
    assert res.branch != "solver"
    assert _warnings(caplog, "time_budget = 0.5 s is below the solve time")


# --- 5. preferred speed 0 ----------------------------------------------------------------------
def test_preferred_speed_zero_gives_a_finite_plan_without_warnings():
    """Humans with preferred (and so maximum) speed 0 stand still: the planner predicts them
    standing (an ORCA lower level with a zero speed disc has no KKT point when a row binds, and
    the planner braked every step of this episode) and plans around them."""
    env = _env()
    obs, info = env.reset(options={"scenario": 0})
    planner = make_planner("sicnav-p", solve_mode="realtime", human_pref_rule="relax")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(6):
            res = planner.plan(obs, info["human_goals"], np.zeros(3))
            assert np.all(np.isfinite(res.command)) and np.all(np.isfinite(res.plan))
            assert res.branch == "solver", res.status
            here = np.asarray(obs["human_positions"])[:, None, :]
            np.testing.assert_allclose(res.predictions, np.broadcast_to(here, (3, 4, 2)))
            obs, *_, info = env.step(res.command)


# --- 6. bad arguments --------------------------------------------------------------------------
@pytest.mark.parametrize("field, value, expected", [
    ("horizon", True, "an integer >= 1"), ("max_iter", False, "an integer >= 1"),
    ("interactive_neighbours", True, "None or an integer >= 0"),
    ("realtime_iterations", True, "None or an integer >= 1"), ("dt", True, "a finite number > 0"),
    ("human_margin", False, "a finite number >= 0"),
    ("time_budget", True, "None or a finite number of seconds > 0"),
    ("sigma", (True,), "a non-empty tuple of finite numbers >= 0"),
    ("certify", "no", "True or False"),
    ("horizon", 2.0, "an integer >= 1"),
])
def test_planner_config_refuses_bools_for_numbers(field, value, expected):
    message = f"PlannerConfig.{field} must be {expected}, got {value!r}"
    with pytest.raises(ValueError, match=re.escape(message)):
        PlannerConfig(**{field: value})


def test_bench_planner_and_run_demo_refuse_zero_steps_or_episodes(tmp_path):
    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got 0"):
        bench_planner(episodes=0)
    with pytest.raises(ValueError, match="humans must be an integer >= 1, got True"):
        bench_planner(humans=True)
    with pytest.raises(ValueError, match="max_steps must be an integer >= 1, got 0"):
        run_demo(tmp_path / "demo", max_steps=0)
    assert not (tmp_path / "demo").exists()
    with pytest.raises(ValueError, match="max_steps must be None or an integer >= 1, got 0"):
        planner_episode(make_planner("sicnav-np"), _env(), 0, 0)


def test_other_numbers_refuse_bools():
    """The same mistake elsewhere: robot limits and simulator fields read True as 1."""
    with pytest.raises(ValueError, match="v_max must be a finite number, got True"):
        UnicycleLimits(v_max=True)
    with pytest.raises(ValueError, match="dt must be a number, got True"):
        crowdnav.sim.SimConfig(dt=True)
