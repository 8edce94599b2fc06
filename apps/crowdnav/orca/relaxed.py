"""The paper's relaxed ORCA (eq. "Relaxed ORCA"), solved for all agents at once.

For each agent, with ``x = (v, xi)``::

    min  ||v - v_pref||^2 + M xi^2
    s.t. ||v||^2 <= v_max^2
         n_i^T v >= rho_i - xi      (agent rows)
         n_i^T v >= rho_i           (obstacle rows, hard)
         xi >= 0

Strongly convex, so the answer is unique. Solver, per agent, in one compiled kernel
(numba via ``_jit``; ``CROWDNAV_ORCA_JIT=0`` runs the same scalar source as the readable
pure-Python reference), in the scaled slack ``z = sqrt(M) xi`` (unit curvature in all of
``(v, z)``):

1. a Mehrotra predictor-corrector primal-dual interior point (one 3x3 Cholesky per
   iteration);
2. an active-set Newton polish from the interior point's guess (rows with ``lam > s``),
   solved incrementally (range space, so a second step refines rounding), which makes the
   KKT residuals of the returned point and multipliers close to machine precision;
3. if the polish fails: the interior point again with a central-path safeguard
   (``s_k lam_k >= 1e-3 mu``), then the polish again. Plain Mehrotra steps can cycle on
   this problem, because the speed row is quadratic and there is no merit function; that
   happened at M = 1e3 .. 1e7 (e.g. a 4-cycle with primal residual ~0.3) and, with a polish
   that needed exact termination, used to return a wrong answer flagged only by
   ``converged=False``;
4. if that fails too: clarabel on the same problem through its Python API, polished the
   same way (:func:`solve_relaxed_rows` ``fallback``); an agent none of these solves is
   reported (``converged`` False and a warning, or :class:`RelaxedOrcaError` with
   ``strict``; :func:`relaxed_velocities` is strict by default).

Steps 1-3 solve every agent of a 31297-problem sweep; step 4 is a safety net. Speed and
robustness measurements: docs/design-notes.md, "Relaxed ORCA solver".

Default penalty: ``M = 1e6`` (the reference implementation's 100 on a slack scaled by
1e-2). With a quadratic penalty ``xi > 0`` whenever an agent row binds, since
``2 M xi = sum of agent-row multipliers``; the velocity error against exact ORCA is
O(1/M), about 1e-6 * (multiplier sum) here. For the MPCC this means agent-row multipliers
are O(2 M xi): large when the relaxation is used; scale rows or slack there accordingly.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ._jit import jit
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
    the rows came from (None when solved from raw rows); fallback (n,) bool: the agents the
    clarabel fallback re-solved (None when not recorded).
    """

    velocities: np.ndarray
    slacks: np.ndarray
    row_multipliers: np.ndarray
    speed_multipliers: np.ndarray
    slack_multipliers: np.ndarray
    converged: np.ndarray
    lines: OrcaLines | None = None
    fallback: np.ndarray | None = None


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


# ---------------------------------------------------------------------------------------
# Scalar per-agent kernels (the readable reference; compiled by numba when available).
# Per agent the variables are x = (v_x, v_y, z) with z = sqrt(M) xi, so that all three
# have unit curvature; linear rows are A x <= b (the agent's valid rows, then -z <= 0),
# and the speed row is |v|^2 - v_max^2 <= 0.
# ---------------------------------------------------------------------------------------


@jit
def _cholesky3_solve(h00, h01, h02, h11, h12, h22, r0, r1, r2):
    """Solve the SPD 3x3 system H d = r (H given by its upper triangle) by Cholesky.

    Returns ``(ok, d0, d1, d2)``; ``ok`` is False when H is not numerically SPD."""
    if h00 <= 0.0:
        return False, 0.0, 0.0, 0.0
    l00 = math.sqrt(h00)
    l10 = h01 / l00
    l20 = h02 / l00
    t = h11 - l10 * l10
    if t <= 1e-14 * h11:
        return False, 0.0, 0.0, 0.0
    l11 = math.sqrt(t)
    l21 = (h12 - l20 * l10) / l11
    t = h22 - l20 * l20 - l21 * l21
    if t <= 1e-14 * h22:
        return False, 0.0, 0.0, 0.0
    l22 = math.sqrt(t)
    y0 = r0 / l00
    y1 = (r1 - l10 * y0) / l11
    y2 = (r2 - l20 * y0 - l21 * y1) / l22
    d2 = y2 / l22
    d1 = (y1 - l21 * d2) / l11
    d0 = (y0 - l10 * d1 - l20 * d2) / l00
    return True, d0, d1, d2


