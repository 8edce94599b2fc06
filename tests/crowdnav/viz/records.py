"""A small synthetic `EpisodeRecord` with plans and predictions whose every state's story is
known (see `STORY`), with non-default dt, radii and head start so that nothing drawn can come
from hard-coded values."""

from __future__ import annotations

import math

import numpy as np
from crowdnav.sim.record import EpisodeRecord

DT = 0.5
HEAD_START = 2
ROBOT_RADIUS = 0.2
HUMAN_RADII = (0.35, 0.25)
HORIZON = 3
DOOR_WALLS = [[[-1.0, 0.0], [-0.5, 0.0]], [[0.5, 0.0], [1.0, 0.0]]]

STORY = [
    "humans' head start, t = -1.0 s",
    "humans' head start, t = -0.5 s",
    "t = 0.0 s: sets off for the goal; human 1 is in the door",
    "t = 0.5 s: heads for the goal at 1.0 m/s",
    "t = 1.0 s: waits for human 1 at the door",
    "t = 1.5 s: human 1 makes way at the door",
    "t = 2.0 s: reaches the goal",
]
"""`describe_state` of every state of `synthetic_record()`."""


def synthetic_record() -> EpisodeRecord:
    robot = np.array([[0, -1.5], [0, -1.5], [0, -1.5], [0, -1.0], [0, -0.5], [0, 0.5],
                      [0, 1.45]], dtype=float)
    robot_vel = np.array([[0, 0], [0, 0], [0, 0], [0, 1.0], [0, 0.02], [0, 1.0], [0, 0.5]])
    # Human 1 stands in the door, then steps aside (moving away from the robot); human 2 is
    # far away, standing.
    h1 = np.array([[0, 0.3]] * 5 + [[0.6, 0.6], [0.9, 0.6]], dtype=float)
    h1_vel = np.array([[0, 0]] * 5 + [[1.0, 0], [0.2, 0]], dtype=float)
    h2 = np.array([[-0.7, -3.0 + 0.1 * k] for k in range(7)])
    humans = np.stack([h1, h2], axis=1)
    human_vel = np.stack([h1_vel, np.tile([0.0, 0.2], (7, 1))], axis=1)
    steps = len(robot) - 1
    plans = [None] * HEAD_START + [
        robot[k] + np.array([[0.1 * i, 0.3 * i] for i in range(1, HORIZON + 1)])
        for k in range(HEAD_START, steps)]
    predictions = [None] * HEAD_START + [
        humans[k][:, None, :] + np.array([[-0.05 * i, 0.2 * i] for i in range(1, HORIZON + 1)])
        for k in range(HEAD_START, steps)]
    controls = np.array([[0, 0]] * HEAD_START + [[1.0, 0.0], [0.04, 0.0], [1.0, 0.0],
                                                  [1.0, 0.0]])
    return EpisodeRecord(
        dt=DT, robot_radius=ROBOT_RADIUS, robot_goal=[0.0, 1.5], robot_positions=robot,
        robot_headings=np.full(len(robot), math.pi / 2), robot_velocities=robot_vel,
        robot_controls=controls, human_radii=HUMAN_RADII, human_positions=humans,
        human_velocities=human_vel, obstacles=DOOR_WALLS, plans=plans, predictions=predictions,
        head_start_steps=HEAD_START,
        meta={"policy": "sicnav-p", "scenario": "doorway-blocked"},
    )  # fmt: skip
