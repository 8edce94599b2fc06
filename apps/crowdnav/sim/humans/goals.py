"""Where each human heads: waypoints (the door centre) in order, then its goal, where it stops."""

from __future__ import annotations

import numpy as np

DEFAULT_GOAL_TOLERANCE = 0.1
"""A human within this distance (m) of its goal has arrived: it stops (and stays visible)."""


def advance_waypoints(
    positions: np.ndarray,
    waypoints: tuple[np.ndarray, ...],
    waypoint_index: np.ndarray,
    waypoint_radius: float,
) -> np.ndarray:
    """Waypoint indices (n,) after skipping every waypoint the human is within reach of."""
    index = waypoint_index.copy()
    for i, points in enumerate(waypoints):
        while index[i] < points.shape[0] and (
            np.linalg.norm(positions[i] - points[index[i]]) < waypoint_radius
        ):
            index[i] += 1
    return index


def preferred_velocities(
    positions: np.ndarray,
    goals: np.ndarray,
    waypoints: tuple[np.ndarray, ...],
    waypoint_index: np.ndarray,
    speeds: np.ndarray,
    dt: float,
    goal_tolerance: float = DEFAULT_GOAL_TOLERANCE,
) -> np.ndarray:
    """Preferred velocities (n, 2): full speed towards the current waypoint; towards the goal
    at most the speed that lands on it in one step; zero within `goal_tolerance` of the goal."""
    n = positions.shape[0]
    pref = np.zeros((n, 2), dtype=np.float64)
    for i in range(n):
        at_waypoint = waypoint_index[i] < waypoints[i].shape[0]
        target = waypoints[i][waypoint_index[i]] if at_waypoint else goals[i]
        offset = target - positions[i]
        dist = float(np.hypot(offset[0], offset[1]))
        if at_waypoint:
            if dist > 0.0:
                pref[i] = offset * (speeds[i] / dist)
        elif dist >= goal_tolerance:
            pref[i] = offset * (min(float(speeds[i]), dist / dt) / dist)
    return pref