@jit
def _newton_dir(A, m, x, s, lam, rp, rc, h_diag, rd, w, dx, ds, dl):
    """Primal-dual Newton direction for the residuals ``rd`` (dual), ``rp`` (primal) and
    ``s lam - target = rc`` (entries 0..m-1 the linear rows, m the speed row), reduced to
    one 3x3 system. Fills dx (3,), ds and dl (m + 1,). False if the system is singular."""
    g0 = 2.0 * x[0]
    g1 = 2.0 * x[1]
    h00 = h_diag[0]
    h11 = h_diag[1]
    h22 = h_diag[2]
    h01 = 0.0
    h02 = 0.0
    h12 = 0.0
    r0 = -rd[0]
    r1 = -rd[1]
    r2 = -rd[2]
    for k in range(m + 1):
        if k < m:
            a0 = A[k, 0]
            a1 = A[k, 1]
            a2 = A[k, 2]
        else:
            a0 = g0
            a1 = g1
            a2 = 0.0
        wk = w[k]
        h00 += wk * a0 * a0
        h01 += wk * a0 * a1
        h02 += wk * a0 * a2
        h11 += wk * a1 * a1
        h12 += wk * a1 * a2
        h22 += wk * a2 * a2
        t = (lam[k] * rp[k] - rc[k]) / s[k]
        r0 -= a0 * t
        r1 -= a1 * t
        r2 -= a2 * t
    ok, d0, d1, d2 = _cholesky3_solve(h00, h01, h02, h11, h12, h22, r0, r1, r2)
    dx[0] = d0
    dx[1] = d1
    dx[2] = d2
    for k in range(m):
        ds[k] = -rp[k] - (A[k, 0] * d0 + A[k, 1] * d1 + A[k, 2] * d2)
        dl[k] = -(rc[k] + lam[k] * ds[k]) / s[k]
    ds[m] = -rp[m] - (g0 * d0 + g1 * d1)
    dl[m] = -(rc[m] + lam[m] * ds[m]) / s[m]
    return ok


@jit
def _max_step(s, lam, ds, dl, m1):
    """Largest step in (0, inf) keeping ``s + a ds >= 0`` and ``lam + a dl >= 0``."""
    a = np.inf
    for k in range(m1):
        if ds[k] < 0.0:
            a = min(a, -s[k] / ds[k])
        if dl[k] < 0.0:
            a = min(a, -lam[k] / dl[k])
    return a


@jit
def _ipm(A, b, m, p0, p1, vmax_sq, max_iter, tol, safeguard, x, s, lam, rp, rc, w, dx, ds,
         dl, dx_aff, ds_aff, dl_aff, rd, h_diag):
    """Mehrotra predictor-corrector primal-dual interior point for one agent, infeasible
    start; with ``safeguard`` the steps also keep every pair near the central path.
    Returns ``(converged, iterations)``; x, s (m+1,), lam (m+1,) hold the last
    iterate (entry m: the speed row)."""
    m1 = m + 1
    x[0] = 0.0
    x[1] = 0.0
    x[2] = 0.0
    for k in range(m):
        s[k] = max(b[k], 1.0)
        lam[k] = 1.0
    s[m] = max(vmax_sq, 1.0)
    lam[m] = 1.0
    for it in range(max_iter):
        l_sp = lam[m]
        rd[0] = 2.0 * x[0] - 2.0 * p0 + 2.0 * l_sp * x[0]
        rd[1] = 2.0 * x[1] - 2.0 * p1 + 2.0 * l_sp * x[1]
        rd[2] = 2.0 * x[2]
        rp[m] = x[0] * x[0] + x[1] * x[1] - vmax_sq + s[m]
        r_prim = abs(rp[m])
        lam_max = l_sp
        mu = s[m] * l_sp
        for k in range(m):
            rd[0] += lam[k] * A[k, 0]
            rd[1] += lam[k] * A[k, 1]
            rd[2] += lam[k] * A[k, 2]
            rp[k] = A[k, 0] * x[0] + A[k, 1] * x[1] + A[k, 2] * x[2] - b[k] + s[k]
            r_prim = max(r_prim, abs(rp[k]))
            lam_max = max(lam_max, lam[k])
            mu += s[k] * lam[k]
        mu /= m1
        scale = 1.0 + lam_max
        r_dual = max(abs(rd[0]), abs(rd[1]), abs(rd[2]))
        if r_dual < tol * scale and r_prim < tol and mu < tol * scale:
            return True, it
        h_diag[0] = 2.0 + 2.0 * l_sp
        h_diag[1] = 2.0 + 2.0 * l_sp
        h_diag[2] = 2.0
        for k in range(m1):
            w[k] = lam[k] / s[k]
            rc[k] = s[k] * lam[k]
        # predictor (affine scaling)
        if not _newton_dir(A, m, x, s, lam, rp, rc, h_diag, rd, w, dx_aff, ds_aff, dl_aff):
            return False, it
        a_aff = min(1.0, _max_step(s, lam, ds_aff, dl_aff, m1))
        mu_aff = 0.0
        for k in range(m1):
            mu_aff += (s[k] + a_aff * ds_aff[k]) * (lam[k] + a_aff * dl_aff[k])
        mu_aff /= m1
        sigma = (mu_aff / max(mu, 1e-300)) ** 3
        # corrector
        target = sigma * mu
        for k in range(m1):
            rc[k] = s[k] * lam[k] + ds_aff[k] * dl_aff[k] - target
        if not _newton_dir(A, m, x, s, lam, rp, rc, h_diag, rd, w, dx, ds, dl):
            return False, it
        alpha = min(1.0, 0.99 * _max_step(s, lam, ds, dl, m1))
        # Safeguard: stay in a wide neighbourhood of the central path (s_k lam_k >= 1e-3 mu).
        # Plain Mehrotra steps can cycle here (seen at M = 1e3 .. 1e7: the speed row is
        # quadratic and there is no merit function); the safeguard stops that but is slower
        # on average, so it is the second attempt.
        for _ in range(30 if safeguard else 0):
            mu_new = 0.0
            low = np.inf
            for k in range(m1):
                pk = (s[k] + alpha * ds[k]) * (lam[k] + alpha * dl[k])
                mu_new += pk
                low = min(low, pk)
            if low >= 1e-3 * mu_new / m1:
                break
            alpha *= 0.7
        for q in range(3):
            x[q] += alpha * dx[q]
        for k in range(m1):
            s[k] += alpha * ds[k]
            lam[k] += alpha * dl[k]
    return False, max_iter


