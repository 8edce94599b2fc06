"""Robot models and kinodynamic limits, shared by the simulator and every planner.

Unicycle discretisation (exactly as the simulator integrates it, so that a planner's model and
the simulated robot never disagree)::

    x+     = x + dt * v * cos(theta + dt * w)
    y+     = y + dt * v * sin(theta + dt * w)
    theta+ = theta + dt * w

Acceleration limits act on the *signed* linear velocity between consecutive steps,
``-deceleration * dt <= v_k - v_{k-1} <= acceleration * dt``: linear constraints, as an MPC wants
them (``velocity_bounds`` returns the resulting interval).  No angular-acceleration limit unless
``angular_acceleration`` is set.

A holonomic robot (action = Cartesian velocity, speed limit only) is provided for the ORCA
baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

DEFAULT_RADIUS = 0.25
"""Robot radius (m)."""
DEFAULT_V_MIN = -0.95
"""Most negative linear velocity (m/s): the robot may reverse."""
DEFAULT_V_MAX = 0.95
"""Largest linear velocity (m/s)."""
DEFAULT_W_MAX = 1.047
"""Largest absolute angular velocity (rad/s)."""
DEFAULT_ACCELERATION = 0.5
"""Largest increase of the signed linear velocity per second (m/s^2)."""
DEFAULT_DECELERATION = 1.5
"""Largest decrease of the signed linear velocity per second (m/s^2)."""


def _require_finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _require_positive(name: str, value: float) -> None:
    _require_finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class UnicycleLimits:
    """Kinodynamic limits of the unicycle robot (SI units); validated at construction."""

    radius: float = DEFAULT_RADIUS
    v_min: float = DEFAULT_V_MIN
    v_max: float = DEFAULT_V_MAX
    w_max: float = DEFAULT_W_MAX
    acceleration: float = DEFAULT_ACCELERATION
    deceleration: float = DEFAULT_DECELERATION
    angular_acceleration: float | None = None

    def __post_init__(self) -> None:
        _require_positive("radius", self.radius)
        _require_finite("v_min", self.v_min)
        _require_positive("v_max", self.v_max)
        if self.v_min > 0.0:
            raise ValueError(f"v_min must be <= 0, got {self.v_min!r}")
        _require_positive("w_max", self.w_max)
        _require_positive("acceleration", self.acceleration)
        _require_positive("deceleration", self.deceleration)
        if self.angular_acceleration is not None:
            _require_positive("angular_acceleration", self.angular_acceleration)

    def velocity_bounds(self, v_prev: float, dt: float) -> tuple[float, float]:
        """Interval of linear velocities reachable in one step of length dt from v_prev."""
        lo = max(self.v_min, v_prev - self.deceleration * dt)
        hi = min(self.v_max, v_prev + self.acceleration * dt)
        if lo > hi:  # v_prev outside [v_min, v_max]: the box wins
            lo = hi = min(max(v_prev, self.v_min), self.v_max)
        return lo, hi

    def angular_bounds(self, w_prev: float, dt: float) -> tuple[float, float]:
        """Interval of angular velocities reachable in one step of length dt from w_prev."""
        lo, hi = -self.w_max, self.w_max
        if self.angular_acceleration is not None:
            lo = max(lo, w_prev - self.angular_acceleration * dt)
            hi = min(hi, w_prev + self.angular_acceleration * dt)
            if lo > hi:
                lo = hi = min(max(w_prev, -self.w_max), self.w_max)
        return lo, hi


@dataclass(frozen=True)
class HolonomicLimits:
    """Limits of the holonomic robot used by the ORCA baseline: a speed limit only."""

    radius: float = DEFAULT_RADIUS
    v_max: float = DEFAULT_V_MAX

    def __post_init__(self) -> None:
        _require_positive("radius", self.radius)
        _require_positive("v_max", self.v_max)


@dataclass(frozen=True)
class ClipResult:
    """An action after clipping to limits; `reasons` names every limit that was active.

    `requested` is the action as given, (`first`, `second`) the action applied: (v, w) for the
    unicycle, (vx, vy) for the holonomic robot.
    """

    first: float
    second: float
    requested: tuple[float, float]
    reasons: tuple[str, ...] = field(default_factory=tuple)

    @property
    def clipped(self) -> bool:
        """True when the applied action differs from the requested one."""
        return len(self.reasons) > 0

    @property
    def applied(self) -> tuple[float, float]:
        return (self.first, self.second)

    def as_dict(self) -> dict:
        """Plain-data form, for `info` dictionaries and JSON."""
        return {
            "clipped": self.clipped,
            "requested": list(self.requested),
            "applied": list(self.applied),
            "reasons": list(self.reasons),
        }


def _check_action_finite(values: tuple[float, float], names: tuple[str, str]) -> None:
    for name, value in zip(names, values, strict=True):
        if not math.isfinite(value):
            raise ValueError(f"action component {name} must be finite, got {value!r}")


def clip_to_limits(
    v: float,
    w: float,
    limits: UnicycleLimits,
    *,
    v_prev: float | None = None,
    w_prev: float | None = None,
    dt: float | None = None,
) -> ClipResult:
    """Clip a unicycle action (v, w) to `limits`, reporting which limits were active.

    Acceleration limits are applied when `v_prev` and `dt` are given (angular acceleration when
    `w_prev`, `dt` and `limits.angular_acceleration` are given). Raises ValueError for NaN/inf.
    """
    v, w = float(v), float(w)
    _check_action_finite((v, w), ("v", "w"))
    reasons: list[str] = []
    v_lo, v_hi = limits.v_min, limits.v_max
    if v_prev is not None and dt is not None:
        v_lo, v_hi = limits.velocity_bounds(float(v_prev), float(dt))
    v_new = min(max(v, v_lo), v_hi)
    if v_new != v:
        if v > limits.v_max or v < limits.v_min:
            reasons.append("v_max" if v > limits.v_max else "v_min")
        if v_new != min(max(v, limits.v_min), limits.v_max):
            reasons.append("acceleration" if v > v_new else "deceleration")
    w_lo, w_hi = -limits.w_max, limits.w_max
    if w_prev is not None and dt is not None:
        w_lo, w_hi = limits.angular_bounds(float(w_prev), float(dt))
    w_new = min(max(w, w_lo), w_hi)
    if w_new != w:
        if abs(w) > limits.w_max:
            reasons.append("w_max")
        if w_new != min(max(w, -limits.w_max), limits.w_max):
            reasons.append("angular_acceleration")
    return ClipResult(v_new, w_new, (v, w), tuple(reasons))


def clip_holonomic(vx: float, vy: float, limits: HolonomicLimits) -> ClipResult:
    """Clip a holonomic velocity (vx, vy) to the speed limit, keeping its direction."""
    vx, vy = float(vx), float(vy)
    _check_action_finite((vx, vy), ("vx", "vy"))
    speed = math.hypot(vx, vy)
    if speed > limits.v_max:
        scale = limits.v_max / speed
        return ClipResult(vx * scale, vy * scale, (vx, vy), ("v_max",))
    return ClipResult(vx, vy, (vx, vy))


def step_unicycle(state: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """One step of the unicycle discretisation; `state` is (x, y, theta), returns a new (3,) array.

    The heading is not wrapped, so that rollouts stay continuous (see `wrap_angle`).
    """
    x, y, theta = (float(s) for s in np.asarray(state, dtype=np.float64))
    heading = theta + dt * w
    return np.array(
        [x + dt * v * math.cos(heading), y + dt * v * math.sin(heading), heading],
        dtype=np.float64,
    )


def rollout_unicycle(state: np.ndarray, controls: np.ndarray, dt: float) -> np.ndarray:
    """States (H+1, 3) from applying controls (H, 2) of (v, w) to `state` with `step_unicycle`."""
    controls = np.asarray(controls, dtype=np.float64).reshape(-1, 2)
    states = np.empty((controls.shape[0] + 1, 3), dtype=np.float64)
    states[0] = np.asarray(state, dtype=np.float64)
    for k, (v, w) in enumerate(controls):
        states[k + 1] = step_unicycle(states[k], v, w, dt)
    return states


def holonomic_to_unicycle(vel: np.ndarray, theta: float, v_prev: float,
                          limits: UnicycleLimits, dt: float) -> tuple[float, float]:
    """Map a holonomic velocity to (v, w): w turns towards its direction within one step,
    v is its speed, both clipped to `limits` from v_prev (used by the planners' warm start,
    whose answers already satisfy the limits, and the ORCA robot baseline)."""
    speed = float(np.hypot(vel[0], vel[1]))
    dtheta = wrap_angle(math.atan2(vel[1], vel[0]) - theta) if speed > 1e-9 else 0.0
    w = min(max(dtheta / dt, -limits.w_max), limits.w_max)
    lo, hi = limits.velocity_bounds(v_prev, dt)
    return min(max(speed, lo), hi), w


def wrap_angle(theta: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi
