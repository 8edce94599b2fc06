"""Which MPCC stationarity a point satisfies (S, M, C, weak), decided from multipliers.

At a feasible z* of the canonical MPCC (0 <= G _|_ H >= 0) with index sets
    I_G = {G_i = 0 < H_i},  I_H = {H_i = 0 < G_i},  I_00 = {G_i = H_i = 0} (biactive),
z* is weakly stationary if multipliers exist with
    grad f + J_g' lam_g + lam_z - J_G' gamma - J_H' eta = 0,
lam_g, lam_z signed by the active bounds (CasADi convention: >= 0 at an upper bound, <= 0 at a
lower bound, 0 if inactive), gamma_i free on I_G, eta_i free on I_H, and gamma, eta = 0 elsewhere.
On I_00 the conditions differ: S (strong): gamma_i, eta_i >= 0; M: gamma_i eta_i = 0 or both > 0;
C: gamma_i eta_i >= 0. Each test is a bound-constrained linear least-squares problem; M and C
enumerate the sign branches of the biactive pairs (3^k and 2^k), so they are decided only up to
`max_biactive` biactive pairs.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import lsq_linear

from .mpcc import CanonicalMPCC


@dataclass
class StationarityResult:
    kind: str  # "S", "M", "C", "weak", "none", or "undecided"
    biactive: int  # number of biactive pairs
    residual: float  # stationarity residual of the reported kind (or of weak if none holds)


class StationarityChecker:
    """Built once per canonical MPCC (derivative functions), evaluated at many points."""

    def __init__(self, cm: CanonicalMPCC, max_biactive: int = 6) -> None:
        self.cm = cm
        self.max_biactive = int(max_biactive)
        z, p = cm.z, cm.p
        self._fun = ca.Function(
            "stationarity_data",
            [z, p],
            [
                ca.gradient(cm.f, z),
                cm.g,
                ca.jacobian(cm.g, z),
                cm.G,
                ca.jacobian(cm.G, z),
                cm.H,
                ca.jacobian(cm.H, z),
            ],
        )

    def classify(self, z: np.ndarray, p: np.ndarray, tol: float = 1e-6) -> StationarityResult:
        cm = self.cm
        grad, g, Jg, G, JG, H, JH = (np.array(v, dtype=float) for v in self._fun(z, p))
        grad, g, G, H = grad.ravel(), g.ravel(), G.ravel(), H.ravel()
        z = np.asarray(z, dtype=float).ravel()
        n = z.size
        Jg, JG, JH = Jg.reshape(-1, n), JG.reshape(-1, n), JH.reshape(-1, n)
        cols, lo, hi = [], [], []

        def signed(rows: np.ndarray, values, lower, upper):
            for k in range(rows.shape[0]):
                at_lo = np.isfinite(lower[k]) and abs(values[k] - lower[k]) <= tol
                at_hi = np.isfinite(upper[k]) and abs(values[k] - upper[k]) <= tol
                if not (at_lo or at_hi):
                    continue
                cols.append(rows[k])
                lo.append(-np.inf if at_lo else 0.0)
                hi.append(np.inf if at_hi else 0.0)

        signed(Jg, g, cm.lbg, cm.ubg)
        signed(np.eye(n), z, cm.lbz, cm.ubz)
        zero_G, zero_H = np.abs(G) <= tol, np.abs(H) <= tol
        biactive = np.flatnonzero(zero_G & zero_H)
        for i in np.flatnonzero(zero_G & ~zero_H):
            cols.append(-JG[i])
            lo.append(-np.inf)
            hi.append(np.inf)
        for i in np.flatnonzero(zero_H & ~zero_G):
            cols.append(-JH[i])
            lo.append(-np.inf)
            hi.append(np.inf)
        base = len(cols)
        for i in biactive:
            cols += [-JG[i], -JH[i]]
            lo += [-np.inf, -np.inf]
            hi += [np.inf, np.inf]
        A = np.array(cols).T if cols else np.zeros((n, 0))
        lo_arr, hi_arr = np.array(lo, dtype=float), np.array(hi, dtype=float)
        scale = tol * max(1.0, float(np.abs(grad).max(initial=0.0)))

        def residual(lb: np.ndarray, ub: np.ndarray) -> float:
            if A.shape[1] == 0:
                return float(np.abs(grad).max(initial=0.0))
            fixed = lb == ub  # lsq_linear needs lb < ub: drop columns fixed at 0
            keep = ~fixed
            if not keep.any():
                return float(np.abs(grad).max(initial=0.0))
            sol = lsq_linear(
                A[:, keep],
                -grad,
                bounds=(lb[keep], ub[keep]),
                lsmr_tol="auto",
                tol=1e-12,
                max_iter=2000,
            )
            return float(np.abs(A[:, keep] @ sol.x + grad).max(initial=0.0))

        weak = residual(lo_arr, hi_arr)
        k = biactive.size
        if weak > scale:
            return StationarityResult("none", k, weak)
        if k == 0:
            return StationarityResult("S", 0, weak)
        s_lo = lo_arr.copy()
        s_lo[base:] = 0.0
        strong = residual(s_lo, hi_arr)
        if strong <= scale:
            return StationarityResult("S", k, strong)
        if k > self.max_biactive:
            return StationarityResult("undecided", k, weak)
        # M: per biactive pair, gamma = 0, eta = 0, or both >= 0 (both > 0 is in the closure)
        m_branches = [
            ((0.0, 0.0), (-np.inf, np.inf)),
            ((-np.inf, np.inf), (0.0, 0.0)),
            ((0.0, np.inf), (0.0, np.inf)),
        ]
        best_m = np.inf
        for combo in itertools.product(m_branches, repeat=k):
            lb, ub = lo_arr.copy(), hi_arr.copy()
            for j, ((gl, gu), (el, eu)) in enumerate(combo):
                lb[base + 2 * j], ub[base + 2 * j] = gl, gu
                lb[base + 2 * j + 1], ub[base + 2 * j + 1] = el, eu
            best_m = min(best_m, residual(lb, ub))
            if best_m <= scale:
                return StationarityResult("M", k, best_m)
        best_c = np.inf
        for signs in itertools.product((1.0, -1.0), repeat=k):
            lb, ub = lo_arr.copy(), hi_arr.copy()
            for j, s in enumerate(signs):
                rng = (0.0, np.inf) if s > 0 else (-np.inf, 0.0)
                lb[base + 2 * j], ub[base + 2 * j] = rng
                lb[base + 2 * j + 1], ub[base + 2 * j + 1] = rng
            best_c = min(best_c, residual(lb, ub))
            if best_c <= scale:
                return StationarityResult("C", k, best_c)
        return StationarityResult("weak", k, weak)