@jit
def _solve_active(A, b, m, p0, p1, vmax_sq, act, x0, l_sp0, xa, la, idx, J, c, S, rhs):
    """Newton's method on the KKT equations of one agent with the rows ``act`` held as
    equalities (at most three: x has three components). Starts from x0 (and l_sp0 for the
    speed row's curvature); fills xa (3,) and la (m + 1,; zero off the active set).
    Returns False when the active rows are (numerically) linearly dependent or Newton
    does not settle."""
    k = 0
    for r in range(m + 1):
        la[r] = 0.0
        if act[r]:
            if k == 3:
                return False
            idx[k] = r
            k += 1
    xa[0] = x0[0]
    xa[1] = x0[1]
    xa[2] = x0[2]
    speed = act[m]
    l_sp = l_sp0 if speed else 0.0
    step = np.inf
    size = 1.0
    for i in range(k):
        rhs[i] = 0.0
    for it in range(16):
        h0 = 2.0 + 2.0 * max(l_sp, 0.0)
        hd0 = h0
        hd1 = h0
        hd2 = 2.0
        for i in range(k):
            r = idx[i]
            if r == m:
                J[i, 0] = 2.0 * xa[0]
                J[i, 1] = 2.0 * xa[1]
                J[i, 2] = 0.0
                c[i] = xa[0] * xa[0] + xa[1] * xa[1] - vmax_sq
            else:
                J[i, 0] = A[r, 0]
                J[i, 1] = A[r, 1]
                J[i, 2] = A[r, 2]
                c[i] = A[r, 0] * xa[0] + A[r, 1] * xa[1] + A[r, 2] * xa[2] - b[r]
        # gradient of the Lagrangian at the current (x, la) (la: rhs from the last step)
        g0 = 2.0 * xa[0] - 2.0 * p0
        g1 = 2.0 * xa[1] - 2.0 * p1
        g2 = 2.0 * xa[2]
        for i in range(k):
            g0 += J[i, 0] * la[idx[i]]
            g1 += J[i, 1] * la[idx[i]]
            g2 += J[i, 2] * la[idx[i]]
        # incremental step: S dla = c - J H^-1 g, S = J H^-1 J^T (H diagonal),
        # dx = -H^-1 (g + J^T dla); the increments make a second step refine rounding
        for i in range(k):
            rhs[i] = c[i] - (J[i, 0] * g0 / hd0 + J[i, 1] * g1 / hd1 + J[i, 2] * g2 / hd2)
            for j in range(i + 1):
                S[i, j] = (J[i, 0] * J[j, 0] / hd0 + J[i, 1] * J[j, 1] / hd1
                           + J[i, 2] * J[j, 2] / hd2)
        # in-place Cholesky of the lower triangle, with a relative pivot test
        for j in range(k):
            d = S[j, j]
            for q in range(j):
                d -= S[j, q] * S[j, q]
            if d <= 1e-12 * S[j, j] or d <= 0.0:
                return False
            d = math.sqrt(d)
            S[j, j] = d
            for i in range(j + 1, k):
                t = S[i, j]
                for q in range(j):
                    t -= S[i, q] * S[j, q]
                S[i, j] = t / d
        for i in range(k):
            t = rhs[i]
            for q in range(i):
                t -= S[i, q] * rhs[q]
            rhs[i] = t / S[i, i]
        for i in range(k - 1, -1, -1):
            t = rhs[i]
            for q in range(i + 1, k):
                t -= S[q, i] * rhs[q]
            rhs[i] = t / S[i, i]
        d0 = g0
        d1 = g1
        d2 = g2
        for i in range(k):
            d0 += J[i, 0] * rhs[i]
            d1 += J[i, 1] * rhs[i]
            d2 += J[i, 2] * rhs[i]
        d0 = -d0 / hd0
        d1 = -d1 / hd1
        d2 = -d2 / hd2
        xa[0] += d0
        xa[1] += d1
        xa[2] += d2
        for i in range(k):
            la[idx[i]] += rhs[i]
            if idx[i] == m:
                l_sp = la[idx[i]]
        step = max(abs(d0), abs(d1), abs(d2))
        size = 1.0 + max(abs(xa[0]), abs(xa[1]), abs(xa[2]))
        if not math.isfinite(step):
            return False
        # a linear active set is solved by the first step (the second refines rounding);
        # with the speed row, Newton converges quadratically down to rounding noise
        if it >= 1 and (not speed or step <= 1e-14 * size):
            return True
    return step <= 1e-11 * size


@jit
def _polish(A, b, m, p0, p1, vmax_sq, x, s, lam, trials, tol, xa, la, act, idx, J, c, S, rhs):
    """Active-set Newton refinement of one agent's interior-point answer.

    Starts from the rows with ``lam > s`` as the active set, solves the equality-constrained
    KKT system (Newton: the speed row is quadratic) and accepts the point when its
    multipliers are non-negative and the other rows feasible; otherwise it drops the most
    negative multiplier or adds the most violated row and tries again (degenerate rows, with
    zero multiplier on the boundary, are common: ``xi = 0`` whenever no agent row binds).
    Linearly dependent active rows drop the one with the smallest interior-point multiplier.
    Returns True on success (xa, la: the point and multipliers, la >= 0)."""
    m1 = m + 1
    for r in range(m1):
        act[r] = lam[r] > s[r]
    lam_scale = 1.0
    for r in range(m1):
        lam_scale = max(lam_scale, lam[r])
    for _ in range(trials):
        if not _solve_active(A, b, m, p0, p1, vmax_sq, act, x, lam[m], xa, la, idx, J, c, S,
                             rhs):
            drop = -1
            for r in range(m1):
                if act[r] and (drop < 0 or lam[r] / max(s[r], 1e-300)
                               < lam[drop] / max(s[drop], 1e-300)):
                    drop = r
            if drop < 0:
                return False
            act[drop] = False
            continue
        neg = 0.0
        k_neg = -1
        viol = 0.0
        k_viol = -1
        for r in range(m1):
            if act[r]:
                if la[r] < neg:
                    neg = la[r]
                    k_neg = r
            else:
                if r == m:
                    cr = xa[0] * xa[0] + xa[1] * xa[1] - vmax_sq
                else:
                    cr = A[r, 0] * xa[0] + A[r, 1] * xa[1] + A[r, 2] * xa[2] - b[r]
                if cr > viol:
                    viol = cr
                    k_viol = r
        if neg >= -tol * lam_scale and viol <= 10.0 * tol:
            for r in range(m1):
                la[r] = max(la[r], 0.0)
            return True
        if -neg >= viol:
            act[k_neg] = False
        else:
            act[k_viol] = True
    return False


