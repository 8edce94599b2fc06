"""The paper's relaxed ORCA (eq. "Relaxed ORCA"), solved for all agents at once.

For each agent, with ``x = (v, xi)``::

    min  ||v - v_pref||^2 + M xi^2
    s.t. ||v||^2 <= v_max^2
         n_i^T v >= rho_i - xi      (agent rows)
         n_i^T v >= rho_i           (obstacle rows, hard)
         xi >= 0

Strongly convex, so the answer is unique. The solver is a small dedicated batched
primal-dual interior-point method (Mehrotra predictor-corrector, one 3x3 Newton system per
agent and iteration, all agents vectorised in numpy), followed by an active-set Newton
polish that makes the KKT residuals of the returned point and multipliers close to machine
precision. Measured against clarabel in ``benchmarks/orca_speed.py``.

Default penalty: ``M = 1e6`` (the reference implementation's 100 on a slack scaled by
1e-2). With a quadratic penalty ``xi > 0`` whenever an agent row binds, since
``2 M xi = sum of agent-row multipliers``; the velocity error against exact ORCA is
O(1/M), about 1e-6 * (multiplier sum) here. For the MPCC this means agent-row multipliers
are O(2 M xi): large when the relaxation is used; scale rows or slack there accordingly.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .exact import OrcaLines, _run, _scene
from .obstacles import ObstacleSet

log = logging.getLogger(__name__)

#: Default slack penalty M (see the module docstring).
DEFAULT_SLACK_PENALTY = 1.0e6


@dataclass(frozen=True)
class RelaxedSolution:
    """Relaxed-ORCA answer for n agents, rows padded to L.

    velocities (n, 2); slacks (n,); row_multipliers (n, L) for ``rho - n^T v (- xi) <= 0``
    (zero on padding); speed_multipliers (n,) for ``||v||^2 - v_max^2 <= 0``;
    slack_multipliers (n,) for ``-xi <= 0``; converged (n,) bool; lines: the ORCA lines
    the rows came from (None when solved from raw rows).
    """

    velocities: np.ndarray
    slacks: np.ndarray
    row_multipliers: np.ndarray
    speed_multipliers: np.ndarray
    slack_multipliers: np.ndarray
    converged: np.ndarray
    lines: OrcaLines | None = None


@dataclass(frozen=True)
class RelaxedRows:
    """Batched relaxed-ORCA data: normals (n, L, 2), rho (n, L), agent_row (n, L) bool,
    valid (n, L) bool (padding rows are invalid and ignored)."""

    normals: np.ndarray
    rho: np.ndarray
    agent_row: np.ndarray
    valid: np.ndarray

    @staticmethod
    def from_lines(lines: OrcaLines) -> RelaxedRows:
        """Rows ``n^T v >= rho`` of every agent's ORCA lines."""
        d = lines.directions
        normals = np.stack([-d[..., 1], d[..., 0]], axis=-1)
        rho = np.einsum("nlk,nlk->nl", normals, lines.points)
        idx = np.arange(d.shape[1])[None, :]
        valid = idx < lines.counts[:, None]
        agent_row = valid & (idx >= lines.n_obstacle[:, None])
        return RelaxedRows(normals, np.where(valid, rho, 0.0), agent_row, valid)


