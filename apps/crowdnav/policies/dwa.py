"""Dynamic Window Approach (Fox, Burgard and Thrun 1997) on the unicycle, as the original SICNav
code runs it (``sicnav/policy/dwa.py`` over its rewrite of PythonRobotics' DWA), vectorised,
with Fox et al.'s free distance along the arc as ``dist`` by default (the original's measure is
``dist_measure="centre"``).

Each decision:

1. The dynamic window: linear velocities within ``acceleration * dt`` of the current one and
   yaw rates within ``yaw_acceleration * dt`` of the current one, inside the DWA's box
   ([-1, 1] m/s, +-40 deg/s) **intersected with the simulated robot's limits**
   (`crowdnav.robot.UnicycleLimits`: |v| <= 0.95 m/s, its deceleration and rate bounds), so
   every sampled arc is one the robot can start. Sampled from the window's low end at
   0.1 m/s and 0.5 deg/s (``arange``, as the original).
2. Each (v, w) is rolled out as an exact arc (Euler with the heading updated first when
   |w| < 0.01, as the original) for ``horizon`` s at ``dt``; an arc stops at its first state
   within ``goal_stop`` (0.125 m) of the goal.
3. ``dist``: an arc *hits* a human when one of its states is within r + r_h + 0.01 of the
   human, a wall segment when within r + 0.02. ``dist`` is capped at ``max_d`` = 2.0 (also
   when nothing is hit) and measured by ``dist_measure``:

   - "free" (the default; Fox et al.'s dist, the distance the robot can travel on the arc
     before it hits an obstacle): the arc is checked at its states and the chords' midpoints
     (`FREE_SUBSTEPS`); ``dist`` is the arc length to the first point j >= 1 that is within
     the hit distance *and approaches* the obstacle (nearer than point j - 1), interpolated
     linearly between points j - 1 and j to where the gap crosses the hit distance (0 when
     point j - 1 is already within it). An arc leaving an obstacle the robot is near, or
     keeping its distance (turning in place), is not stopped by it.
   - "centre" (the original's measure): the smallest distance from the robot's current
     position to a hit obstacle (a human's centre, a segment's closest point), states k >= 0.

   With ``prediction="cv"`` the humans move at their observed velocities along the arc (the
   "centre" distance is to the human where the arc hits it); the default ("static") keeps
   them where they are, as the original.
4. Admissible iff v <= sqrt(2 dist acceleration) and |w| <= sqrt(2 dist yaw_acceleration)
   (the robot can stop before the obstacle). The chosen arc maximises
   ``0.5 heading / pi + 2 dist / max_d + v / 1.0``, heading = pi - |bearing error to the
   goal| at the arc's end; ties go to the first sample (slowest v, then smallest w).
5. No admissible arc: stop (brake towards v = 0 within the robot's limits, w = 0). When the
   chosen speed and the current one are both below 0.01 m/s, turn at w = -1.04 rad/s to get
   unstuck (the original's rule, after a chosen arc only).

Differences from the original, on purpose: ``dist`` is by default the free distance along the
arc (``dist_measure="free"``); the original's centre distance from the current position
(``"centre"``, the paper's DWA) lets a wall hit stay admissible while v <= sqrt(2 dist a), and
a wall within r + 0.02 at the arc's start gives every arc the same dist, so the robot drives
into walls (docs/baselines.md); the current (v, w) is the last applied command
(signed; the original uses the unsigned measured speed, wrong while reversing); the window is
intersected with the robot's limits (the original's box is 1.0 m/s, the robot's 0.95); the
admissibility test uses |w| (the original compares the signed w, so every right turn passed);
an arc is ``horizon / dt`` = 10 steps (the original's ``while t <= 2.5`` loop takes 11).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdnav.robot import UnicycleLimits
from crowdnav.sim.config import DT
from crowdnav.sim.geometry import point_segment_distance
from crowdnav.sim.observation import Observation
from crowdnav.sim.validation import require_choice, require_positive

from .base import Obs, PolicyError, command, observe

PREDICTIONS = ("static", "cv")
DIST_MEASURES = ("free", "centre")
"""``DWAParams.dist_measure``: "free" (the default), the arc length to the first hit, Fox et
al.'s dist; "centre", the original SICNav code's centre distance from the current position."""
APPROACH_EPS = 1e-9
"""A point approaches an obstacle when its gap is this much smaller than the previous point's."""
FREE_SUBSTEPS = 2
"""The "free" measure checks the arc at this many points per step (the states and the chords'
midpoints): at 0.95 m/s the states are 0.24 m apart, and a robot passing a wall's corner between
two states can come 0.03 m nearer than at either, more than the 0.02 clearance."""
HUMAN_CLEARANCE = 0.01
"""Extra distance (m) beyond r + r_h at which an arc hits a human (the original's)."""
SEGMENT_CLEARANCE = 0.02
"""Extra distance (m) beyond r at which an arc hits a wall segment (the original's)."""
STUCK_SPEED = 0.01
"""Chosen and current speed below this (m/s): turn in place to get unstuck."""


