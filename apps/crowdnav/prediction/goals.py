"""Goal distributions from a training split.

Each training sample (8 observed + 12 future steps) is binned by two history features,
its average speed and its average tangential acceleration (a 2-D histogram with edges at
the marginal quantiles, so bins hold similar counts). In each bin, the end positions
(step 12) are fitted with a 2-D Gaussian KDE (Scott bandwidth). End positions live in the
agent's *history frame*: origin at the current position, x along the average historic
velocity, y to its left; with ``speed_scaled`` they are also divided by
``max(speed, min_speed) * T_p`` (a dimensionless goal, so that a bin transfers between
scenes whose walking speeds differ, e.g. the resampled ETH recording).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdnav.orca._jit import jit

from .data import DT


def history_features(obs: np.ndarray, dt: float = DT) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """(speed (S,), tangential acceleration (S,), heading (S, 2) unit) of histories
    ``obs (S, H, 2)``; leading NaN rows (a short history) are ignored, at least the last two
    rows must be finite. Speed is |mean velocity|; acceleration is the change of the
    finite-difference velocity from the first to the last observed step, per second,
    projected on the heading. A standing agent's heading is its last velocity's direction,
    else +x."""
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim != 3 or obs.shape[-1] != 2 or obs.shape[1] < 2:
        raise ValueError(f"obs must have shape (S, H >= 2, 2), got {obs.shape}")
    if not np.all(np.isfinite(obs[:, -2:])):
        raise ValueError("obs needs finite positions at its last two steps")
    ok = np.isfinite(obs[..., 0])
    first = np.argmax(ok, axis=1)  # first finite row (contiguous up to the end)
    S, H, _ = obs.shape
    rows = np.arange(S)
    n_steps = (H - 1 - first).astype(np.float64)
    mean_v = (obs[:, -1] - obs[rows, first]) / (n_steps[:, None] * dt)
    speed = np.linalg.norm(mean_v, axis=1)
    v_last = (obs[:, -1] - obs[:, -2]) / dt
    v_first = (obs[rows, first + 1] - obs[rows, first]) / dt
    heading = np.where(speed[:, None] > 1e-6, mean_v, v_last)
    hn = np.linalg.norm(heading, axis=1)
    heading = np.where(hn[:, None] > 1e-9, heading / np.maximum(hn, 1e-300)[:, None],
                       np.array([1.0, 0.0]))
    span = np.maximum(n_steps - 1.0, 1.0) * dt
    accel = np.where(n_steps >= 2, np.einsum("sk,sk->s", v_last - v_first, heading) / span,
                     0.0)
    return speed, accel, heading


@dataclass(frozen=True)
class GoalFrame:
    """Maps world end positions to the history frame and back (per sample)."""

    origin: np.ndarray  # (S, 2)
    heading: np.ndarray  # (S, 2) unit
    scale: np.ndarray  # (S,)

    def to_local(self, world: np.ndarray) -> np.ndarray:
        """world (S, ..., 2) -> local, same shape."""
        extra = world.ndim - 2
        o = self.origin.reshape(self.origin.shape[:1] + (1,) * extra + (2,))
        h = self.heading.reshape(o.shape)
        s = self.scale.reshape(self.scale.shape + (1,) * extra)
        d = world - o
        x = d[..., 0] * h[..., 0] + d[..., 1] * h[..., 1]
        y = -d[..., 0] * h[..., 1] + d[..., 1] * h[..., 0]
        return np.stack([x, y], axis=-1) / s[..., None]

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """local (S, ..., 2) -> world, same shape."""
        extra = local.ndim - 2
        o = self.origin.reshape(self.origin.shape[:1] + (1,) * extra + (2,))
        h = self.heading.reshape(o.shape)
        s = self.scale.reshape(self.scale.shape + (1,) * extra)
        lx = local[..., 0] * s
        ly = local[..., 1] * s
        x = lx * h[..., 0] - ly * h[..., 1]
        y = lx * h[..., 1] + ly * h[..., 0]
        return o + np.stack([x, y], axis=-1)


@jit
def _grid_logpdf(data, inv, lognorm, gx, gy, out):
    n = data.shape[0]
    a = inv[0, 0]
    c = inv[0, 1] + inv[1, 0]
    e = inv[1, 1]
    for i in range(gx.shape[0]):
        for j in range(gy.shape[0]):
            best = -np.inf
            for k in range(n):
                dx = gx[i] - data[k, 0]
                dy = gy[j] - data[k, 1]
                v = -0.5 * (a * dx * dx + c * dx * dy + e * dy * dy)
                if v > best:
                    best = v
            s = 0.0
            for k in range(n):
                dx = gx[i] - data[k, 0]
                dy = gy[j] - data[k, 1]
                s += math.exp(-0.5 * (a * dx * dx + c * dx * dy + e * dy * dy) - best)
            out[i, j] = best + math.log(s / n) + lognorm


@dataclass(frozen=True)
class BinKDE:
    """A 2-D Gaussian KDE (Scott) with its log-density tabulated on a grid (bilinear look-up
    inside, exact outside)."""

    data: np.ndarray  # (n, 2)
    cov: np.ndarray  # (2, 2) kernel covariance
    chol: np.ndarray  # (2, 2) lower Cholesky factor of cov
    grid_x: np.ndarray
    grid_y: np.ndarray
    table: np.ndarray  # (gx, gy) log-density

    @staticmethod
    def fit(data: np.ndarray, grid: int = 96) -> BinKDE:
        data = np.ascontiguousarray(data, dtype=np.float64)
        n = data.shape[0]
        if n < 3:
            raise ValueError(f"a goal KDE needs at least 3 points, got {n}")
        cov = np.cov(data.T) * n ** (-2.0 / 6.0)
        cov = cov + 1e-9 * np.eye(2)  # guards exactly collinear data
        chol = np.linalg.cholesky(cov)
        sd = np.sqrt(np.diag(cov))
        lo = data.min(0) - 5.0 * sd
        hi = data.max(0) + 5.0 * sd
        gx = np.linspace(lo[0], hi[0], grid)
        gy = np.linspace(lo[1], hi[1], grid)
        table = np.empty((grid, grid))
        inv = np.linalg.inv(cov)
        lognorm = -0.5 * math.log(np.linalg.det(2.0 * math.pi * cov))
        _grid_logpdf(data, inv, lognorm, gx, gy, table)
        return BinKDE(data, cov, chol, gx, gy, table)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n draws (n, 2): a data point plus kernel noise."""
        pick = rng.integers(0, self.data.shape[0], size=n)
        return self.data[pick] + rng.standard_normal((n, 2)) @ self.chol.T

    def logpdf(self, pts: np.ndarray) -> np.ndarray:
        """Log-density at pts (..., 2)."""
        p = np.asarray(pts, dtype=np.float64)
        flat = p.reshape(-1, 2)
        gx, gy = self.grid_x, self.grid_y
        fx = (flat[:, 0] - gx[0]) / (gx[1] - gx[0])
        fy = (flat[:, 1] - gy[0]) / (gy[1] - gy[0])
        inside = (fx >= 0) & (fx <= len(gx) - 1) & (fy >= 0) & (fy <= len(gy) - 1)
        out = np.empty(flat.shape[0])
        i = np.clip(np.floor(fx[inside]).astype(np.int64), 0, len(gx) - 2)
        j = np.clip(np.floor(fy[inside]).astype(np.int64), 0, len(gy) - 2)
        tx = fx[inside] - i
        ty = fy[inside] - j
        t = self.table
        out[inside] = ((1 - tx) * (1 - ty) * t[i, j] + tx * (1 - ty) * t[i + 1, j]
                       + (1 - tx) * ty * t[i, j + 1] + tx * ty * t[i + 1, j + 1])
        if not inside.all():
            out[~inside] = self.exact_logpdf(flat[~inside])
        return out.reshape(p.shape[:-1])

    def exact_logpdf(self, pts: np.ndarray) -> np.ndarray:
        inv = np.linalg.inv(self.cov)
        d = pts[:, None, :] - self.data[None]
        m = np.einsum("qnk,kl,qnl->qn", d, inv, d)
        lognorm = -0.5 * math.log(np.linalg.det(2.0 * math.pi * self.cov))
        mx = (-0.5 * m).max(1)
        return mx + np.log(np.exp(-0.5 * m - mx[:, None]).mean(1)) + lognorm


