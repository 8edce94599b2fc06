"""From an observation to the MPC's numbers: doorway, route, carrot, human targets, and the
typed `PlannerScene` the model, warm start and certificate read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdnav.crowd_rules import door_target, must_pass_door


def find_doorway(segments: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(centre (2,), unit normal (2,)) of the gap between two collinear segments, or None.

    The gap must be between 0.3 m and 3 m wide; the first such pair wins.
    """
    segs = np.asarray(segments, float).reshape(-1, 2, 2)
    for i in range(len(segs)):
        for j in range(i + 1, len(segs)):
            a, b = segs[i], segs[j]
            d = a[1] - a[0]
            n = np.linalg.norm(d)
            if n < 1e-9:
                continue
            u = d / n
            cross = lambda q, u=u, a=a: u[0] * (q[1] - a[0][1]) - u[1] * (q[0] - a[0][0])
            if abs(cross(b[0])) > 1e-6 or abs(cross(b[1])) > 1e-6:
                continue
            ta = sorted(float(u @ (q - a[0])) for q in a)
            tb = sorted(float(u @ (q - a[0])) for q in b)
            lo, hi = (ta, tb) if ta[1] <= tb[0] else (tb, ta)
            gap = hi[0] - lo[1]
            if 0.3 <= gap <= 3.0:
                centre = a[0] + u * 0.5 * (lo[1] + hi[0])
                return centre, np.array([-u[1], u[0]])
    return None


def route(position, goal, door) -> list[np.ndarray]:
    """Waypoints to the goal: through the door centre when position and goal are on opposite
    sides of the doorway, else straight."""
    position, goal = np.asarray(position, float), np.asarray(goal, float)
    if door is None:
        return [goal.copy()]
    c, n = door
    return [c.copy(), goal.copy()] if must_pass_door(position, c, n, goal) else [goal.copy()]


def carrot_on_route(position, waypoints, reach: float) -> np.ndarray:
    """The point `reach` ahead of position along the polyline position -> waypoints (the last
    waypoint if the route is shorter). Unlike a carrot towards the door centre alone, it keeps
    pulling through the doorway when the robot stands at the centre, a hair on the start side
    (docs/design-notes.md, "Carrot along the route")."""
    pos = np.asarray(position, float)
    left = float(reach)
    for wp in waypoints:
        wp = np.asarray(wp, float)
        d = wp - pos
        dist = float(np.hypot(*d))
        if dist >= left:
            return pos + d * (left / dist) if dist > 0 else wp.copy()
        left -= dist
        pos = wp
    return pos.copy()


def human_targets(positions, goals, door) -> np.ndarray:
    """Per-human target by the simulator's door rule (`crowdnav.crowd_rules.door_target`, no
    door band): the door centre until within `DOOR_WAYPOINT_RADIUS` of it while on the other
    side of the doorway from the goal, else the goal."""
    out = np.array(goals, float).reshape(-1, 2).copy()
    if door is None:
        return out
    c, n = door
    for j, p in enumerate(np.asarray(positions, float).reshape(-1, 2)):
        out[j] = door_target(p, out[j], c, n)
    return out


@dataclass(frozen=True)
class PlannerScene:
    """One planner call's view of the scene, humans in model order: the ORCA-modelled humans
    first (``n_orca`` of them), then the constant-velocity ones.

    human_p, human_v: (N, 2) positions and velocities (standing humans' velocities zeroed);
    human_r: (N,) radii; segments: (M, 2, 2) walls; targets, speeds: (n_orca, 2) and (n_orca,)
    the ORCA humans' targets and preferred speeds; order: observation index of each model
    human; goal: the robot's carrot on its route.
    """

    human_p: np.ndarray
    human_v: np.ndarray
    human_r: np.ndarray
    segments: np.ndarray
    targets: np.ndarray
    speeds: np.ndarray
    order: tuple[int, ...]
    goal: np.ndarray

    @property
    def n_orca(self) -> int:
        return int(self.targets.shape[0])

    @property
    def n_humans(self) -> int:
        return int(self.human_p.shape[0])
