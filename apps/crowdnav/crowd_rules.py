"""How humans head for their goals, defined once for the simulator and the planner's model.

- The door rule (the paper simulator's, CrowdNav+ ``Human.get_g_xy``): a human must still pass
  a door while it and its target lie beyond the door band on opposite sides of the door line
  (:func:`must_pass_door`); until it is within `DOOR_WAYPOINT_RADIUS` of the door centre it
  then heads for the centre (:func:`door_target`).
- The preferred velocity towards a target (:func:`preferred_velocity`), one of
  `PREFERRED_VELOCITY_RULES`, on numpy rows or CasADi expressions alike.
"""

from __future__ import annotations

import math

import numpy as np

DOOR_WAYPOINT_RADIUS = 0.5
"""Within this distance (m) of the door centre a human heads for its next target."""
RELAX_SPEED_MARGIN = 1e-3
"""The "relax" rule walks at the preferred speed minus this (CrowdNav+'s epsilon)."""
PREF_EPS = 1e-9
"""Regulariser of the distance in the CasADi preferred velocity (differentiable at 0)."""
PREFERRED_VELOCITY_RULES = ("arrive", "relax", "full_speed")


def must_pass_door(position, door, normal, target, band: float = 0.0) -> bool:
    """The human at `position` must still pass the door (a point `door` on its line, unit
    `normal`) to reach `target`: both lie beyond `band` on opposite sides of the door line."""
    here = float(np.dot(np.asarray(position, float) - door, normal))
    there = float(np.dot(np.asarray(target, float) - door, normal))
    return here * there < 0.0 and abs(here) > band and abs(there) > band


def door_target(position, goal, door, normal, band: float = 0.0,
                radius: float = DOOR_WAYPOINT_RADIUS) -> np.ndarray:
    """A human's current target (2,): the door centre `door` while it must pass the door and is
    farther than `radius` from the centre, else its `goal`."""
    position = np.asarray(position, float)
    far = math.hypot(position[0] - door[0], position[1] - door[1]) > radius
    if far and must_pass_door(position, door, normal, goal, band):
        return np.array(door, float)
    return np.array(goal, float)


def preferred_velocity(position, target, speed, dt, rule: str = "arrive", xp=np,
                       relax_margin: float = RELAX_SPEED_MARGIN):
    """The preferred velocity towards `target` at preferred speed `speed`, with d the offset.

    "arrive": ``d * min(speed, |d| / dt) / |d|``, at most what lands on the target in one step.
    "relax" (the ORCA humans of CrowdNav+): ``d * s / |d|`` with ``s = speed - relax_margin``,
    the offset itself once the target is closer than s. "full_speed" (the Social-Force humans
    of CrowdNav+): ``d * speed / |d|``. All are zero on the target.

    numpy: rows (..., 2) with `speed` (...,), the same arithmetic as the simulator has always
    used. CasADi (``xp=casadi``): one (2,) expression, |d| regularised by `PREF_EPS`.
    """
    if rule not in PREFERRED_VELOCITY_RULES:
        raise ValueError(f"rule must be one of {PREFERRED_VELOCITY_RULES}, got {rule!r}")
    if xp is np:
        return _preferred_velocity_rows(position, target, speed, dt, rule, relax_margin)
    d = target - position
    norm = xp.sqrt(xp.sumsqr(d) + PREF_EPS**2)
    if rule == "relax":
        s = speed - relax_margin
        return d * s / xp.fmax(norm, s)
    if rule == "full_speed":
        return d * speed / norm
    return d * speed / xp.fmax(norm, speed * dt)


def _preferred_velocity_rows(position, target, speed, dt, rule, relax_margin) -> np.ndarray:
    d = np.asarray(target, float) - np.asarray(position, float)
    dist = np.hypot(d[..., 0], d[..., 1])
    s = np.broadcast_to(np.asarray(speed, float), dist.shape)
    safe = np.where(dist > 0.0, dist, 1.0)
    if rule == "relax":
        s = s - relax_margin
        scale = np.where(dist > s, s / safe, 1.0)
    elif rule == "full_speed":
        scale = np.where(dist > 0.0, s / safe, 0.0)
    else:
        scale = np.where(dist > 0.0, np.minimum(s, dist / dt) / safe, 0.0)
    return d * scale[..., None]