@jit
def _relaxed_kernel(normals, rho, agent_row, valid, pref, vmax, root_m, max_iter, tol, trials,
                    out_v, out_xi, out_lam, out_lsp, out_lxi, out_ok):
    """Every agent's relaxed-ORCA problem: interior point, then active-set polish."""
    n = rho.shape[0]
    L = rho.shape[1]
    m1max = L + 2
    A = np.zeros((L + 1, 3))
    b = np.zeros(L + 1)
    rows = np.zeros(L + 1, dtype=np.int64)
    s = np.zeros(m1max)
    lam = np.zeros(m1max)
    rp = np.zeros(m1max)
    rc = np.zeros(m1max)
    w = np.zeros(m1max)
    ds = np.zeros(m1max)
    dl = np.zeros(m1max)
    ds_aff = np.zeros(m1max)
    dl_aff = np.zeros(m1max)
    la = np.zeros(m1max)
    act = np.zeros(m1max, dtype=np.bool_)
    x = np.zeros(3)
    dx = np.zeros(3)
    dx_aff = np.zeros(3)
    rd = np.zeros(3)
    h_diag = np.zeros(3)
    xa = np.zeros(3)
    idx = np.zeros(3, dtype=np.int64)
    J = np.zeros((3, 3))
    c = np.zeros(3)
    S = np.zeros((3, 3))
    rhs = np.zeros(3)
    inv_rm = 1.0 / root_m
    for a in range(n):
        m = 0
        for r in range(L):
            out_lam[a, r] = 0.0
            if valid[a, r]:
                A[m, 0] = -normals[a, r, 0]
                A[m, 1] = -normals[a, r, 1]
                A[m, 2] = -inv_rm if agent_row[a, r] else 0.0
                b[m] = -rho[a, r]
                rows[m] = r
                m += 1
        A[m, 0] = 0.0
        A[m, 1] = 0.0
        A[m, 2] = -1.0
        b[m] = 0.0
        rows[m] = -1
        m += 1
        vmax_sq = vmax[a] * vmax[a]
        p0 = pref[a, 0]
        p1 = pref[a, 1]
        ok = False
        if vmax_sq > 0.0:
            for attempt in range(2):
                _ipm(A, b, m, p0, p1, vmax_sq, max_iter * (1 + attempt), tol, attempt == 1, x,
                     s, lam, rp, rc, w, dx, ds, dl, dx_aff, ds_aff, dl_aff, rd, h_diag)
                ok = _polish(A, b, m, p0, p1, vmax_sq, x, s, lam, trials, tol, xa, la, act,
                             idx, J, c, S, rhs)
                if ok:
                    break
        if not ok:  # report the interior-point iterate (flagged)
            for r in range(m + 1):
                la[r] = lam[r] if vmax_sq > 0.0 else 0.0
            for q in range(3):
                xa[q] = x[q] if vmax_sq > 0.0 else 0.0
        out_v[a, 0] = xa[0]
        out_v[a, 1] = xa[1]
        out_xi[a] = xa[2] * inv_rm
        for q in range(m - 1):
            out_lam[a, rows[q]] = la[q]
        out_lxi[a] = la[m - 1] * root_m
        out_lsp[a] = la[m]
        out_ok[a] = ok


