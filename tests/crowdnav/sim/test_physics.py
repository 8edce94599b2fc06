"""Physics of the simulated crowd: hard walls, ORCA overlap versus RVO2, goal reaching,
reaction to the robot. Rates are logged (run with -s -o log_cli=true to see them)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from crowdnav.sim import ORCAHumans, SFMHumans, SimConfig, World, generate
from crowdnav.sim.scenarios import Scenario
from crowdnav.sim.scenarios.doorway import HUMAN_RADIUS, doorway_walls

from .physics_runs import run_humans
from .rvo_adapter import rvo2_velocities

log = logging.getLogger(__name__)

FAST_SCENES = 25
SLOW_SCENES = 100
FLOAT32_DEPTH_SLACK = 0.005
"""RVO2 computes in float32: trajectories drift apart slowly, so allow 5 mm on depths."""
ORCA_MEASURED_REACH = {
    ("doorway", 3, FAST_SCENES): 0.987, ("doorway", 5, FAST_SCENES): 0.856,
    ("doorway", 3, SLOW_SCENES): 0.963, ("doorway", 5, SLOW_SCENES): 0.894,
    ("doorway-headon", 3, SLOW_SCENES): 0.977, ("doorway-headon", 5, SLOW_SCENES): 0.958,
}  # fmt: skip
"""Share of ORCA humans at their goal within 90 s on validation scenes 0..count-1, the robot
driving to its goal and waiting there (`physics_runs.run_humans`), measured with the paper
simulator's rules (door band, padding 0.02, the relax preferred velocity on the doorway
family). RVO2 humans give the same rates (0.906 against our 0.894 on doorway N = 5, 0.968
against 0.958 on the head-on family at N = 5, equal elsewhere). The rest are ORCA deadlocks in
the doorway (docs/simulator.md)."""
ORCA_REACH_MARGIN = 0.02
"""Our ORCA humans may arrive at most this much less often than measured, and than RVO2's on
the same scenes (float32 against float64: a deadlock may resolve differently)."""
SFM_REACH_MARGIN = 0.03
"""SFM arrivals swing by a few humans per 100 scenes under round-off-sized changes (the door is
a knife edge for SFM), so the bounds sit this far below the measured rates."""
SFM_MEASURED_REACH = {
    ("doorway", 3, FAST_SCENES): 0.453, ("doorway", 5, FAST_SCENES): 0.416,
    ("doorway", 3, SLOW_SCENES): 0.497, ("doorway", 5, SLOW_SCENES): 0.386,
    ("doorway-headon", 3, SLOW_SCENES): 0.713, ("doorway-headon", 5, SLOW_SCENES): 0.610,
}  # fmt: skip
"""Share of SFM humans at their goal within 90 s, measured as for ORCA. Social-Force humans
walk at full speed with no slowing at the goal (the paper's simulator) and deadlock in the
doorway when two groups meet there: see docs/simulator.md, "Measured behaviour"."""
FREE_STEPS = 8
"""Steps (2 s) in which a human 5 m from the robot has nothing to react to."""


def _scenes(family, n, count):
    return [generate(family, n, "val", i) for i in range(count)]


def _summary(stats):
    arrived = np.concatenate([s.arrived for s in stats])
    return {
        "reach_rate": float(arrived.mean()),
        "max_overlap": max(s.max_overlap for s in stats),
        "overlap_rate": sum(s.overlap_pair_steps for s in stats)
        / max(1, sum(s.pair_steps for s in stats)),
        "min_wall_clearance": min(s.min_wall_clearance for s in stats),
    }


def _compare_with_rvo2(family, n, count):
    scenes = _scenes(family, n, count)
    ours = _summary([run_humans(s, ORCAHumans()) for s in scenes])
    rvo = _summary([run_humans(s, ORCAHumans(velocity_fn=rvo2_velocities)) for s in scenes])
    log.info("%s N=%d ORCA ours %s | RVO2 %s", family, n, ours, rvo)
    # walls are hard for every agent
    assert ours["min_wall_clearance"] >= -1e-9 and rvo["min_wall_clearance"] >= -1e-9
    # humans overlap each other in the bottleneck no deeper/more often than RVO2 itself does
    assert 0.0 < rvo["max_overlap"]
    assert ours["max_overlap"] <= rvo["max_overlap"] + FLOAT32_DEPTH_SLACK
    assert ours["overlap_rate"] <= 1.25 * rvo["overlap_rate"]
    assert ours["reach_rate"] >= ORCA_MEASURED_REACH[family, n, count] - ORCA_REACH_MARGIN
    assert ours["reach_rate"] >= rvo["reach_rate"] - ORCA_REACH_MARGIN
    return ours, rvo


@pytest.mark.parametrize("n", [3, 5])
def test_orca_humans_against_rvo2(n):
    _compare_with_rvo2("doorway", n, FAST_SCENES)


@pytest.mark.slow
@pytest.mark.parametrize("family", ["doorway", "doorway-headon"])
@pytest.mark.parametrize("n", [3, 5])
def test_orca_humans_against_rvo2_many_scenes(family, n):
    _compare_with_rvo2(family, n, SLOW_SCENES)


def _sfm(family, n, count):
    stats = _summary([run_humans(s, SFMHumans()) for s in _scenes(family, n, count)])
    log.info("%s N=%d SFM %s", family, n, stats)
    assert stats["min_wall_clearance"] >= -1e-9
    assert stats["reach_rate"] >= SFM_MEASURED_REACH[family, n, count] - SFM_REACH_MARGIN
    return stats


@pytest.mark.parametrize("n", [3, 5])
def test_sfm_humans_respect_walls_and_arrive_as_measured(n):
    _sfm("doorway", n, FAST_SCENES)


@pytest.mark.slow
@pytest.mark.parametrize("family", ["doorway", "doorway-headon"])
@pytest.mark.parametrize("n", [3, 5])
def test_sfm_humans_many_scenes(family, n):
    _sfm(family, n, SLOW_SCENES)


def _lone_walker(robot_y: float) -> Scenario:
    """One human walking down the corridor (no door) at the robot, slightly off-centre."""
    walls, _ = doorway_walls()
    return Scenario(
        name="lone-walker", robot_start=(0.0, robot_y), robot_heading=0.0, robot_goal=(0.0, 2.5),
        human_starts=[[0.05, 3.0]], human_goals=[[0.05, -3.0]], human_speeds=[1.0],
        human_radii=[HUMAN_RADIUS], human_waypoints=[np.zeros((0, 2))], obstacles=walls[:2],
        obstacle_kinds=("wall", "wall"), bounds=(-1.0, 1.0, -4.0, 4.0),
    )  # fmt: skip


@pytest.mark.parametrize("model", [ORCAHumans, SFMHumans])
def test_humans_react_to_a_robot_standing_in_their_way(model):
    cfg = SimConfig(time_limit=20.0)
    paths = {}
    for label, robot_y in (("blocking", 0.0), ("aside", -3.9)):
        world = World(_lone_walker(robot_y), cfg, model())
        path = [world.state.human_positions[0].copy()]
        for _ in range(cfg.max_steps):
            world.step([0.0, 0.0])
            path.append(world.state.human_positions[0].copy())
        paths[label] = np.array(path)
    free, blocked = paths["aside"], paths["blocking"]
    # with the robot out of the way the human walks straight, otherwise it swerves or waits
    assert np.abs(free[:FREE_STEPS, 0] - 0.05).max() < 1e-6
    to_robot = np.linalg.norm(blocked, axis=1)
    assert to_robot.min() >= HUMAN_RADIUS + 0.25 - 0.02  # keeps (almost) clear of the robot
    assert np.abs(blocked[:, 0] - 0.05).max() > 0.2 or blocked[:, 1].min() > 0.0
