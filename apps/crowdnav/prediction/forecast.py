"""Forecasters: ORCA scene rollouts from sampled goals, and the constant-velocity baseline.

A *scene* is one recording at one step t: every agent present at t and t-1 (so that it has
a velocity) takes part in the rollout; the agents with a full 8-step history and 12-step
future are the ones scored. Nothing after t is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from crowdnav.orca import OrcaLines, compute_velocities_batch
from crowdnav.orca.relaxed import DEFAULT_SLACK_PENALTY, RelaxedRows, solve_relaxed_rows

from .data import DT, OBS_LEN, PRED_LEN, Recording
from .goals import GoalModel, history_features

MODES = ("exact", "relaxed")
GOALS = ("kde", "velocity")
WEIGHTINGS = ("joint", "uniform")


@dataclass(frozen=True)
class OrcaForecastConfig:
    """ORCA rollout settings (SI units).

    n_samples: joint goal samples per scene (2000 as the paper); radius: agent radius;
    time_horizon: ORCA's tau for agent pairs; neighbor_dist, max_neighbors: RVO2's
    neighbour limits; speed_factor: max speed = speed_factor * max(preferred speed,
    observed average speed); mode: ``exact`` (RVO2 LP2/LP3) or ``relaxed`` (the paper's
    relaxed ORCA with penalty ``slack_penalty``); goal: ``kde`` (sampled goals) or
    ``velocity`` (goal = current position + last observed velocity * T_p, SICNav-np's
    estimate; deterministic, one rollout); weighting: ``joint`` (importance weights from the
    sum of the agents' goal log-likelihoods) or ``uniform``; ml_points: weighted draws the
    ML rule ranks (see :func:`crowdnav.prediction.metrics.most_likely`).
    """

    n_samples: int = 2000
    radius: float = 0.15
    time_horizon: float = 1.0
    neighbor_dist: float = 3.0
    max_neighbors: int = 5
    speed_factor: float = 1.3
    mode: str = "exact"
    goal: str = "kde"
    weighting: str = "uniform"
    slack_penalty: float = DEFAULT_SLACK_PENALTY
    ml_points: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("n_samples", "max_neighbors", "ml_points"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        for name in ("radius", "time_horizon", "neighbor_dist", "speed_factor",
                     "slack_penalty"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"{name} must be a finite positive number, got {v!r}")
        for name, allowed in (("mode", MODES), ("goal", GOALS), ("weighting", WEIGHTINGS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, "
                                 f"got {getattr(self, name)!r}")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class SceneForecast:
    """Rollouts of one scene: ``trajectories (N, n, 12, 2)``, ``weights (N,)`` summing to 1
    (per the config's weighting), ``joint_weights (N,)`` (the importance weights, whatever
    the config), ``agents (n,)`` recording columns, ``lp3_fraction`` of ORCA solves that
    needed LP3 (or the relaxed QP)."""

    trajectories: np.ndarray
    weights: np.ndarray
    joint_weights: np.ndarray
    agents: np.ndarray
    lp3_fraction: float


def scene_histories(rec: Recording, step: int, obs_len: int = OBS_LEN
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(agent columns (n,), histories (n, obs_len, 2) with NaN before an agent appears) of
    the agents present at ``step`` and ``step - 1``."""
    if not 1 <= step < rec.positions.shape[0]:
        raise ValueError(f"step must be in 1..{rec.positions.shape[0] - 1}, got {step}")
    pres = rec.present
    agents = np.flatnonzero(pres[step] & pres[step - 1])
    lo = step - obs_len + 1
    hist = np.full((len(agents), obs_len, 2), np.nan)
    src = rec.positions[max(lo, 0): step + 1][:, agents]
    hist[:, obs_len - src.shape[0]:] = src.transpose(1, 0, 2)
    return agents, hist


def _orca_step(cfg: OrcaForecastConfig, pos, vel, pref, vmax):
    kw = dict(time_horizon=cfg.time_horizon, time_horizon_obst=cfg.time_horizon, dt=DT,
              neighbor_dist=cfg.neighbor_dist, max_neighbors=cfg.max_neighbors)
    if cfg.mode == "exact":
        return compute_velocities_batch(pos, vel, pref, cfg.radius, vmax, None, **kw)
    # Relaxed ORCA: where the ORCA lines and the speed disc intersect, LP2's answer is the
    # relaxed QP's up to O(multipliers / M) (<= 1e-3 m/s in the tests at M = 1e6); only the
    # agents LP2 fails for (LP3) are solved as the relaxed QP.
    out, lp3, lines = compute_velocities_batch(pos, vel, pref, cfg.radius, vmax, None,
                                               lines=True, **kw)
    idx = np.flatnonzero(lp3.reshape(-1))
    if idx.size:
        rows = RelaxedRows.from_lines(OrcaLines(
            lines.points[idx], lines.directions[idx], lines.counts[idx], lines.n_obstacle[idx],
            lines.neighbours[idx]))
        sol = solve_relaxed_rows(rows, pref.reshape(-1, 2)[idx], vmax.reshape(-1)[idx],
                                 cfg.slack_penalty)
        flat = out.reshape(-1, 2)
        flat[idx] = sol.velocities
    return out, lp3


def rollout(cfg: OrcaForecastConfig, hist: np.ndarray, goals: np.ndarray,
            pred_len: int = PRED_LEN) -> tuple[np.ndarray, float]:
    """ORCA rollouts of a whole scene for each joint goal sample.

    hist (n, H, 2) histories (last two rows finite); goals (N, n, 2). Each agent prefers
    velocity ``v_pref * unit(goal - p)`` (``v_pref = |goal - p_0| / T_p``, at most the step
    that reaches the goal), starts at its last observed velocity, and is capped at
    ``speed_factor * max(v_pref, observed average speed)``. Returns (trajectories
    (N, n, pred_len, 2), fraction of solves that needed LP3)."""
    N, n, _ = goals.shape
    horizon = pred_len * DT
    p = np.repeat(hist[None, :, -1], N, axis=0)  # writable copies (N, n, 2)
    v = np.repeat(((hist[:, -1] - hist[:, -2]) / DT)[None], N, axis=0)
    speed, _, _ = history_features(hist)
    d = goals - p
    v_pref = np.sqrt(np.einsum("bik,bik->bi", d, d)) / horizon  # (N, n)
    vmax = cfg.speed_factor * np.maximum(v_pref, speed[None, :]) + 1e-6
    out = np.empty((N, n, pred_len, 2))
    lp3_count = 0
    for k in range(pred_len):
        if k:
            np.subtract(goals, p, out=d)
        dist = np.sqrt(np.einsum("bik,bik->bi", d, d))
        gain = np.minimum(v_pref, dist / DT) / np.maximum(dist, 1e-12)
        pref = d * gain[..., None]
        v, lp3 = _orca_step(cfg, p, v, pref, vmax)
        p += DT * v
        out[:, :, k] = p
        lp3_count += int(lp3.sum())
    return out, lp3_count / (N * n * pred_len)


def forecast_scene(cfg: OrcaForecastConfig, goal_model: GoalModel | None, rec: Recording,
                   step: int, seed: int | np.random.Generator) -> SceneForecast:
    """Goal samples, importance weights and ORCA rollouts for ``rec`` at ``step``."""
    agents, hist = scene_histories(rec, step)
    horizon = PRED_LEN * DT
    if cfg.goal == "velocity":
        goals = (hist[:, -1] + (hist[:, -1] - hist[:, -2]) / DT * horizon)[None]
        logw = np.zeros(1)
    else:
        if goal_model is None:
            raise ValueError("goal='kde' needs a fitted GoalModel")
        g, logp = goal_model.sample(hist, cfg.n_samples, seed)  # (n, N, 2), (n, N)
        goals = g.transpose(1, 0, 2)
        logw = logp.sum(0)  # joint log-likelihood of each joint sample
    joint = np.exp(logw - logw.max())
    joint /= joint.sum()
    w = joint if cfg.weighting == "joint" else np.full(len(joint), 1.0 / len(joint))
    traj, lp3 = rollout(cfg, hist, np.ascontiguousarray(goals))
    return SceneForecast(traj, w, joint, agents, lp3)


def constant_velocity(obs: np.ndarray, pred_len: int = PRED_LEN) -> np.ndarray:
    """CVMM: the last observed velocity (finite difference) held for pred_len steps.
    obs (S, H, 2) -> (S, pred_len, 2)."""
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[1] < 2 or obs.shape[2] != 2:
        raise ValueError(f"obs must have shape (S, H >= 2, 2), got {obs.shape}")
    v = obs[:, -1] - obs[:, -2]
    return obs[:, -1, None] + v[:, None] * np.arange(1, pred_len + 1)[None, :, None]
