"""Where each human heads: waypoints (the door centre) in order, then its goal, where it stops.
The rules themselves (door passing, preferred velocity) live in `crowdnav.crowd_rules`, shared
with the planner; this module keeps each human's waypoint bookkeeping.

Two kinds of waypoint:

- A **door waypoint** lies on the line of a "door" segment (the door centre of the doorway
  corridor). It is the paper simulator's rule (CrowdNav+ ``Human.get_g_xy``), re-evaluated every
  step: while the human is still on the far side of the door line from its next target, it
  heads for the door centre unless it is within `waypoint_radius` of it, when it heads for the
  next target; while it is on the target's side of the door line the waypoint is passed. So a
  human that is pushed back out of the 0.5 m circle before it is through the door, or back
  through the door (by the robot), heads for the door centre again instead of pressing on
  towards a goal behind a door panel.
- Any other waypoint is passed (for good) once the human comes within `waypoint_radius` of it.

With a door band b > 0 (the paper's doorway family: b = 0.2), "the far side" means beyond the
band: a human must still pass the door while its position and its next target lie beyond
|distance to the door line| > b on opposite sides (CrowdNav+ ``Human.get_g_xy``); inside the
band it heads for its target.

Preferred velocities follow one of `crowdnav.crowd_rules.PREFERRED_VELOCITY_RULES`: "arrive"
(full speed towards the target, at most what lands on the goal in one step, zero within the
goal tolerance), "relax" (CrowdNav+ ORCA humans: speed v_pref - 1e-3 towards the target, or the
offset itself, read as a velocity, once the target is closer than v_pref - 1e-3) or
"full_speed" (CrowdNav+ Social-Force humans: v_pref towards the target, no slowing at the goal).
"""

from __future__ import annotations

import numpy as np

from crowdnav.crowd_rules import PREFERRED_VELOCITY_RULES, must_pass_door, preferred_velocity

DEFAULT_GOAL_TOLERANCE = 0.1
"""A human within this distance (m) of its goal has arrived: it stops (and stays visible)."""
DOOR_LINE_TOLERANCE = 1e-9
"""A waypoint this close (m) to the line of a door segment is a door waypoint."""


def door_gates(
    waypoints: tuple[np.ndarray, ...], segments: np.ndarray, segment_kinds: tuple[str, ...]
) -> tuple[np.ndarray, ...]:
    """Per human, one unit normal (k_i, 2) per waypoint: the normal of the door line the waypoint
    lies on, or (0, 0) for a waypoint that is not on the line of any "door" segment."""
    doors = [
        np.asarray(segments[k], dtype=np.float64)
        for k, kind in enumerate(segment_kinds)
        if kind == "door"
    ]
    gates = []
    for points in waypoints:
        normals = np.zeros((points.shape[0], 2))
        for j, point in enumerate(points):
            for a, b in doors:
                tangent = (b - a) / np.linalg.norm(b - a)
                normal = np.array([-tangent[1], tangent[0]])
                if abs(float((point - a) @ normal)) <= DOOR_LINE_TOLERANCE:
                    normals[j] = normal
                    break
        gates.append(normals)
    return tuple(gates)


def _next_target(i: int, k: int, goals: np.ndarray, waypoints: tuple[np.ndarray, ...]):
    points = waypoints[i]
    return points[k + 1] if k + 1 < points.shape[0] else goals[i]


