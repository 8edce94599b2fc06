"""Metric functions on hand-made records with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.sim import EpisodeRecord, RecordEpisode, episode_metrics, summarize
from crowdnav.sim.metrics import FROZEN_SPEED

DT = 0.25
R_ROBOT = 0.25
R_HUMAN = 0.3


def make_record(robot_xy, human_xy=None, goal=(0.0, 10.0), obstacles=None):
    """Robot (T, 2) and one human (T, 2); velocities are finite differences."""
    robot_xy = np.asarray(robot_xy, dtype=float)
    t = robot_xy.shape[0]
    vel = np.vstack([np.zeros(2), np.diff(robot_xy, axis=0) / DT])
    humans = np.zeros((t, 0, 2)) if human_xy is None else np.asarray(human_xy)[:, None, :]
    radii = [] if human_xy is None else [R_HUMAN]
    return EpisodeRecord(
        dt=DT, robot_radius=R_ROBOT, robot_goal=goal, robot_positions=robot_xy,
        robot_headings=np.zeros(t), robot_velocities=vel, robot_controls=np.zeros((t - 1, 2)),
        human_radii=radii, human_positions=humans, human_velocities=np.zeros_like(humans),
        obstacles=np.zeros((0, 2, 2)) if obstacles is None else obstacles,
    )  # fmt: skip


def straight_line(steps, speed=0.5):
    return np.column_stack([np.zeros(steps + 1), speed * DT * np.arange(steps + 1)])


@pytest.mark.parametrize("k", [0, 1, 4, 7])
def test_collision_of_exactly_k_steps(k):
    robot = straight_line(20)
    human = robot + [5.0, 0.0]
    start = 6
    # overlap during steps start..start+k-1, exactly at contact distance elsewhere (no overlap)
    human[start : start + k] = robot[start : start + k] + [R_ROBOT + R_HUMAN - 0.01, 0.0]
    human[start + k] = robot[start + k] + [R_ROBOT + R_HUMAN, 0.0]
    m = episode_metrics(make_record(robot, human))
    assert m.collision_steps == k
    assert m.total_steps == 20
    if k:
        assert m.min_surface_distance == pytest.approx(-0.01)
    else:
        assert m.min_surface_distance == pytest.approx(0.0, abs=1e-12)


def test_frozen_stretch_is_counted_from_the_first_step():
    moving = straight_line(5)
    stop = np.repeat(moving[-1:], 4, axis=0)  # 4 steps standing still
    robot = np.vstack([moving, stop, moving[1:] + moving[-1]])
    m = episode_metrics(make_record(robot))
    assert m.frozen_steps == 4  # the initial state (at rest) is not a step
    slow = straight_line(6, speed=FROZEN_SPEED * 0.99)
    assert episode_metrics(make_record(slow)).frozen_steps == 6


def test_timeout_is_not_a_success():
    robot = straight_line(360, speed=0.01)  # never reaches (0, 10)
    m = episode_metrics(make_record(robot), time_limit=90.0)
    assert not m.success and m.navigation_time is None and m.total_steps == 360


def test_success_and_navigation_time():
    robot = straight_line(40, speed=1.0)  # 0.25 m per step
    goal = (0.0, 5.0)
    m = episode_metrics(make_record(robot, goal=goal))
    # state 19 (y = 4.75) is exactly one radius away, not inside it: arrival is state 20
    assert m.success and m.navigation_time == pytest.approx(20 * DT)
    late = episode_metrics(make_record(robot, goal=goal), time_limit=4.75)
    assert not late.success


def test_path_length_deviation_and_too_close():
    robot = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 2.0]])
    human = np.array([[5.0, 5.0], [0.5, 1.0], [5.0, 5.0], [5.0, 5.0]])
    m = episode_metrics(make_record(robot, human, goal=(0.0, 3.0)))
    assert m.path_length == pytest.approx(3.0)
    assert m.mean_path_deviation == pytest.approx((0 + 0 + 1 + 1) / 4)
    # body 0.25 m from the human centre at step 1 (< 0.35): one step of 0.25 s
    assert m.time_too_close == pytest.approx(DT)
    assert m.collision_steps == 1


def test_wall_contacts_are_counted_separately():
    robot = straight_line(8)
    wall = np.array([[[R_ROBOT, -1.0], [R_ROBOT, 10.0]]])
    m = episode_metrics(make_record(robot, obstacles=wall))
    assert m.wall_contact_steps == 8 and m.collision_steps == 0


def test_summary_pools_steps_over_episodes():
    robot = straight_line(10)
    human_far = robot + [5.0, 0.0]
    human_hit = human_far.copy()
    human_hit[1:4] = robot[1:4]
    ok = episode_metrics(make_record(robot, human_far, goal=(0.0, 1.0)))
    hit = episode_metrics(make_record(straight_line(30, 0.01), straight_line(30, 0.01)))
    s = summarize([ok, hit])
    assert s.episodes == 2 and s.total_steps == 40
    assert s.success_rate == 0.5
    assert s.collision_frequency == pytest.approx(30 / 40)
    assert s.frozen_frequency == pytest.approx(30 / 40)
    assert s.mean_navigation_time == ok.navigation_time
    with pytest.raises(ValueError, match="at least one"):
        summarize([])


def _with_head_start(record, k):
    """The same record with k head-start states before it: the robot at rest at its start,
    a human (if any) standing in contact with it (a collision, excluded from the metrics)."""
    rep = lambda a: np.concatenate([np.repeat(a[:1], k, axis=0), a])
    humans = record.human_positions
    if record.n_humans:
        humans = np.concatenate([np.repeat(record.robot_positions[:1, None], k, axis=0),
                                 humans])
    return EpisodeRecord(
        dt=record.dt, robot_radius=record.robot_radius, robot_goal=record.robot_goal,
        robot_positions=rep(record.robot_positions), robot_headings=rep(record.robot_headings),
        robot_velocities=np.concatenate([np.zeros((k, 2)), record.robot_velocities]),
        robot_controls=np.concatenate([np.zeros((k, 2)), record.robot_controls]),
        human_radii=record.human_radii, human_positions=humans,
        human_velocities=np.zeros_like(humans), obstacles=record.obstacles, head_start_steps=k,
    )  # fmt: skip


def test_head_start_is_excluded_from_every_metric():
    """K = 10 head-start states, then the robot arrives at its 7th step: 1.75 s, 7 steps, no
    frozen or collision step, although the robot stood still (with a human on it) before."""
    robot = straight_line(7, speed=1.0)  # 1.75 m in 7 steps of 0.25 m
    human = robot + [3.0, 0.0]
    base = make_record(robot, human, goal=(0.0, 1.75))
    shifted = _with_head_start(base, 10)
    m, ref = episode_metrics(shifted), episode_metrics(base)
    assert m.navigation_time == pytest.approx(1.75) == ref.navigation_time
    assert m.total_steps == 7 and m.frozen_steps == 0 and m.collision_steps == 0
    assert m.path_length == pytest.approx(ref.path_length)
    assert m.as_dict() == ref.as_dict()
    np.testing.assert_allclose(shifted.times[[0, 10, 17]], [-2.5, 0.0, 1.75])
    late = episode_metrics(shifted, time_limit=1.5)  # the limit counts the robot's clock
    assert not late.success


def test_one_definition_of_success_for_env_world_and_metrics():
    """The env's termination and info, the World and the record's metrics agree step by step,
    all by `reached_goal` (robot centre closer to the goal than the robot radius)."""
    from crowdnav.sim import CrowdNavEnv
    from crowdnav.sim.metrics import arrival_step, reached_goal

    env = RecordEpisode(CrowdNavEnv("doorway", humans=0))
    obs, info = env.reset(options={"scenario": 0})
    flags = [info["success"]]
    while True:
        obs, _, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
        r = float(obs["robot_radius"][0])
        expected = bool(reached_goal(obs["robot_position"], obs["robot_goal"], r))
        assert terminated == info["success"] == env.unwrapped.world.robot_at_goal() == expected
        flags.append(terminated)
        if terminated or truncated:
            break
    assert terminated, "go-straight reaches the goal in an empty doorway"
    record = env.record()
    assert arrival_step(record) == flags.index(True) == record.n_steps - record.head_start_steps
    assert episode_metrics(record).success


def test_reached_goal_is_strict_and_vectorised():
    from crowdnav.sim.metrics import reached_goal

    goal = np.array([0.0, 0.0])
    assert reached_goal(np.array([[0.0, 0.29], [0.0, 0.3], [0.3, 0.3]]), goal, 0.3).tolist() == [
        True, False, False]
    assert bool(reached_goal(np.array([0.1, 0.0]), goal, 0.3))