@dataclass(frozen=True)
class GoalModel:
    """The 2-D histogram of training samples and one :class:`BinKDE` per bin."""

    speed_edges: np.ndarray  # (n_speed + 1,)
    accel_edges: np.ndarray  # (n_accel + 1,)
    kdes: tuple[BinKDE, ...]  # row-major (speed, accel)
    counts: np.ndarray  # (n_speed, n_accel) training samples in each bin
    speed_scaled: bool
    min_speed: float
    horizon: float
    frame_velocity: str

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.speed_edges) - 1, len(self.accel_edges) - 1

    @staticmethod
    def fit(obs: np.ndarray, fut: np.ndarray, *, n_speed: int = 8, n_accel: int = 5,
            min_count: int = 100, speed_scaled: bool = True, min_speed: float = 0.3,
            frame_velocity: str = "last", dt: float = DT) -> GoalModel:
        """Fit from training histories ``obs (S, 8, 2)`` and futures ``fut (S, 12, 2)``.

        A bin with fewer than ``min_count`` samples uses the ``min_count`` training
        samples nearest to its centre in standardised feature space instead."""
        for name, v in (("n_speed", n_speed), ("n_accel", n_accel), ("min_count", min_count)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not (math.isfinite(min_speed) and min_speed > 0):
            raise ValueError(f"min_speed must be positive, got {min_speed!r}")
        if obs.shape[0] < min_count:
            raise ValueError(f"need at least min_count={min_count} training samples, "
                             f"got {obs.shape[0]}")
        speed, accel, _ = history_features(obs, dt)
        horizon = fut.shape[1] * dt
        ends = goal_frame(obs, frame_velocity, speed_scaled, min_speed, horizon,
                          dt).to_local(fut[:, -1])
        qs = np.linspace(0.0, 1.0, n_speed + 1)
        qa = np.linspace(0.0, 1.0, n_accel + 1)
        s_edges = np.quantile(speed, qs)
        a_edges = np.quantile(accel, qa)
        bs = _digitize(speed, s_edges)
        ba = _digitize(accel, a_edges)
        feats = np.stack([(speed - speed.mean()) / speed.std(),
                          (accel - accel.mean()) / accel.std()], axis=1)
        kdes = []
        counts = np.zeros((n_speed, n_accel), np.int64)
        for i in range(n_speed):
            for j in range(n_accel):
                inbin = (bs == i) & (ba == j)
                counts[i, j] = inbin.sum()
                if counts[i, j] >= min_count:
                    pts = ends[inbin]
                else:
                    centre = np.array([
                        (0.5 * (s_edges[i] + s_edges[i + 1]) - speed.mean()) / speed.std(),
                        (0.5 * (a_edges[j] + a_edges[j + 1]) - accel.mean()) / accel.std()])
                    near = np.argsort(((feats - centre) ** 2).sum(1))[:min_count]
                    pts = ends[near]
                kdes.append(BinKDE.fit(pts))
        return GoalModel(s_edges, a_edges, tuple(kdes), counts, speed_scaled, min_speed,
                         horizon, frame_velocity)

    def bins(self, speed: np.ndarray, accel: np.ndarray) -> np.ndarray:
        """Flat bin index (S,) (values outside the training range go to the edge bins)."""
        return _digitize(speed, self.speed_edges) * self.shape[1] + _digitize(
            accel, self.accel_edges)

    def sample(self, obs: np.ndarray, n: int, seed: int | np.random.Generator
               ) -> tuple[np.ndarray, np.ndarray]:
        """n goals per history: (world goals (S, n, 2), log-likelihoods (S, n)) in the
        history frame's density (the Jacobian of the frame is the same for all of an agent's
        samples, so it cancels in the importance weights)."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        rng = np.random.default_rng(seed)
        speed, accel, _ = history_features(obs)
        b = self.bins(speed, accel)
        local = np.empty((obs.shape[0], n, 2))
        logp = np.empty((obs.shape[0], n))
        for s in range(obs.shape[0]):
            kde = self.kdes[b[s]]
            local[s] = kde.sample(n, rng)
            logp[s] = kde.logpdf(local[s])
        return self.frame(obs).to_world(local), logp

    def frame(self, obs: np.ndarray) -> GoalFrame:
        """The goal frame of each history obs (S, H, 2)."""
        return goal_frame(obs, self.frame_velocity, self.speed_scaled, self.min_speed,
                          self.horizon)


def goal_frame(obs: np.ndarray, frame_velocity: str, speed_scaled: bool, min_speed: float,
               horizon: float, dt: float = DT) -> GoalFrame:
    """Goal frame of histories obs (S, H, 2) (see the module docstring)."""
    speed, _, heading = history_features(obs, dt)
    tail = frame_velocity[4:]
    if frame_velocity.startswith("last") and (tail == "" or tail.isdigit()):
        k = int(tail or 1)
        if not 1 <= k < obs.shape[1]:
            raise ValueError(f"frame_velocity {frame_velocity!r} needs 1 <= K < {obs.shape[1]}")
        # a shorter history uses as many steps as it has
        k_row = np.minimum(k, obs.shape[1] - 1 - np.argmax(np.isfinite(obs[..., 0]), axis=1))
        back = obs[np.arange(obs.shape[0]), obs.shape[1] - 1 - k_row]
        v = (obs[:, -1] - back) / (k_row * dt)[:, None]
        s = np.linalg.norm(v, axis=1)
        moving = s > 1e-6
        heading = np.where(moving[:, None], v / np.maximum(s, 1e-300)[:, None], heading)
        speed = s
    elif frame_velocity != "mean":
        raise ValueError(f"frame_velocity must be 'last', 'lastK' (K steps) or 'mean', got "
                         f"{frame_velocity!r}")
    scale = (np.maximum(speed, min_speed) * horizon if speed_scaled
             else np.ones(len(speed)))
    return GoalFrame(np.asarray(obs[:, -1], np.float64), heading, scale)


def _digitize(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)


__all__ = ["BinKDE", "GoalFrame", "GoalModel", "goal_frame", "history_features"]