def kkt_residuals(rows: RelaxedRows, pref: np.ndarray, max_speeds: np.ndarray,
                  slack_penalty: float, sol: RelaxedSolution) -> dict[str, np.ndarray]:
    """Per-agent KKT residuals of ``sol`` (each shape (n,), largest absolute violation).

    ``stationarity``: gradient of the Lagrangian in (v, xi); ``primal``: constraint
    violation; ``dual``: negative multipliers; ``complementarity``: the natural residual
    ``|min(lambda, -c)|`` over all rows; ``multiplier_sum``: sum of all multipliers, the
    scale that float64 rounding of the stationarity sum is proportional to.
    """
    v = sol.velocities
    xi = sol.slacks
    lam = np.where(rows.valid, sol.row_multipliers, 0.0)
    c_rows = rows.rho - np.einsum("nlk,nk->nl", rows.normals, v)
    c_rows = c_rows - np.where(rows.agent_row, xi[:, None], 0.0)
    c_speed = np.einsum("nk,nk->n", v, v) - max_speeds**2
    c_slack = -xi
    grad_v = 2.0 * (v - pref) - np.einsum("nl,nlk->nk", lam, rows.normals)
    grad_v = grad_v + 2.0 * sol.speed_multipliers[:, None] * v
    grad_xi = 2.0 * slack_penalty * xi - (lam * rows.agent_row).sum(1) - sol.slack_multipliers
    stat = np.maximum(np.abs(grad_v).max(1), np.abs(grad_xi))
    c_valid = np.where(rows.valid, c_rows, -np.inf)
    primal = np.maximum.reduce([np.max(np.maximum(c_valid, 0.0), axis=1, initial=0.0),
                                np.maximum(c_speed, 0.0), np.maximum(c_slack, 0.0)])
    dual = np.maximum.reduce([np.max(np.maximum(-lam, 0.0), axis=1, initial=0.0),
                              np.maximum(-sol.speed_multipliers, 0.0),
                              np.maximum(-sol.slack_multipliers, 0.0)])
    nat_rows = np.where(rows.valid, np.abs(np.minimum(lam, -c_rows)), 0.0)
    comp = np.maximum.reduce([np.max(nat_rows, axis=1, initial=0.0),
                              np.abs(np.minimum(sol.speed_multipliers, -c_speed)),
                              np.abs(np.minimum(sol.slack_multipliers, -c_slack))])
    scale = np.abs(lam).sum(1) + np.abs(sol.speed_multipliers) + np.abs(sol.slack_multipliers)
    return {"stationarity": stat, "primal": primal, "dual": dual, "complementarity": comp,
            "multiplier_sum": scale}


def _constraints(A: np.ndarray, b: np.ndarray, x: np.ndarray, vmax_sq: np.ndarray) -> np.ndarray:
    """All constraint values (n, K): linear rows ``A x - b`` then the speed row."""
    lin = np.einsum("nkj,nj->nk", A, x) - b
    speed = x[:, 0] ** 2 + x[:, 1] ** 2 - vmax_sq
    return np.concatenate([lin, speed[:, None]], axis=1)


