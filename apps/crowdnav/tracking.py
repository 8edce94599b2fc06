"""Human tracking for a real robot: a constant-velocity Kalman filter per human that turns noisy
position detections, one set per control step, into the positions and velocities a planner
observes; and `FilteredPolicy`, which puts it in front of any policy.

On a robot, detections give positions (with noise, sometimes missing), not velocities; the
planners need both. Finite differences of noisy positions amplify the noise by sqrt(2) / dt
(a 5 cm position noise is a 0.28 m/s velocity noise at dt = 0.25 s); the filter weighs the
detections against a constant-velocity motion model instead.

    tracker = HumanTracker(dt=0.25, position_std=0.05)
    positions, velocities = tracker.update(detections, ids)   # once per control step
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from crowdnav.sim.errors import ConfigError


@dataclass(frozen=True)
class TrackerParams:
    """Noise model of the filter (SI units).

    position_std: detection noise (m), per axis; acceleration_std: how much a walker's
    velocity may change (m/s^2, white-noise acceleration); initial_speed_std: prior std of a
    new track's velocity (m/s); max_missed: updates a track survives without a detection.
    """

    position_std: float = 0.05
    acceleration_std: float = 1.0
    initial_speed_std: float = 1.0
    max_missed: int = 4

    def __post_init__(self) -> None:
        for name in ("position_std", "acceleration_std", "initial_speed_std"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        m = self.max_missed
        if isinstance(m, bool) or not isinstance(m, int) or m < 0:
            raise ConfigError(f"max_missed must be an integer >= 0, got {m!r}")


class HumanTracker:
    """One constant-velocity Kalman filter per human id (state x, y, vx, vy).

    Args:
        dt: time between updates (s), the control period.
        params: the noise model (`TrackerParams`), or its fields as keywords.
    """

    def __init__(self, dt: float, params: TrackerParams | None = None, **fields: Any) -> None:
        if not (isinstance(dt, int | float) and not isinstance(dt, bool) and math.isfinite(dt)
                and dt > 0):
            raise ConfigError(f"dt must be a finite number of seconds > 0, got {dt!r}")
        if params is not None and fields:
            raise ConfigError("give either params or its fields, not both")
        self.dt = float(dt)
        self.params = params or TrackerParams(**fields)
        p, d = self.params, self.dt
        self._F = np.eye(4)
        self._F[0, 2] = self._F[1, 3] = d
        g = np.array([[0.5 * d * d, 0.0], [0.0, 0.5 * d * d], [d, 0.0], [0.0, d]])
        self._Q = (p.acceleration_std ** 2) * g @ g.T
        self._R = (p.position_std ** 2) * np.eye(2)
        self._tracks: dict[Any, list] = {}  # id -> [state (4,), covariance (4, 4), missed]

    def reset(self) -> None:
        """Forget every track (a new episode)."""
        self._tracks.clear()

    @property
    def ids(self) -> list:
        return list(self._tracks)

    def update(self, positions: np.ndarray, ids: Sequence[Any] | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """One step: predict every track by dt, correct those with a detection.

        Args:
            positions: (n, 2) detected positions (finite).
            ids: the detections' track ids (hashable, distinct); None: 0..n-1 (detections
                always in the same order, as in the simulator).
        Returns:
            (n, 2) positions and (n, 2) velocities of the detected humans, in input order.
        """
        z = np.asarray(positions, dtype=np.float64)
        if z.ndim != 2 or z.shape[1] != 2:
            raise ConfigError(f"positions must be an (n, 2) array, got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ConfigError(f"positions must be finite, got {z.tolist()!r}")
        ids = list(range(len(z))) if ids is None else list(ids)
        if len(ids) != len(z):
            raise ConfigError(f"ids must have one entry per detection ({len(z)}), got "
                              f"{len(ids)}")
        if len(set(ids)) != len(ids):
            raise ConfigError(f"ids must be distinct, got {ids!r}")
        for track in self._tracks.values():  # predict
            track[0] = self._F @ track[0]
            track[1] = self._F @ track[1] @ self._F.T + self._Q
            track[2] += 1
        out_p, out_v = np.zeros_like(z), np.zeros_like(z)
        v0 = self.params.initial_speed_std ** 2
        for k, (key, meas) in enumerate(zip(ids, z, strict=True)):
            if key not in self._tracks:  # a new track: at the detection, velocity unknown
                cov = np.diag([self._R[0, 0], self._R[1, 1], v0, v0])
                self._tracks[key] = [np.array([*meas, 0.0, 0.0]), cov, 0]
            else:
                x, P, _ = self._tracks[key]
                S = P[:2, :2] + self._R
                K = np.linalg.solve(S, P[:2, :]).T  # (4, 2) = P H^T S^-1
                x = x + K @ (meas - x[:2])
                P = P - K @ P[:2, :]
                self._tracks[key] = [x, 0.5 * (P + P.T), 0]
            out_p[k], out_v[k] = self._tracks[key][0][:2], self._tracks[key][0][2:]
        limit = self.params.max_missed
        for key in [k for k, t in self._tracks.items() if t[2] > limit]:
            del self._tracks[key]
        return out_p, out_v


class FilteredPolicy:
    """A policy (a `Policy`, a planner or a function) that sees tracked humans: each step the
    observation's human positions go through a `HumanTracker` (its velocities are ignored, as
    a robot's detector gives none) and the policy gets the filter's positions and velocities."""

    def __init__(self, policy: Any, tracker: HumanTracker, name: str | None = None) -> None:
        from crowdnav.policies.base import as_policy

        policy = as_policy(policy)  # a Policy, a planner or a function obs -> action
        if not isinstance(tracker, HumanTracker):
            raise TypeError(f"tracker must be a HumanTracker, got {tracker!r}")
        self.policy, self.tracker = policy, tracker
        self.name = name or f"{getattr(policy, 'name', type(policy).__name__)}+tracker"

    def reset(self) -> None:
        self.tracker.reset()
        self.policy.reset()

    def act(self, obs: Mapping[str, np.ndarray], privileged: Mapping[str, Any] | None = None
            ) -> tuple[float, float]:
        positions, velocities = self.tracker.update(
            np.asarray(obs["human_positions"], dtype=np.float64).reshape(-1, 2))
        filtered = dict(obs)
        filtered["human_positions"], filtered["human_velocities"] = positions, velocities
        return self.policy.act(filtered, privileged)

    def annotations(self) -> dict:
        inner = getattr(self.policy, "annotations", None)
        return dict(inner()) if callable(inner) else {}
