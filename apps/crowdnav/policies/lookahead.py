"""The value-based RL policies' one-step lookahead (SARL, RGL), in numpy (no torch needed).

Both policies pick the action of the original SICNav code's 31 (`ACTIONS`) that maximises

    Q(s, a) = r(s, a) + gamma^(dt * v_pref) * V(s'_a)

where s'_a is the state one step later: the robot moved by action a exactly as the simulator
moves it (the command clipped to the unicycle limits from the last applied command, the move cut
at a wall, `crowdnav.sim.geometry.move_with_walls`), the humans moved by one exact-ORCA step
(`crowdnav.orca.compute_velocities`; the paper's change from the constant-velocity propagation,
so that the comparison with SICNav is fair). The humans' step does not depend on the candidate
action (ORCA sees the robot's current state), so it is computed once per decision.

The original stepped its simulator's humans with their true goals; a policy here sees only the
observation, so each human's preferred velocity is its current velocity (the humans' goals are
privileged) and its speed limit `HUMAN_MAX_SPEED`.

States, world frame (the original's layout): robot (9,) = px, py, vx, vy, r, gx, gy, v_pref,
theta; human (5,) = px, py, vx, vy, r. `flat_observation` packs the current state, the 31
next robot states, the shared next human states and the 31 rewards into one float32 vector,
the training env's observation and the networks' input (`split_flat` undoes it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdnav.orca import build_obstacles, compute_velocities
from crowdnav.orca.params import ORCAParams
from crowdnav.robot import UnicycleLimits
from crowdnav.sim.config import DT
from crowdnav.sim.geometry import FREE_MOVE_MARGIN, move_with_walls
from crowdnav.sim.observation import Observation

ROBOT_V_PREF = 1.0
"""The original robot's preferred speed (m/s): scales the action speeds and the discount."""
SPEED_SAMPLES = 3
ROTATION_SAMPLES = 10
ROTATION_BOUND_PER_SECOND = 35.0
"""Heading changes per step lie in +-35 deg/s * dt (the original's 10 samples, endpoint off)."""
HUMAN_MAX_SPEED = 1.5
"""Speed limit of a human in the lookahead's ORCA step (the largest preferred speed simulated)."""
ROBOT_DIM = 9
HUMAN_DIM = 5
N_ACTIONS = 1 + SPEED_SAMPLES * ROTATION_SAMPLES
DUMMY_HUMAN_DISTANCE = 6.0
"""With no human observed, the networks see one standing human this far behind the robot."""


def build_actions(v_pref: float = ROBOT_V_PREF, dt: float = DT) -> np.ndarray:
    """The 31 actions (31, 2) as (speed m/s, heading change rad per step): stop, then every
    heading change x speed (e^(k/3) - 1) / (e - 1) * v_pref, k = 1..3 (the original's order)."""
    speeds = [(math.exp((k + 1) / SPEED_SAMPLES) - 1.0) / (math.e - 1.0) * v_pref
              for k in range(SPEED_SAMPLES)]
    bound = math.radians(ROTATION_BOUND_PER_SECOND * dt)
    rotations = np.linspace(-bound, bound, ROTATION_SAMPLES, endpoint=False)
    actions = [(0.0, 0.0)] + [(s, float(r)) for r in rotations for s in speeds]
    return np.array(actions, dtype=np.float64)


ACTIONS = build_actions()