def _jacobian(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    n = x.shape[0]
    g = np.zeros((n, 1, 3))
    g[:, 0, 0] = 2.0 * x[:, 0]
    g[:, 0, 1] = 2.0 * x[:, 1]
    return np.concatenate([A, g], axis=1)


def _newton_direction(J, Hn, lam, s, r_dual, r_prim, r_comp):
    """Primal-dual Newton step for the residuals r_dual, r_prim and ``s * lam = target``
    (``r_comp = s * lam - target``), reduced to one 3x3 system per agent."""
    rhs = -r_dual - np.einsum("nki,nk->ni", J, (lam * r_prim - r_comp) / s)
    dx = np.linalg.solve(Hn, rhs[..., None])[..., 0]
    ds = -r_prim - np.einsum("nkj,nj->nk", J, dx)
    dl = -(r_comp + lam * ds) / s
    return dx, ds, dl


def _max_step(z: np.ndarray, dz: np.ndarray) -> np.ndarray:
    """Largest step in [0, 1] per agent keeping ``z + a dz >= 0``."""
    ratio = np.where(dz < 0.0, -z / np.where(dz < 0.0, dz, -1.0), np.inf)
    return np.minimum(1.0, ratio.min(1))


def solve_relaxed_rows(rows: RelaxedRows, pref_velocities: np.ndarray, max_speeds: np.ndarray,
                       slack_penalty: float = DEFAULT_SLACK_PENALTY, *, max_iter: int = 60,
                       tol: float = 1e-10) -> RelaxedSolution:
    """Solve every agent's relaxed-ORCA problem given its rows (see :class:`RelaxedRows`)."""
    M = float(slack_penalty)
    if not np.isfinite(M) or M <= 0.0:
        raise ValueError(f"slack_penalty must be a finite positive number, got {slack_penalty!r}")
    pref = np.asarray(pref_velocities, dtype=np.float64)
    vmax = np.asarray(max_speeds, dtype=np.float64)
    n, L = rows.rho.shape
    if n == 0:
        z = np.zeros(0)
        return RelaxedSolution(np.zeros((0, 2)), z, np.zeros((0, L)), z, z, np.zeros(0, bool))
    # Internally x = (v, z) with z = sqrt(M) xi, so that all three variables have unit
    # curvature. Linear rows A x <= b: rho - n.v - [agent] z / sqrt(M) <= 0, then -z <= 0.
    root_m = np.sqrt(M)
    A = np.zeros((n, L + 1, 3))
    A[:, :L, :2] = -rows.normals
    A[:, :L, 2] = -rows.agent_row.astype(np.float64) / root_m
    A[:, L, 2] = -1.0
    b = np.zeros((n, L + 1))
    b[:, :L] = -rows.rho
    valid = np.concatenate([rows.valid, np.ones((n, 2), dtype=bool)], axis=1)
    # Padding rows become 0 <= 1 (never active).
    A[:, :L][~rows.valid] = 0.0
    b[:, :L][~rows.valid] = 1.0
    vmax_sq = vmax**2
    H0 = np.zeros((n, 3, 3))
    H0[:, 0, 0] = H0[:, 1, 1] = 2.0
    H0[:, 2, 2] = 2.0
    q = np.zeros((n, 3))
    q[:, :2] = -2.0 * pref

    x = np.zeros((n, 3))
    c = _constraints(A, b, x, vmax_sq)
    s = np.maximum(-c, 1.0)
    lam = np.ones_like(s)
    K = s.shape[1]
    done = np.zeros(n, dtype=bool)
    for _ in range(max_iter):
        J = _jacobian(A, x)
        H = H0.copy()
        H[:, 0, 0] += 2.0 * lam[:, -1]
        H[:, 1, 1] += 2.0 * lam[:, -1]
        r_dual = np.einsum("nkj,nk->nj", J, lam) + np.einsum("nij,nj->ni", H0, x) + q
        r_prim = c + s
        mu = (s * lam).sum(1) / K
        scale = 1.0 + np.abs(lam).max(1)
        done |= ((np.abs(r_dual).max(1) < tol * scale) & (np.abs(r_prim).max(1) < tol)
                 & (mu < tol * scale))
        if done.all():
            break
        w = lam / s
        Hn = H + np.einsum("nki,nk,nkj->nij", J, w, J)
        Hn[done] = np.eye(3)

        dx, ds, dl = _newton_direction(J, Hn, lam, s, r_dual, r_prim, s * lam)
        a_aff = np.minimum(_max_step(s, ds), _max_step(lam, dl))
        mu_aff = ((s + a_aff[:, None] * ds) * (lam + a_aff[:, None] * dl)).sum(1) / K
        sigma = (mu_aff / np.maximum(mu, 1e-300)) ** 3
        dx, ds, dl = _newton_direction(J, Hn, lam, s, r_dual, r_prim,
                                       s * lam + ds * dl - (sigma * mu)[:, None])
        alpha = 0.99 * np.minimum(_max_step(s, ds), _max_step(lam, dl))
        alpha = np.where(done, 0.0, alpha)[:, None]
        x = x + alpha * dx
        s = s + alpha * ds
        lam = lam + alpha * dl
        c = _constraints(A, b, x, vmax_sq)
    x, lam, converged = _polish(A, b, H0, q, x, lam, s, valid, vmax_sq)
    return RelaxedSolution(
        velocities=x[:, :2].copy(),
        slacks=x[:, 2] / root_m,
        row_multipliers=np.where(rows.valid, lam[:, :L], 0.0),
        speed_multipliers=lam[:, -1].copy(),
        slack_multipliers=lam[:, L] * root_m,
        converged=converged,
    )


def _newton_on_active(A, b, H0, q, x, act, lam_act, vmax_sq, iters: int = 8):
    """Newton's method on the KKT equations of one agent with ``act`` held as equalities."""
    K = A.shape[0] + 1
    xa = x.copy()
    la = lam_act.copy()
    is_speed = act == K - 1
    lin = act[~is_speed]
    for _ in range(iters):
        Ja = np.zeros((act.size, 3))
        ca = np.zeros(act.size)
        Ja[~is_speed] = A[lin]
        ca[~is_speed] = A[lin] @ xa - b[lin]
        mu_speed = 0.0
        if is_speed.any():
            Ja[is_speed] = [2.0 * xa[0], 2.0 * xa[1], 0.0]
            ca[is_speed] = xa[0] ** 2 + xa[1] ** 2 - vmax_sq
            mu_speed = la[is_speed][0]
        H = H0.copy()
        H[0, 0] += 2.0 * mu_speed
        H[1, 1] += 2.0 * mu_speed
        g = H0 @ xa + q + Ja.T @ la
        kkt = np.zeros((3 + act.size, 3 + act.size))
        kkt[:3, :3] = H
        kkt[:3, 3:] = Ja.T
        kkt[3:, :3] = Ja
        rhs = -np.concatenate([g, ca])
        step = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        xa = xa + step[:3]
        la = la + step[3:]
        # Linear active sets are solved by the first step (the second refines rounding).
        if (not is_speed.any() and _ >= 1) or np.abs(step[:3]).max() <= 1e-15:
            break
    return xa, la


def _polish(A, b, H0, q, x, lam, s, valid, vmax_sq, trials: int = 6, tol: float = 1e-10):
    """Active-set Newton refinement of each agent's IPM answer.

    Starts from the constraints with ``lam > s`` as the active set, solves the
    equality-constrained KKT system (Newton: the speed row is quadratic) and accepts the
    point when its multipliers are non-negative and the other rows feasible; otherwise it
    drops the most negative multiplier or adds the most violated row and tries again
    (degenerate rows, with zero multiplier on the boundary, are common: ``xi = 0`` whenever
    no agent row binds). If no trial passes, the IPM point is kept and flagged.
    """
    n, K = lam.shape
    x_out = x.copy()
    lam_out = lam.copy()
    ok_all = np.zeros(n, dtype=bool)
    for a in range(n):
        act = np.where((lam[a] > s[a]) & valid[a])[0]
        for _ in range(trials):
            xa, la = _newton_on_active(A[a], b[a], H0[a], q[a], x[a], act, lam[a, act],
                                       vmax_sq[a])
            if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(la))):
                break
            c_all = np.concatenate([A[a] @ xa - b[a], [xa[0] ** 2 + xa[1] ** 2 - vmax_sq[a]]])
            c_all = np.where(valid[a], c_all, -np.inf)
            c_all[act] = -np.inf
            neg = la.min(initial=0.0)
            viol = c_all.max()
            if neg >= -tol and viol <= tol:
                x_out[a] = xa
                lam_out[a] = 0.0
                lam_out[a, act] = np.maximum(la, 0.0)
                ok_all[a] = True
                break
            if -neg >= viol:
                act = np.delete(act, int(np.argmin(la)))
            else:
                act = np.sort(np.append(act, int(np.argmax(c_all))))
    return x_out, lam_out, ok_all


