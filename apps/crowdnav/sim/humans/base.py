"""What a human model sees each step, and the protocol every human model implements."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class HumanContext:
    """The scene at the start of a step, as the humans perceive it (the robot is visible).

    Human arrays are agent-major: positions/velocities/pref_velocities (n, 2), radii and
    speeds (n,) (preferred speed = maximum speed). `segments` (m, 2, 2) with `segment_kinds`.
    """

    positions: np.ndarray
    velocities: np.ndarray
    pref_velocities: np.ndarray
    radii: np.ndarray
    speeds: np.ndarray
    robot_position: np.ndarray
    robot_velocity: np.ndarray
    robot_radius: float
    robot_max_speed: float
    segments: np.ndarray
    segment_kinds: tuple[str, ...]
    dt: float


class HumanModel(Protocol):
    """A crowd model: maps the scene to the humans' new velocities (n, 2)."""

    name: str
    native_rule: str
    """Its own preferred-velocity rule (`crowdnav.crowd_rules.PREFERRED_VELOCITY_RULES`), used
    when a scenario asks for ``preferred_velocity_rule="native"``; a model without it gets
    "arrive"."""

    def reset(self, segments: np.ndarray, segment_kinds: tuple[str, ...]) -> None:
        """Prepare for a new episode with these static obstacles (e.g. build caches)."""

    def velocities(self, context: HumanContext) -> np.ndarray:
        """New velocities (n, 2) of the humans for this step."""
