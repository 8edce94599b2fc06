"""Shared helpers of the policy tests: hand-made observations and short doorway episodes."""

from __future__ import annotations

import numpy as np
from crowdnav.sim import CrowdNavEnv


def observation(position=(0.0, 0.0), heading=0.0, command=(0.0, 0.0), goal=(5.0, 0.0),
                humans=(), human_velocities=None, radius=0.25, human_radius=0.3,
                obstacles=()) -> dict:
    """An observation dict; the robot's velocity follows from its command and heading."""
    hp = np.array(humans, float).reshape(-1, 2)
    hv = (np.zeros_like(hp) if human_velocities is None
          else np.array(human_velocities, float).reshape(-1, 2))
    v = float(command[0])
    return {
        "robot_position": np.array(position, float),
        "robot_heading": np.array([heading]),
        "robot_velocity": v * np.array([np.cos(heading), np.sin(heading)]),
        "robot_command": np.array(command, float),
        "robot_goal": np.array(goal, float),
        "robot_radius": np.array([radius]),
        "human_positions": hp,
        "human_velocities": hv,
        "human_radii": np.full(hp.shape[0], human_radius),
        "obstacles": np.array(obstacles, float).reshape(-1, 2, 2),
        "time": np.array([0.0]),
    }


def doorway_actions(policy, scenario: int, humans: int = 3, steps: int = 40):
    """(actions (T, 2), observations) of the first `steps` steps of a doorway test episode."""
    env = CrowdNavEnv("doorway", humans=humans, split="test")
    policy.reset()
    obs, info = env.reset(options={"scenario": scenario})
    actions, observations = [], []
    for _ in range(steps):
        action = policy.act(obs, info)
        actions.append(action)
        observations.append(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return np.array(actions, float), observations