def relaxed_velocities(
    positions: np.ndarray,
    velocities: np.ndarray,
    pref_velocities: np.ndarray,
    radii: np.ndarray | float,
    max_speeds: np.ndarray | float,
    obstacles: Sequence[np.ndarray] | ObstacleSet | None,
    *,
    time_horizon: float,
    time_horizon_obst: float,
    dt: float,
    neighbor_dist: float = 10.0,
    max_neighbors: int = 10,
    slack_penalty: float = DEFAULT_SLACK_PENALTY,
) -> RelaxedSolution:
    """Relaxed-ORCA velocities, slacks and multipliers of all agents.

    The rows are exactly the ORCA lines of :func:`compute_velocities` (same neighbours, same
    obstacle procedure); agent rows are relaxed with one shared slack per agent, obstacle
    rows stay hard. Inputs and errors as :func:`compute_velocities`, plus ``slack_penalty``
    (M > 0).
    """
    s = _scene(positions, velocities, pref_velocities, radii, max_speeds, obstacles,
               time_horizon, time_horizon_obst, dt, neighbor_dist, max_neighbors)
    lines = _run(s, solve=False)[0]
    rows = RelaxedRows.from_lines(lines)
    sol = solve_relaxed_rows(rows, s.pref_velocities, s.max_speeds, slack_penalty)
    if not sol.converged.all():
        log.warning("relaxed ORCA: polish failed for agents %s", np.where(~sol.converged)[0])
    return RelaxedSolution(sol.velocities, sol.slacks, sol.row_multipliers,
                           sol.speed_multipliers, sol.slack_multipliers, sol.converged, lines)
