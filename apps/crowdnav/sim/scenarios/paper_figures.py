"""The two qualitative scenarios of the paper's Figs. 5 and 6 (coordinates chosen by us)."""

from __future__ import annotations

import numpy as np

from crowdnav.crowd_rules import DOOR_WAYPOINT_RADIUS
from crowdnav.sim.scenarios.base import Scenario
from crowdnav.sim.scenarios.doorway import (
    DOOR_Y,
    DOORWAY_BOUNDS,
    DOORWAY_ROBOT_GOAL,
    DOORWAY_ROBOT_START,
    HUMAN_RADIUS,
    ROBOT_START_HEADING,
    doorway_walls,
)

OPEN_FLOOR_HALF_WIDTH = 5.0
STANDING_HUMAN_SPEED = 1.0
"""Preferred speed of a standing human (used only to walk back to its spot if pushed away)."""
BLOCKED_GOAL_WALKER_SPEED = 0.8
DOORWAY_BLOCKED_WALKER_SPEED = 1.0


def blocked_goal() -> Scenario:
    """Fig. 5: two humans stand near the robot's goal, a third crosses in front of it."""
    h = OPEN_FLOOR_HALF_WIDTH
    standing = np.array([[0.0, 1.3], [0.55, 1.7]])
    return Scenario(
        name="blocked-goal",
        robot_start=(0.0, -2.0),
        robot_heading=ROBOT_START_HEADING,
        robot_goal=(0.0, 1.5),
        human_starts=np.vstack([standing, [[-2.5, 1.0]]]),
        human_goals=np.vstack([standing, [[2.5, 1.0]]]),
        human_speeds=[STANDING_HUMAN_SPEED, STANDING_HUMAN_SPEED, BLOCKED_GOAL_WALKER_SPEED],
        human_radii=np.full(3, HUMAN_RADIUS),
        human_waypoints=tuple(np.zeros((0, 2)) for _ in range(3)),
        obstacles=np.zeros((0, 2, 2)),
        obstacle_kinds=(),
        bounds=(-h, h, -h, h),
        meta={"family": "qualitative"},
    )


def doorway_blocked() -> Scenario:
    """Fig. 6: one human stands in the doorway, two walk through it towards the robot."""
    segments, kinds = doorway_walls()
    door = np.array([[0.0, DOOR_Y]])
    return Scenario(
        name="doorway-blocked",
        robot_start=DOORWAY_ROBOT_START,
        robot_heading=ROBOT_START_HEADING,
        robot_goal=DOORWAY_ROBOT_GOAL,
        human_starts=[[0.0, 0.1], [0.3, 3.0], [-0.3, 3.5]],
        human_goals=[[0.0, 0.1], [0.2, -3.5], [-0.2, -3.5]],
        human_speeds=[STANDING_HUMAN_SPEED, DOORWAY_BLOCKED_WALKER_SPEED,
                      DOORWAY_BLOCKED_WALKER_SPEED],  # fmt: skip
        human_radii=np.full(3, HUMAN_RADIUS),
        human_waypoints=(door, door, door),
        obstacles=segments,
        obstacle_kinds=kinds,
        bounds=DOORWAY_BOUNDS,
        waypoint_radius=DOOR_WAYPOINT_RADIUS,
        meta={"family": "qualitative"},
    )


NAMED_SCENARIOS = {
    "blocked-goal": blocked_goal,
    "doorway-blocked": doorway_blocked,
}
"""Name -> the function building that scenario."""