@dataclass(frozen=True)
class RewardWeights:
    """The original's RL rewards (its env.config): success +1.5, collision with a human -0.75,
    wall contact -0.25, timeout -2, progress 0.225 per metre of goal distance gained, angular
    smoothness -0.03 per radian of heading change, linear smoothness -0.025 per m/s of speed
    change."""

    success: float = 1.5
    collision: float = -0.75
    wall: float = -0.25
    timeout: float = -2.0
    progress: float = 0.225
    angular_smoothness: float = -0.03
    linear_smoothness: float = -0.025

    def reward(self, *, success, collision, wall, progress, dtheta, dv, timeout=False):
        """The step reward; arguments are scalars or arrays of one shape (bools for events)."""
        return (self.success * np.asarray(success, float)
                + self.collision * np.asarray(collision, float)
                + self.wall * np.asarray(wall, float)
                + self.timeout * np.asarray(timeout, float)
                + self.progress * np.asarray(progress, float)
                + self.angular_smoothness * np.abs(dtheta)
                + self.linear_smoothness * np.abs(dv))


REWARDS = RewardWeights()


def robot_state(o: Observation, v_pref: float = ROBOT_V_PREF) -> np.ndarray:
    """The robot's state (9,) from an observation."""
    return np.array([*o.robot_position, *o.robot_velocity, o.robot_radius, *o.robot_goal,
                     v_pref, o.robot_heading])


def human_states(o: Observation) -> np.ndarray:
    """The humans' states (N, 5); one standing dummy `DUMMY_HUMAN_DISTANCE` behind the robot
    (away from its goal) when none is observed, so that the networks always get a set."""
    if o.n_humans:
        return np.column_stack([o.human_positions, o.human_velocities, o.human_radii])
    away = o.robot_position - o.robot_goal
    norm = float(np.hypot(*away))
    away = away / norm if norm > 1e-9 else np.array([-1.0, 0.0])
    p = o.robot_position + DUMMY_HUMAN_DISTANCE * away
    return np.array([[p[0], p[1], 0.0, 0.0, 0.3]])


def swept_free(p: np.ndarray, moves: np.ndarray, radius: float, segments: np.ndarray):
    """(K,) bool: the disc of `radius` moving from p by each of `moves` (K, 2) stays more than
    `FREE_MOVE_MARGIN` beyond `radius` from every segment (M, 2, 2), so that
    `move_with_walls` would return ``p + move`` untouched; a cheap vectorised pre-test (a move
    it does not clear goes through `move_with_walls`)."""
    k = moves.shape[0]
    if segments.shape[0] == 0:
        return np.ones(k, dtype=bool)
    a, b = segments[:, 0], segments[:, 1]               # (M, 2)
    e = p + moves                                        # (K, 2) move ends

    def point_to_segments(q, s0, s1):                    # q (..., 2) -> distances to s0-s1
        ab = s1 - s0
        denom = np.einsum("...d,...d->...", ab, ab)
        u = np.einsum("...d,...d->...", q - s0, ab) / np.where(denom > 0, denom, 1.0)
        u = np.clip(np.where(denom > 0, u, 0.0), 0.0, 1.0)
        return np.linalg.norm(q - (s0 + u[..., None] * ab), axis=-1)

    d_start = point_to_segments(p[None, None], a[None], b[None])            # (1, M)
    d_end = point_to_segments(e[:, None], a[None], b[None])                 # (K, M)
    d_a = point_to_segments(a[None], p[None, None], e[:, None])             # (K, M)
    d_b = point_to_segments(b[None], p[None, None], e[:, None])
    cross = lambda o, x, y: ((x[..., 0] - o[..., 0]) * (y[..., 1] - o[..., 1])
                             - (x[..., 1] - o[..., 1]) * (y[..., 0] - o[..., 0]))
    pp, ee, aa, bb = p[None, None], e[:, None], a[None], b[None]
    crossing = ((cross(aa, bb, pp) * cross(aa, bb, ee) <= 0)
                & (cross(pp, ee, aa) * cross(pp, ee, bb) <= 0))            # (K, M)
    gap = np.minimum(np.minimum(d_start, d_end), np.minimum(d_a, d_b))
    return ~np.any(crossing | (gap <= radius + FREE_MOVE_MARGIN), axis=1)


