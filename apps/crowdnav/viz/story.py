"""What is happening at a state of an `EpisodeRecord`, in words, for panel titles and
animation captions: "t = 2.0 s: waits for human 1 at the door". Read from the record only
(positions, velocities, controls, goal, walls), never from solver internals."""

from __future__ import annotations

import numpy as np

from crowdnav.sim.metrics import arrival_step, collision_mask, reached_goal
from crowdnav.sim.record import EpisodeRecord

from .style import human_label

WAIT_SPEED = 0.1
"""Below this speed (m/s) the robot is waiting (or standing still)."""
CLOSE = 0.45
"""A human whose surface is closer than this (m) to the robot's is being passed or waited for."""
AT_DOOR = 0.7
"""The robot (or a human) within this distance (m) of a door's centre is at the door."""
BESIDE = 0.5
"""A human is beside the robot when the cosine of its bearing from the robot's heading is within
+-BESIDE (60 to 120 degrees off); ahead above it, behind below."""
MAKES_WAY_SPEED = 0.1
"""A close human moving away from the robot faster than this (m/s) makes way."""
DOOR_GAPS = (0.5, 2.5)
"""Gaps (m) between two collinear wall segments counted as a door."""


def format_time(t: float) -> str:
    """Seconds with one or two decimals, as the record's 0.25 s steps need: 2.0, 2.25, -1.5."""
    text = f"{t:.2f}"
    return text[:-1] if text.endswith("0") else text


def find_doors(obstacles: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, unit normal) of every door: a gap of `DOOR_GAPS` metres between the nearest
    ends of two collinear wall segments (the doorway's two half walls)."""
    doors = []
    segs = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2, 2)
    for a in range(len(segs)):
        for b in range(a + 1, len(segs)):
            d = segs[a, 1] - segs[a, 0]
            length = np.linalg.norm(d)
            if length == 0:
                continue
            u = d / length
            normal = np.array([-u[1], u[0]])
            # Collinear: both ends of b lie on a's line.
            if np.max(np.abs((segs[b] - segs[a, 0]) @ normal)) > 1e-6:
                continue
            ends = [(p, q) for p in segs[a] for q in segs[b]]
            p, q = min(ends, key=lambda pq: np.linalg.norm(pq[0] - pq[1]))
            if DOOR_GAPS[0] <= np.linalg.norm(p - q) <= DOOR_GAPS[1]:
                doors.append(((p + q) / 2, normal))
    return doors


def _place(record: EpisodeRecord, position: np.ndarray, doors) -> str:
    """" at the door" / " through the door" / "" for the robot at `position`."""
    start, goal = record.robot_positions[record.head_start_steps], record.robot_goal
    for centre, normal in doors:
        side = lambda p, c=centre, n=normal: np.sign((p - c) @ n)
        if np.linalg.norm(position - centre) <= AT_DOOR:
            return " at the door"
        if side(start) != side(goal) and side(position) == side(goal):
            return " through the door"
    return ""


def clock(record: EpisodeRecord, k: int) -> str:
    """The time of state k on the robot's clock; the humans' head start named as such
    ("humans' head start, t = -1.5 s")."""
    if not 0 <= k <= record.n_steps:
        raise IndexError(f"state index must be in [0, {record.n_steps}], got {k}")
    t = f"t = {format_time(float(record.times[k]))} s"
    return f"humans' head start, {t}" if k < record.head_start_steps else t


def activity(record: EpisodeRecord, k: int) -> str:
    """What the robot does at state k ("waits for human 1 at the door")."""
    if not 0 <= k <= record.n_steps:
        raise IndexError(f"state index must be in [0, {record.n_steps}], got {k}")
    if k < record.head_start_steps:
        return "the robot waits; its clock starts at t = 0"
    return _activity(record, k)


def describe_state(record: EpisodeRecord, k: int) -> str:
    """A short sentence about state k: the clock and what the robot is doing."""
    if k < record.head_start_steps:
        return clock(record, k)
    return f"{clock(record, k)}: {activity(record, k)}"


def _activity(record: EpisodeRecord, k: int) -> str:
    head = record.head_start_steps
    robot = record.robot_positions[k]
    doors = find_doors(record.obstacles)
    place = _place(record, robot, doors)
    arrival = arrival_step(record)
    if arrival is not None and k - head >= arrival:
        return "reaches the goal" if k - head == arrival else "at the goal"
    nearest = None
    if record.n_humans:
        offsets = record.human_positions[k] - robot
        gaps = np.linalg.norm(offsets, axis=1) - record.robot_radius - record.human_radii
        j = int(np.argmin(gaps))
        heading = np.array([np.cos(record.robot_headings[k]), np.sin(record.robot_headings[k])])
        cos = float(offsets[j] @ heading / max(float(np.linalg.norm(offsets[j])), 1e-9))
        nearest = (j, float(gaps[j]), cos)
    if collision_mask(record)[k]:
        return f"touches human {human_label(nearest[0])}"
    if k == head:
        blocker = _door_blocker(record, k, doors)
        return "sets off for the goal" + (f"; human {blocker} is in the door" if blocker else "")
    speed = float(np.linalg.norm(record.robot_velocities[k]))
    backing = record.robot_controls[k - 1, 0] < -0.05
    if k == record.n_steps and speed < WAIT_SPEED:
        left = float(np.linalg.norm(robot - record.robot_goal))
        return f"stopped {left:.1f} m short of the goal" + place
    if nearest is not None and nearest[1] < CLOSE + 0.5 and backing:
        return f"backs away from human {human_label(nearest[0])}" + place
    if speed < WAIT_SPEED:
        if nearest is not None and nearest[2] > 0 and nearest[1] < CLOSE + 0.5:
            return f"waits for human {human_label(nearest[0])}" + place
        return "stands still" + place
    if nearest is not None and nearest[1] < CLOSE:
        j, _, cos = nearest
        if cos < -BESIDE:
            return f"moves on{place}, human {human_label(j)} close behind"
        if _makes_way(record, k, j):
            return f"human {human_label(j)} makes way{place}"
        if cos > BESIDE:
            return f"comes close to human {human_label(j)}{place}"
        return f"passes human {human_label(j)}{place}"
    if reached_goal(robot, record.robot_goal, 3 * record.robot_radius):
        return "arrives at the goal"
    return f"heads for the goal at {speed:.1f} m/s" + place


def _door_blocker(record: EpisodeRecord, k: int, doors) -> str | None:
    """The id of a human standing in a door at state k, if any."""
    for centre, _ in doors:
        dist = np.linalg.norm(record.human_positions[k] - centre, axis=1)
        if dist.size and dist.min() <= AT_DOOR / 2:
            return human_label(int(np.argmin(dist)))
    return None


def _makes_way(record: EpisodeRecord, k: int, j: int) -> bool:
    """Whether human j moves away from the robot at state k (faster than MAKES_WAY_SPEED)."""
    away = record.human_positions[k, j] - record.robot_positions[k]
    away /= max(float(np.linalg.norm(away)), 1e-9)
    return bool(record.human_velocities[k, j] @ away > MAKES_WAY_SPEED)
