"""The observation: a gymnasium `Dict` of float64 arrays, and the typed object planners use.

Keys (N humans, M segments)::

    robot_position (2,)      robot centre (m)
    robot_heading (1,)       heading in [-pi, pi] (rad)
    robot_velocity (2,)      Cartesian velocity over the last step (m/s)
    robot_command (2,)       last applied control: (v, w) for the unicycle, (vx, vy) holonomic
    robot_goal (2,)          goal position (m)
    robot_radius (1,)
    human_positions (N, 2)   human centres (m), noisy if observation noise is configured
    human_velocities (N, 2)  human velocities over the last step (m/s)
    human_radii (N,)
    obstacles (M, 2, 2)      static line segments
    time (1,)                seconds since the start

Privileged information (human goals and preferred speeds) is *not* observed; it is in `info`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

OBS_KEYS = (
    "robot_position", "robot_heading", "robot_velocity", "robot_command", "robot_goal",
    "robot_radius", "human_positions", "human_velocities", "human_radii", "obstacles", "time",
)  # fmt: skip


def observation_space(n_humans: int, n_obstacles: int) -> spaces.Dict:
    """The `Dict` space for N humans and M segments."""
    inf = np.inf
    box = lambda shape, low=-inf, high=inf: spaces.Box(low, high, shape=shape, dtype=np.float64)
    return spaces.Dict(
        {
            "robot_position": box((2,)),
            "robot_heading": box((1,), -math.pi, math.pi),
            "robot_velocity": box((2,)),
            "robot_command": box((2,)),
            "robot_goal": box((2,)),
            "robot_radius": box((1,), 0.0),
            "human_positions": box((n_humans, 2)),
            "human_velocities": box((n_humans, 2)),
            "human_radii": box((n_humans,), 0.0),
            "obstacles": box((n_obstacles, 2, 2)),
            "time": box((1,), 0.0),
        }
    )


@dataclass(frozen=True)
class Observation:
    """Typed, read-only view of an observation dict (same shapes, scalars unwrapped)."""

    robot_position: np.ndarray
    robot_heading: float
    robot_velocity: np.ndarray
    robot_command: np.ndarray
    robot_goal: np.ndarray
    robot_radius: float
    human_positions: np.ndarray
    human_velocities: np.ndarray
    human_radii: np.ndarray
    obstacles: np.ndarray
    time: float

    @classmethod
    def from_dict(cls, obs: dict) -> Observation:
        """Wrap a gymnasium observation; raises KeyError naming a missing key."""
        missing = [k for k in OBS_KEYS if k not in obs]
        if missing:
            raise KeyError(f"observation is missing keys {missing}")
        values = {k: np.array(obs[k], dtype=np.float64) for k in OBS_KEYS}
        for k in ("robot_heading", "robot_radius", "time"):
            values[k] = float(values[k].reshape(-1)[0])
        for v in values.values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        return cls(**values)

    def to_dict(self) -> dict:
        """Back to the gymnasium form."""
        out = {}
        for k in OBS_KEYS:
            v = getattr(self, k)
            out[k] = np.array([v]) if isinstance(v, float) else np.array(v)
        return out

    @property
    def n_humans(self) -> int:
        return int(self.human_positions.shape[0])

    @property
    def robot_state(self) -> np.ndarray:
        """(x, y, heading) as used by `crowdnav.robot.step_unicycle`."""
        return np.array([*self.robot_position, self.robot_heading])