@dataclass
class Lookahead:
    """One decision's lookahead: current states, next states per action, rewards per action."""

    robot: np.ndarray
    """(9,) current robot state."""
    humans: np.ndarray
    """(N, 5) current human states."""
    next_robots: np.ndarray
    """(31, 9) robot state after each action."""
    next_humans: np.ndarray
    """(N, 5) human states after one ORCA step (the same for every action)."""
    rewards: np.ndarray
    """(31,) r(s, a)."""
    commands: np.ndarray
    """(31, 2) each action's (v, w) after the simulator's clip to the limits (before a wall
    cut: what the policy returns)."""


class LookaheadModel:
    """Builds a `Lookahead` from an observation (see the module docstring).

    Args:
        limits: the robot's unicycle limits (the simulator's clip, reproduced).
        orca: ORCA parameters of the humans' lookahead step.
        dt: the control step (s).
        rewards: the reward weights of r(s, a).
    """

    def __init__(self, limits: UnicycleLimits | None = None, orca: ORCAParams | None = None,
                 dt: float = DT, rewards: RewardWeights = REWARDS) -> None:
        self.limits = limits or UnicycleLimits()
        self.orca = orca or ORCAParams()
        self.dt = float(dt)
        self.weights = rewards
        self.actions = build_actions(ROBOT_V_PREF, self.dt)

    def commands(self, o: Observation) -> np.ndarray:
        """(31, 2) the actions as (v, w) commands clipped as the simulator clips them
        (`crowdnav.robot.clip_to_limits` from the last applied command, vectorised)."""
        v_prev, w_prev = (float(c) for c in o.robot_command)
        v_lo, v_hi = self.limits.velocity_bounds(v_prev, self.dt)
        w_lo, w_hi = self.limits.angular_bounds(w_prev, self.dt)
        return np.column_stack([np.clip(self.actions[:, 0], v_lo, v_hi),
                                np.clip(self.actions[:, 1] / self.dt, w_lo, w_hi)])

    def next_humans(self, o: Observation, humans: np.ndarray) -> np.ndarray:
        """(N, 5) the humans after one exact-ORCA step; each prefers its current velocity, the
        robot is one more agent keeping its velocity."""
        if not o.n_humans:
            return humans.copy()  # the standing dummy stays
        p = self.orca
        positions = np.vstack([o.robot_position[None], o.human_positions])
        velocities = np.vstack([o.robot_velocity[None], o.human_velocities])
        radii = np.concatenate([[o.robot_radius], o.human_radii]) + p.radius_padding
        speeds = np.concatenate([[max(float(np.hypot(*o.robot_velocity)), 1e-6)],
                                 np.full(o.n_humans, HUMAN_MAX_SPEED)])
        vel = compute_velocities(
            positions, velocities, velocities, radii, speeds, build_obstacles(list(o.obstacles)),
            time_horizon=p.time_horizon, time_horizon_obst=p.time_horizon_obst, dt=self.dt,
            neighbor_dist=p.neighbor_dist, max_neighbors=p.max_neighbors,
        )[1:]  # fmt: skip
        out = humans.copy()
        out[:, 0:2] = o.human_positions + self.dt * vel
        out[:, 2:4] = vel
        return out

    def __call__(self, o: Observation) -> Lookahead:
        robot, humans = robot_state(o), human_states(o)
        next_humans = self.next_humans(o, humans)
        commands = self.commands(o)
        applied = commands.copy()  # the speed a wall cut leaves, as the simulator reports it
        dt, r = self.dt, o.robot_radius
        n_act = len(commands)
        next_robots = np.repeat(robot[None], n_act, axis=0)
        wall = np.zeros(n_act, dtype=bool)
        headings = o.robot_heading + dt * commands[:, 1]  # `crowdnav.robot.step_unicycle`
        moves = (commands[:, 0] * dt)[:, None] * np.array(
            [(math.cos(h), math.sin(h)) for h in headings.tolist()])
        free = swept_free(o.robot_position, moves, r, o.obstacles)
        next_robots[free, 0:2] = o.robot_position + moves[free]
        next_robots[free, 2:4] = (next_robots[free, 0:2] - o.robot_position) / dt
        next_robots[:, 8] = headings
        for k in np.flatnonzero(~free).tolist():  # only the moves that may touch a wall
            v, move = commands[k, 0], moves[k]
            cut = move_with_walls(o.robot_position, move, r, o.obstacles, slide=False)
            next_robots[k, 0:2] = cut.position
            next_robots[k, 2:4] = (cut.position - o.robot_position) / dt
            wall[k] = bool(cut.contacts)
            full = abs(v) * dt
            if cut.contacts and full > 0.0:
                applied[k, 0] = v * np.hypot(*(cut.position - o.robot_position)) / full
        goal_before = float(np.hypot(*(o.robot_position - o.robot_goal)))
        goal_after = np.hypot(*(next_robots[:, 0:2] - o.robot_goal).T)
        if o.n_humans:
            gaps = np.linalg.norm(next_robots[:, None, 0:2] - next_humans[None, :, 0:2], axis=2)
            collision = np.any(gaps < r + next_humans[None, :, 4], axis=1)
        else:
            collision = np.zeros(n_act, dtype=bool)
        rewards = self.weights.reward(
            success=goal_after < r, collision=collision, wall=wall,
            progress=goal_before - goal_after, dtheta=dt * applied[:, 1],
            dv=applied[:, 0] - o.robot_command[0],
        )  # fmt: skip
        return Lookahead(robot, humans, next_robots, next_humans, rewards, commands)