def _clarabel_agent(A, b, m, pref, vmax, trials, tol):
    """Fallback for one agent: clarabel on the same (v, z) problem through its Python API,
    then the same active-set polish from clarabel's point. Returns
    ``(status, x (3,), multipliers (m + 1,), polished)``; status is clarabel's."""
    import clarabel
    import scipy.sparse as sp

    # linear rows A x + s = b, s >= 0; speed as the cone (v_max, v) in SOC(3)
    G = np.zeros((m + 3, 3))
    G[:m] = A[:m]
    G[m + 1, 0] = -1.0
    G[m + 2, 1] = -1.0
    h = np.concatenate([b[:m], [vmax, 0.0, 0.0]])
    P = sp.csc_matrix(np.diag([2.0, 2.0, 2.0]))
    q = np.array([-2.0 * pref[0], -2.0 * pref[1], 0.0])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    settings.iterative_refinement_reltol = settings.iterative_refinement_abstol = 1e-16
    settings.iterative_refinement_max_iter = 50
    settings.static_regularization_constant = 1e-12
    settings.max_iter = 200
    solver = clarabel.DefaultSolver(
        P, q, sp.csc_matrix(G), h,
        [clarabel.NonnegativeConeT(m), clarabel.SecondOrderConeT(3)], settings)
    out = solver.solve()
    status = str(out.status)
    x = np.array(out.x, dtype=np.float64)
    z = np.array(out.z, dtype=np.float64)
    lam = np.zeros(m + 1)
    lam[:m] = np.maximum(z[:m], 0.0)
    lam[m] = max(z[m], 0.0) / (2.0 * vmax)  # SOC dual t of ||v|| <= vmax, as |v|^2 <= vmax^2
    if not np.all(np.isfinite(x)) or "Solved" not in status:
        return status, x, lam, False
    s = np.zeros(m + 1)
    s[:m] = np.maximum(b[:m] - A[:m] @ x, 0.0)
    s[m] = max(vmax * vmax - x[0] ** 2 - x[1] ** 2, 0.0)
    xa = np.zeros(3)
    la = np.zeros(m + 2)
    act = np.zeros(m + 2, dtype=np.bool_)
    ok = _polish(A, b, m, float(pref[0]), float(pref[1]), vmax * vmax, x, s, lam, trials, tol,
                 xa, la, act, np.zeros(3, np.int64), np.zeros((3, 3)), np.zeros(3),
                 np.zeros((3, 3)), np.zeros(3))
    if ok:
        return status, xa, la[: m + 1], True
    return status, x, lam, False


def _stopped_agent(a, rho, agent_row, M, v, xi, lam, l_sp, l_xi) -> None:
    """Agent ``a`` with ``v_max = 0``: v = 0 (as exact ORCA returns), the smallest slack
    ``xi = max(0, rho_i)`` over its agent rows, and the slack's multiplier on the binding
    agent row (``2 M xi``). The speed row's gradient vanishes at v = 0, so v has no KKT
    multipliers: its stationarity residual is ``2 |v_pref|``, not zero."""
    v[a] = 0.0
    lam[a] = 0.0
    l_sp[a] = 0.0
    l_xi[a] = 0.0
    rows = np.flatnonzero(agent_row[a])
    xi[a] = max(0.0, float(rho[a, rows].max())) if rows.size else 0.0
    if xi[a] > 0.0:
        lam[a, rows[int(np.argmax(rho[a, rows]))]] = 2.0 * M * xi[a]


class RelaxedOrcaError(RuntimeError):
    """Raised when an agent's relaxed-ORCA problem has no solution found by any method (e.g.
    the hard obstacle rows and the speed disc have an empty intersection)."""