@dataclass(frozen=True)
class DWAParams:
    """The original SICNav DWA configuration (``[dwa]`` of its policy.config and dwa.py), with
    the free distance measure by default (``dist_measure="centre"`` for the original's)."""

    horizon: float = 2.5
    dt: float = DT
    v_min: float = -1.0
    v_max: float = 1.0
    v_resolution: float = 0.1
    yaw_rate_max: float = math.radians(40.0)
    yaw_rate_resolution: float = math.radians(0.5)
    acceleration: float = 0.5
    yaw_acceleration: float = 1.04
    max_d: float = 2.0
    heading_gain: float = 0.5
    dist_gain: float = 2.0
    speed_gain: float = 1.0
    speed_scale: float = 1.0
    """v is divided by this in the score (the original: the robot's preferred speed, 1.0)."""
    goal_stop: float = 0.125
    """Arcs stop this close to the goal (the original: half the robot radius)."""
    unstuck_yaw_rate: float = 1.04
    prediction: str = "static"
    dist_measure: str = "free"
    """How ``dist`` measures an arc (`DIST_MEASURES`): "free", the arc length the robot travels
    before its first hit (Fox, Burgard and Thrun 1997), or "centre", the original SICNav code's
    distance from the current position to the hit obstacle's centre (see the module docstring)."""

    def __post_init__(self) -> None:
        for name in ("horizon", "dt", "v_max", "v_resolution", "yaw_rate_max",
                     "yaw_rate_resolution", "acceleration", "yaw_acceleration", "max_d",
                     "speed_scale", "goal_stop", "unstuck_yaw_rate"):
            require_positive(name, getattr(self, name), PolicyError)
        for name in ("heading_gain", "dist_gain", "speed_gain"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise PolicyError(f"{name} must be a finite number >= 0, got "
                                  f"{getattr(self, name)!r}")
        if not (math.isfinite(self.v_min) and self.v_min < self.v_max):
            raise PolicyError(f"v_min must be finite and < v_max={self.v_max}, got {self.v_min!r}")
        if round(self.horizon / self.dt) < 1:
            raise PolicyError(f"horizon must be at least one dt={self.dt}, got {self.horizon!r}")
        require_choice("prediction", self.prediction, PREDICTIONS)
        require_choice("dist_measure", self.dist_measure, DIST_MEASURES)

    @property
    def steps(self) -> int:
        """States per arc after the start."""
        return int(round(self.horizon / self.dt))


@dataclass(frozen=True)
class DWADecision:
    """One decision: the samples, their scores and the choice (for tests and plots).

    speeds (V,), yaw_rates (W,); dist, heading, admissible, score (V, W) (score -inf where
    inadmissible); arcs (V, W, K + 1, 3) states (x, y, heading), ``ends`` (V, W) the index of
    each arc's last state; command (v, w); reason: "arc", "unstuck" or "no_admissible_arc".
    """

    speeds: np.ndarray
    yaw_rates: np.ndarray
    arcs: np.ndarray
    ends: np.ndarray
    dist: np.ndarray
    heading: np.ndarray
    admissible: np.ndarray
    score: np.ndarray
    command: tuple[float, float]
    reason: str


def window(v: float, w: float, params: DWAParams, limits: UnicycleLimits) -> tuple[float, ...]:
    """(v_lo, v_hi, w_lo, w_hi): the dynamic window around the current (v, w), intersected with
    the DWA's box and the robot's limits (an empty interval collapses to the nearest point)."""
    p, dt = params, params.dt
    r_lo, r_hi = limits.velocity_bounds(v, dt)
    v_lo = max(p.v_min, v - p.acceleration * dt, r_lo)
    v_hi = min(p.v_max, v + p.acceleration * dt, r_hi)
    a_lo, a_hi = limits.angular_bounds(w, dt)
    w_lo = max(-p.yaw_rate_max, w - p.yaw_acceleration * dt, a_lo)
    w_hi = min(p.yaw_rate_max, w + p.yaw_acceleration * dt, a_hi)
    if v_lo > v_hi:
        v_lo = v_hi = min(max(v, r_lo), r_hi)
    if w_lo > w_hi:
        w_lo = w_hi = min(max(w, a_lo), a_hi)
    return v_lo, v_hi, w_lo, w_hi


def samples(lo: float, hi: float, resolution: float) -> np.ndarray:
    """``arange(lo, hi + 1e-3, resolution)`` as the original samples its window."""
    return np.arange(lo, hi + 1e-3, resolution)


def arcs(pose: np.ndarray, speeds: np.ndarray, yaw_rates: np.ndarray, dt: float,
         steps: int) -> np.ndarray:
    """States (V, W, steps + 1, 3) of constant-(v, w) motion from pose (x, y, heading): exact
    arcs, Euler with the heading first (the simulator's step) where |w| < 0.01."""
    x, y, th = (float(s) for s in pose)
    v = speeds[:, None, None]
    w = yaw_rates[None, :, None]
    k = np.arange(steps + 1, dtype=np.float64)[None, None, :]
    theta = th + w * dt * k
    straight = np.abs(w) < 0.01
    safe_w = np.where(straight, 1.0, w)
    ax = x + v / safe_w * (np.sin(theta) - math.sin(th))
    ay = y + v / safe_w * (math.cos(th) - np.cos(theta))
    # Euler: position_k = position_0 + v dt sum_{i=1..k} (cos, sin)(theta_i)
    ci = np.concatenate([np.zeros_like(theta[..., :1]), np.cos(theta[..., 1:])], axis=-1)
    si = np.concatenate([np.zeros_like(theta[..., :1]), np.sin(theta[..., 1:])], axis=-1)
    ex = x + v * dt * np.cumsum(ci, axis=-1)
    ey = y + v * dt * np.cumsum(si, axis=-1)
    shape = np.broadcast_shapes(v.shape, theta.shape)
    out = np.empty((*shape, 3))
    out[..., 0] = np.where(straight, ex, ax)
    out[..., 1] = np.where(straight, ey, ay)
    out[..., 2] = np.broadcast_to(theta, shape)
    return out


def refine(x: np.ndarray, m: int) -> np.ndarray:
    """x (..., K + 1, C) with m - 1 points interpolated linearly between neighbours along
    axis -2: (..., m K + 1, C); point m k is x[..., k, :]."""
    frac = (np.arange(m) / m)[:, None]
    a, b = x[..., :-1, None, :], x[..., 1:, None, :]
    inner = (a + frac * (b - a)).reshape(*x.shape[:-2], -1, x.shape[-1])
    return np.concatenate([inner, x[..., -1:, :]], axis=-2)


def free_distance(gap: np.ndarray, reach: np.ndarray | float, in_arc: np.ndarray,
                  step: np.ndarray) -> np.ndarray:
    """The "free" ``dist`` (V, W): the arc length travelled before the first hit, inf if none.

    gap (V, W, J + 1, M): the robot's centre distance to M obstacles at J + 1 points along each
    arc (point 0 its start); reach (M,) or scalar: the hit distance; in_arc (V, W, J + 1):
    points inside the arc; step (V, 1): the arc length between two points. Point j >= 1 hits
    an obstacle when its gap is below reach and it approaches it (gap smaller than at point
    j - 1), so an arc leaving, or keeping its distance to, an obstacle the robot is already
    near is not stopped by it. The hit is interpolated linearly between points j - 1 and j
    (where the gap crosses reach; point j - 1 itself when it is already within reach).
    """
    before, after = gap[..., :-1, :], gap[..., 1:, :]  # points j - 1 and j, j = 1..J
    hit = (after < reach) & (after < before - APPROACH_EPS) & in_arc[..., 1:, None]
    first = hit.argmax(axis=-2)  # (V, W, M): j - 1 of the first hit
    g0 = np.take_along_axis(before, first[..., None, :], axis=-2)[..., 0, :]
    g1 = np.take_along_axis(after, first[..., None, :], axis=-2)[..., 0, :]
    frac = np.clip((g0 - reach) / np.where(g0 > g1, g0 - g1, 1.0), 0.0, 1.0)
    travelled = np.where(hit.any(axis=-2), (first + frac) * step[..., None], np.inf)
    return travelled.min(axis=-1)


def evaluate(o: Observation, params: DWAParams | None = None,
             limits: UnicycleLimits | None = None) -> DWADecision:
    """Score every arc of the dynamic window and choose (see the module docstring)."""
    p = params or DWAParams()
    lim = limits or UnicycleLimits()
    v0, w0 = (float(c) for c in o.robot_command)
    v_lo, v_hi, w_lo, w_hi = window(v0, w0, p, lim)
    speeds = samples(v_lo, v_hi, p.v_resolution)
    yaw_rates = samples(w_lo, w_hi, p.yaw_rate_resolution)
    K = p.steps
    traj = arcs(o.robot_state, speeds, yaw_rates, p.dt, K)  # (V, W, K+1, 3)
    pts = traj[..., :2]
    goal = o.robot_goal
    # an arc ends at its first state within goal_stop of the goal
    near = np.linalg.norm(pts - goal, axis=-1) <= p.goal_stop
    ends = np.where(near.any(axis=-1), near.argmax(axis=-1), K)
    in_arc = np.arange(K + 1) <= ends[..., None]  # (V, W, K+1)
    dist = np.full(ends.shape, p.max_d)
    start = o.robot_position
    free = p.dist_measure == "free"
    m = FREE_SUBSTEPS if free else 1
    if free:  # J = m K points: the states and m - 1 between each two
        pts = refine(pts, m)  # (V, W, J+1, 2)
        in_arc = in_arc[..., -(-np.arange(m * K + 1) // m)]  # point j: with state ceil(j / m)
        step = np.abs(speeds)[:, None] * (p.dt / m)  # (V, 1): arc length between two points
    if o.n_humans:
        t = np.arange(m * K + 1)[:, None, None] * (p.dt / m)
        vel = o.human_velocities if p.prediction == "cv" else np.zeros_like(o.human_velocities)
        humans = o.human_positions[None] + t * vel[None]  # (J+1, N, 2)
        gap = np.linalg.norm(pts[..., None, :] - humans, axis=-1)  # (V, W, J+1, N)
        reach = o.robot_radius + o.human_radii + HUMAN_CLEARANCE  # (N,)
        if free:
            d = free_distance(gap, reach, in_arc, step)
        else:
            hit = (gap < reach) & in_arc[..., None]
            to_human = np.linalg.norm(humans - start, axis=-1)  # (K+1, N)
            d = np.where(hit, to_human, np.inf).min(axis=(-2, -1))
        dist = np.minimum(dist, d)
    if o.obstacles.shape[0]:
        segs = o.obstacles.reshape(-1, 2, 2)
        gap = point_segment_distance(pts, segs).reshape(*pts.shape[:-1], -1)  # (V, W, J+1, S)
        reach = o.robot_radius + SEGMENT_CLEARANCE
        if free:
            d = free_distance(gap, reach, in_arc, step)
        else:
            hit = (gap < reach) & in_arc[..., None]
            to_seg = point_segment_distance(start, segs)[0]  # (S,)
            d = np.where(hit, to_seg, np.inf).min(axis=(-2, -1))
        dist = np.minimum(dist, d)
    last = np.take_along_axis(traj, ends[..., None, None], axis=2)[..., 0, :]  # (V, W, 3)
    bearing = np.arctan2(goal[1] - last[..., 1], goal[0] - last[..., 0]) - last[..., 2]
    heading = math.pi - np.abs(np.arctan2(np.sin(bearing), np.cos(bearing)))
    V = speeds[:, None]
    W = yaw_rates[None, :]
    admissible = (V <= np.sqrt(2.0 * dist * p.acceleration)) & (
        np.abs(W) <= np.sqrt(2.0 * dist * p.yaw_acceleration))
    score = (p.heading_gain * heading / math.pi + p.dist_gain * dist / p.max_d
             + p.speed_gain * V / p.speed_scale)
    score = np.where(admissible, score, -np.inf)
    if not admissible.any():
        lo, hi = lim.velocity_bounds(v0, p.dt)
        cmd, reason = (min(max(0.0, lo), hi), 0.0), "no_admissible_arc"
    else:
        i, j = np.unravel_index(int(np.argmax(score)), score.shape)
        cmd, reason = (float(speeds[i]), float(yaw_rates[j])), "arc"
        if abs(cmd[0]) < STUCK_SPEED and abs(v0) < STUCK_SPEED:
            a_lo, a_hi = lim.angular_bounds(w0, p.dt)
            cmd, reason = (cmd[0], min(max(-p.unstuck_yaw_rate, a_lo), a_hi)), "unstuck"
    return DWADecision(speeds, yaw_rates, traj, ends, dist, heading, admissible, score, cmd,
                       reason)


class DWAPolicy:
    """The DWA baseline as a `Policy` (stateless: the current (v, w) is observed).

    Args:
        params: a `DWAParams` (default: the original's); or keyword changes to it, e.g.
            ``DWAPolicy(prediction="cv")``.
        limits: the simulated robot's unicycle limits, intersected with the DWA's window.
    """

    name = "dwa"

    def __init__(self, params: DWAParams | None = None, limits: UnicycleLimits | None = None,
                 **changes: Any) -> None:
        if params is not None and not isinstance(params, DWAParams):
            raise PolicyError(f"params must be DWAParams, got {params!r}")
        try:
            self.params = DWAParams(**{**(params.__dict__ if params else {}), **changes})
        except TypeError as exc:
            raise PolicyError(f"unknown DWA parameter: {exc}") from None
        self.limits = limits or UnicycleLimits()
        self.last: DWADecision | None = None

    def reset(self) -> None:
        self.last = None

    def decide(self, obs: Obs) -> DWADecision:
        """The full decision (all arcs and scores) for this observation."""
        return evaluate(observe(obs), self.params, self.limits)

    def act(self, obs: Obs, privileged: Mapping[str, Any] | None = None) -> tuple[float, float]:
        self.last = self.decide(obs)
        return command(self.last.command, self.name)