def flat_size(n_humans: int, n_actions: int = N_ACTIONS) -> int:
    """Length of `flat_observation` for N humans."""
    return ROBOT_DIM * (1 + n_actions) + 2 * HUMAN_DIM * n_humans + n_actions


def flat_observation(look: Lookahead) -> np.ndarray:
    """The lookahead as one float32 vector: robot, humans, next robots, next humans, rewards."""
    return np.concatenate([look.robot, look.humans.ravel(), look.next_robots.ravel(),
                           look.next_humans.ravel(), look.rewards]).astype(np.float32)


def split_flat(flat, n_humans: int, n_actions: int = N_ACTIONS):
    """Inverse of `flat_observation` on a batch (B, L) (numpy or torch): robot (B, 9), humans
    (B, N, 5), next robots (B, A, 9), next humans (B, N, 5), rewards (B, A)."""
    b, i = flat.shape[0], 0
    sizes = [ROBOT_DIM, HUMAN_DIM * n_humans, ROBOT_DIM * n_actions, HUMAN_DIM * n_humans,
             n_actions]
    parts = []
    for s in sizes:
        parts.append(flat[:, i:i + s])
        i += s
    if i != flat.shape[1]:
        raise ValueError(f"flat observation has length {flat.shape[1]}, expected {i} for "
                         f"{n_humans} humans")
    robot, humans, next_robots, next_humans, rewards = parts
    return (robot, humans.reshape(b, n_humans, HUMAN_DIM),
            next_robots.reshape(b, n_actions, ROBOT_DIM),
            next_humans.reshape(b, n_humans, HUMAN_DIM), rewards)


def step_reward(before: Observation, after: Observation, terminated: bool, truncated: bool,
                info: dict) -> float:
    """The RL reward of one simulated step (`RewardWeights`), from the observations around it
    and the env's info (success, collision, wall contacts)."""
    g = after.robot_goal
    progress = (float(np.hypot(*(before.robot_position - g)))
                - float(np.hypot(*(after.robot_position - g))))
    return float(REWARDS.reward(
        success=terminated, collision=info["collision"],
        wall=bool(info["wall_contacts"]["robot"]), timeout=truncated, progress=progress,
        dtheta=after.robot_command[1] * info["dt"],
        dv=after.robot_command[0] - before.robot_command[0],
    ))  # fmt: skip
