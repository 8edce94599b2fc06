"""Trivial reference policies (for benchmarks, smoke tests and examples), observation -> action."""

from __future__ import annotations

import math

import numpy as np

from crowdnav.robot import DEFAULT_V_MAX, DEFAULT_W_MAX, wrap_angle
from crowdnav.sim.observation import Observation

HEADING_GAIN = 2.0
"""Angular velocity per radian of heading error (1/s)."""


def go_straight(obs: dict[str, np.ndarray]) -> np.ndarray:
    """Full speed ahead, steering towards the goal; ignores humans."""
    o = Observation.from_dict(obs)
    offset = o.robot_goal - o.robot_position
    error = wrap_angle(math.atan2(offset[1], offset[0]) - o.robot_heading)
    w = max(-DEFAULT_W_MAX, min(DEFAULT_W_MAX, HEADING_GAIN * error))
    return np.array([DEFAULT_V_MAX, w])


def go_to_goal_and_stop(obs: dict[str, np.ndarray]) -> np.ndarray:
    """`go_straight`, braking to a stop on the goal (useful to keep the robot in the scene)."""
    o = Observation.from_dict(obs)
    action = go_straight(obs)
    action[0] = min(DEFAULT_V_MAX, float(np.linalg.norm(o.robot_goal - o.robot_position)))
    return action


def stand_still(obs: dict[str, np.ndarray]) -> np.ndarray:
    """Never move."""
    return np.zeros(2)


POLICIES = {"go_straight": go_straight, "go_to_goal_and_stop": go_to_goal_and_stop,
            "stand_still": stand_still}  # fmt: skip