def solve_relaxed_rows(rows: RelaxedRows, pref_velocities: np.ndarray, max_speeds: np.ndarray,
                       slack_penalty: float = DEFAULT_SLACK_PENALTY, *, max_iter: int = 60,
                       tol: float = 1e-10, fallback: bool = True,
                       strict: bool = False) -> RelaxedSolution:
    """Solve every agent's relaxed-ORCA problem given its rows (see :class:`RelaxedRows`).

    Each agent: the compiled interior point plus active-set polish; an agent whose polish
    fails is re-solved by clarabel (``fallback=True``), whose answer is polished the same
    way. ``converged[i]`` is False only when both fail; then a warning is logged, or with
    ``strict=True`` a :class:`RelaxedOrcaError` naming the agents is raised.
    """
    M = float(slack_penalty)
    if not np.isfinite(M) or M <= 0.0:
        raise ValueError(f"slack_penalty must be a finite positive number, got {slack_penalty!r}")
    pref = np.ascontiguousarray(pref_velocities, dtype=np.float64)
    vmax = np.ascontiguousarray(max_speeds, dtype=np.float64)
    n, L = rows.rho.shape
    if n == 0:
        z = np.zeros(0)
        return RelaxedSolution(np.zeros((0, 2)), z, np.zeros((0, L)), z, z, np.zeros(0, bool),
                               fallback=np.zeros(0, bool))
    if vmax.ndim == 0:
        vmax = np.full(n, float(vmax))
    stopped = vmax == 0.0  # the speed disc is the point 0: solved in closed form below
    if stopped.any():
        vmax = np.where(stopped, 1.0, vmax)
    normals = np.ascontiguousarray(rows.normals, dtype=np.float64)
    rho = np.ascontiguousarray(rows.rho, dtype=np.float64)
    agent_row = np.ascontiguousarray(rows.agent_row, dtype=np.bool_)
    valid = np.ascontiguousarray(rows.valid, dtype=np.bool_)
    root_m = float(np.sqrt(M))
    trials = 8
    v = np.zeros((n, 2))
    xi = np.zeros(n)
    lam = np.zeros((n, L))
    l_sp = np.zeros(n)
    l_xi = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    _relaxed_kernel(normals, rho, agent_row, valid, pref, vmax, root_m, int(max_iter),
                    float(tol), trials, v, xi, lam, l_sp, l_xi, ok)
    for a in np.flatnonzero(stopped):
        _stopped_agent(a, rho, agent_row, M, v, xi, lam, l_sp, l_xi)
        ok[a] = True
    used = np.zeros(n, dtype=np.bool_)
    failures: list[tuple[int, str]] = []
    for a in np.where(~ok)[0] if fallback else []:
        used[a] = True
        rws = np.where(valid[a])[0]
        m = len(rws) + 1
        A = np.zeros((m, 3))
        A[:-1, :2] = -normals[a, rws]
        A[:-1, 2] = -agent_row[a, rws].astype(np.float64) / root_m
        A[-1, 2] = -1.0
        b = np.concatenate([-rho[a, rws], [0.0]])
        status, x, la, polished = _clarabel_agent(A, b, m, pref[a], float(vmax[a]), trials, tol)
        if "Solved" not in status or not np.all(np.isfinite(x)) or not np.all(np.isfinite(la)):
            failures.append((int(a), status))
            continue
        if not polished:
            log.warning("relaxed ORCA: agent %d solved by clarabel (%s) but not polished; "
                        "its KKT residuals are clarabel's", a, status)
        v[a] = x[:2]
        xi[a] = x[2] / root_m
        lam[a] = 0.0
        lam[a, rws] = la[: m - 1]
        l_xi[a] = la[m - 1] * root_m
        l_sp[a] = la[m]
        ok[a] = True
    if not fallback and not ok.all():
        failures = [(int(a), "interior point and polish failed") for a in np.where(~ok)[0]]
    if failures:
        msg = "relaxed ORCA: no solution for " + ", ".join(
            f"agent {a} ({st})" for a, st in failures)
        if strict:
            raise RelaxedOrcaError(msg)
        log.warning(msg)
    return RelaxedSolution(velocities=v, slacks=xi, row_multipliers=lam, speed_multipliers=l_sp,
                           slack_multipliers=l_xi, converged=ok, fallback=used)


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
    strict: bool = True,
) -> RelaxedSolution:
    """Relaxed-ORCA velocities, slacks and multipliers of all agents.

    The rows are exactly the ORCA lines of :func:`compute_velocities` (same neighbours, same
    obstacle procedure); agent rows are relaxed with one shared slack per agent, obstacle
    rows stay hard. Inputs and errors as :func:`compute_velocities`, plus ``slack_penalty``
    (M > 0). Every returned agent is converged: an agent that neither the compiled solver
    nor the clarabel fallback solves (e.g. hard obstacle rows outside the speed disc) raises
    :class:`RelaxedOrcaError` naming it (``strict=False``: log a warning and return it with
    ``converged`` False instead).
    """
    s = _scene(positions, velocities, pref_velocities, radii, max_speeds, obstacles,
               time_horizon, time_horizon_obst, dt, neighbor_dist, max_neighbors)
    lines = _run(s, solve=False)[0]
    rows = RelaxedRows.from_lines(lines)
    sol = solve_relaxed_rows(rows, s.pref_velocities, s.max_speeds, slack_penalty, strict=strict)
    return RelaxedSolution(sol.velocities, sol.slacks, sol.row_multipliers,
                           sol.speed_multipliers, sol.slack_multipliers, sol.converged, lines,
                           sol.fallback)
