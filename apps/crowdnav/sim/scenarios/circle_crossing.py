"""Circle crossing (CrowdNav's standard benchmark): humans start on a circle and walk to the
antipodal point."""

from __future__ import annotations

import math

import numpy as np

from crowdnav.robot import DEFAULT_RADIUS as ROBOT_RADIUS
from crowdnav.sim.errors import ConfigError, ScenarioError
from crowdnav.sim.scenarios.base import Scenario, scenario_rng
from crowdnav.sim.scenarios.doorway import (
    HUMAN_RADIUS,
    MAX_SAMPLING_ATTEMPTS,
    ROBOT_START_HEADING,
)

CIRCLE_RADIUS = 4.0
CIRCLE_HUMANS = 5
CIRCLE_NOISE = 1.0
"""Start positions get uniform noise in [-0.5, 0.5] * CIRCLE_NOISE per axis (CrowdNav)."""
CIRCLE_DISCOMFORT = 0.2
"""A start is rejected closer than r_i + r_j + CIRCLE_DISCOMFORT to any start or goal."""
CIRCLE_HUMAN_SPEED = 1.0
CIRCLE_BOUNDS_HALF_WIDTH = 6.0


def generate_circle_crossing(seed: int, n_humans: int = CIRCLE_HUMANS) -> Scenario:
    """CrowdNav-style circle crossing: humans start on a 4 m circle (with noise) and cross to
    the antipode of their start; robot from (0, -4) to (0, 4). Open floor, no walls."""
    if n_humans < 0:
        raise ConfigError(f"n_humans must be >= 0, got {n_humans!r}")
    rng = scenario_rng(seed)
    r = HUMAN_RADIUS
    robot_start = (0.0, -CIRCLE_RADIUS)
    robot_goal = (0.0, CIRCLE_RADIUS)
    taken: list[tuple[tuple[float, float], float]] = [(robot_start, ROBOT_RADIUS)]
    taken.append((robot_goal, ROBOT_RADIUS))
    starts: list[tuple[float, float]] = []
    for i in range(n_humans):
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            angle = 2.0 * math.pi * float(rng.random())
            nx = (float(rng.random()) - 0.5) * CIRCLE_NOISE
            ny = (float(rng.random()) - 0.5) * CIRCLE_NOISE
            start = (CIRCLE_RADIUS * math.cos(angle) + nx, CIRCLE_RADIUS * math.sin(angle) + ny)
            goal = (-start[0], -start[1])
            if all(
                math.hypot(p[0] - q[0], p[1] - q[1]) >= r + ro + CIRCLE_DISCOMFORT
                for q, ro in taken
                for p in (start, goal)
            ):
                break
        else:
            raise ScenarioError(f"seed {seed}: no valid start for human {i}; too crowded")
        starts.append(start)
        taken.append((start, r))
        taken.append((goal, r))
    starts_arr = np.array(starts).reshape(-1, 2)
    h = CIRCLE_BOUNDS_HALF_WIDTH
    return Scenario(
        name=f"circle_crossing-n{n_humans}-seed{seed}",
        robot_start=robot_start,
        robot_heading=ROBOT_START_HEADING,
        robot_goal=robot_goal,
        human_starts=starts_arr,
        human_goals=-starts_arr,
        human_speeds=np.full(n_humans, CIRCLE_HUMAN_SPEED),
        human_radii=np.full(n_humans, r),
        human_waypoints=tuple(np.zeros((0, 2)) for _ in range(n_humans)),
        obstacles=np.zeros((0, 2, 2)),
        obstacle_kinds=(),
        bounds=(-h, h, -h, h),
        seed=seed,
        meta={"family": "circle_crossing"},
    )