def advance_waypoints(
    positions: np.ndarray,
    waypoints: tuple[np.ndarray, ...],
    waypoint_index: np.ndarray,
    waypoint_radius: float,
    *,
    goals: np.ndarray | None = None,
    gates: tuple[np.ndarray, ...] | None = None,
    door_band: float = 0.0,
) -> np.ndarray:
    """Waypoint indices (n,) after skipping every waypoint the human has passed.

    Without `gates` (or for a zero gate normal) a waypoint is passed within `waypoint_radius`;
    a door waypoint (gate normal n, from `door_gates`; needs `goals`) is passed while the human
    is on the side of the door line where its next target lies, so the index steps back over
    door waypoints the human has been pushed back through.
    """
    if gates is not None and goals is None:
        raise ValueError("advance_waypoints: gates need the humans' goals")
    index = waypoint_index.copy()
    for i, points in enumerate(waypoints):
        if gates is not None:
            # a human pushed back through a door (e.g. by the robot) has to pass it again
            while index[i] > 0 and _is_door(gates[i][index[i] - 1]) and not _through_door(
                positions[i], points[index[i] - 1], gates[i][index[i] - 1],
                _next_target(i, int(index[i]) - 1, goals, waypoints), door_band,
            ):  # fmt: skip
                index[i] -= 1
        while index[i] < points.shape[0]:
            k = int(index[i])
            if gates is not None and _is_door(gates[i][k]):
                target = _next_target(i, k, goals, waypoints)
                passed = _through_door(positions[i], points[k], gates[i][k], target, door_band)
            else:
                passed = bool(np.linalg.norm(positions[i] - points[k]) < waypoint_radius)
            if not passed:
                break
            index[i] += 1
    return index


def _is_door(normal: np.ndarray) -> bool:
    return bool(normal[0] != 0.0 or normal[1] != 0.0)


def _through_door(
    position: np.ndarray, door: np.ndarray, normal: np.ndarray, target: np.ndarray,
    band: float = 0.0,
) -> bool:
    return not must_pass_door(position, door, normal, target, band)


def preferred_velocities(
    positions: np.ndarray,
    goals: np.ndarray,
    waypoints: tuple[np.ndarray, ...],
    waypoint_index: np.ndarray,
    speeds: np.ndarray,
    dt: float,
    goal_tolerance: float = DEFAULT_GOAL_TOLERANCE,
    waypoint_radius: float | None = None,
    rule: str = "arrive",
) -> np.ndarray:
    """Preferred velocities (n, 2) towards each human's current target by `rule`.

    "arrive": full speed towards the current waypoint; towards the goal at most the speed that
    lands on it in one step; zero within `goal_tolerance` of the goal. "relax": speed
    ``speed - crowd_rules.RELAX_SPEED_MARGIN`` towards the target, or the offset itself once
    the target is closer than that (waypoint or goal alike). "full_speed": ``speed`` towards
    the target, zero only exactly on it. `goal_tolerance` and `dt` serve "arrive" only. The
    speed profile is `crowdnav.crowd_rules.preferred_velocity`'s; this function chooses each
    human's target.

    With `waypoint_radius`, a human within that distance of its current (not yet passed)
    waypoint heads for the next target instead (the door rule; see the module docstring).
    """
    if rule not in PREFERRED_VELOCITY_RULES:
        raise ValueError(f"rule must be one of {PREFERRED_VELOCITY_RULES}, got {rule!r}")
    n = positions.shape[0]
    targets = np.zeros((n, 2), dtype=np.float64)
    row_rules = []
    for i in range(n):
        k = int(waypoint_index[i])
        points = waypoints[i]
        while (
            waypoint_radius is not None
            and k < points.shape[0]
            and np.hypot(*(points[k] - positions[i])) < waypoint_radius
        ):
            k += 1
        at_waypoint = k < points.shape[0]
        targets[i] = points[k] if at_waypoint else goals[i]
        # "arrive" walks at full speed towards waypoints and stops within the goal tolerance
        if rule == "arrive" and at_waypoint:
            row_rules.append("full_speed")
        elif rule == "arrive" and np.hypot(*(targets[i] - positions[i])) < goal_tolerance:
            row_rules.append(None)
        else:
            row_rules.append(rule)
    pref = np.zeros((n, 2), dtype=np.float64)
    row_rules = np.array(row_rules, dtype=object)
    for r in PREFERRED_VELOCITY_RULES:
        rows = row_rules == r
        if rows.any():
            pref[rows] = preferred_velocity(positions[rows], targets[rows], speeds[rows], dt, r)
    return pref
