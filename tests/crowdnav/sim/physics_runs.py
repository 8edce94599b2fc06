"""Helpers for the physics tests: run humans with a simple robot and measure what happened."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from crowdnav.policies.trivial import go_to_goal_and_stop
from crowdnav.sim import SimConfig, World
from crowdnav.sim.geometry import point_segment_distance
from crowdnav.sim.humans import HumanModel
from crowdnav.sim.scenarios import Scenario


@dataclass(frozen=True)
class RunStats:
    arrived: np.ndarray  # (n,) bool
    max_overlap: float  # deepest human-human overlap (m), 0 if none
    overlap_pair_steps: int
    pair_steps: int
    min_wall_clearance: float  # smallest (distance to a segment - radius) of any agent


def robot_observation(world: World) -> dict:
    s, sc = world.state, world.scenario
    return {
        "robot_position": s.robot_pose[:2], "robot_heading": s.robot_pose[2:3],
        "robot_velocity": s.robot_velocity, "robot_command": s.robot_command,
        "robot_goal": sc.robot_goal, "robot_radius": np.array([world.config.robot_radius]),
        "human_positions": s.human_positions, "human_velocities": s.human_velocities,
        "human_radii": sc.human_radii, "obstacles": sc.obstacles, "time": np.array([world.time]),
    }  # fmt: skip


def run_humans(scenario: Scenario, model: HumanModel, config: SimConfig | None = None) -> RunStats:
    """The robot drives to its goal and stays there; run until every human has arrived. The
    robot drives from the first step, during a scenario's head start too (unlike the env)."""
    config = config or SimConfig()
    world = World(scenario, config, model)
    n = scenario.n_humans
    iu = np.triu_indices(n, 1)
    radii_sum = (scenario.human_radii[:, None] + scenario.human_radii[None, :])[iu]
    max_overlap, overlap_steps, pair_steps, clearance = 0.0, 0, 0, np.inf
    for _ in range(config.max_steps):
        world.step(go_to_goal_and_stop(robot_observation(world)))
        s = world.state
        d = np.linalg.norm(s.human_positions[:, None] - s.human_positions[None], axis=-1)[iu]
        depth = radii_sum - d
        max_overlap = max(max_overlap, float(depth.max(initial=0.0)))
        overlap_steps += int(np.count_nonzero(depth > 0.0))
        pair_steps += depth.size
        if scenario.obstacles.shape[0]:
            h = point_segment_distance(s.human_positions, scenario.obstacles)
            r = point_segment_distance(s.robot_pose[:2], scenario.obstacles)
            clearance = min(
                clearance,
                float((h - scenario.human_radii[:, None]).min()),
                float(r.min()) - config.robot_radius,
            )
        if s.human_arrived.all():
            break
    return RunStats(world.state.human_arrived.copy(), max_overlap, overlap_steps, pair_steps,
                    clearance)  # fmt: skip
