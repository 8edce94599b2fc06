"""NLP solvers for the SICNav MPCC: the fast path and the Opti/IPOPT baseline.

Fast path: the library reformulates (``problem.to_mpcc()``, ``MPCC.canonical()``, the chosen
strategy's ``relax``) and builds one ``nlpsol`` whose constraint Jacobian and Lagrangian Hessian
are assembled per ORCA half-plane kernel (``bilevel.kernels``: the geometry is differentiated
once and mapped over every human pair and step, compiled to C by gcc and cached on disk), then
solves it from the feasible warm start at a short list of relaxation values, stopping at the
first acceptable answer or at the time budget.

Baseline: the same relaxed NLP written as a CasADi ``Opti`` problem (MX graph, no SX expansion,
no code generation, no kernels, IPOPT with its default barrier start), built once; the original
SICNav implementation's approach.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

import bilevel as bl
from bilevel.solve import build_nlp_solver
from bilevel.symbols import single_variable_terms

from .config import PlannerConfig
from .model import MPCModel

log = logging.getLogger(__name__)

FAST_IPOPT: dict[str, Any] = {
    # start from the feasible warm start without pushing it far into the interior, with
    # least-squares multipliers (the warm start has no upper-level multipliers: with
    # warm_start_init_point they would be zeros, and the first steps wander, measured 82 vs
    # 47 median iterations on 20 recorded doorway states)
    "ipopt.warm_start_init_point": "no",
    "ipopt.bound_push": 1e-6,
    "ipopt.bound_frac": 1e-6,
    "ipopt.mu_init": 1e-2,
    "ipopt.linear_solver": "mumps",
    # MUMPS' own scaling costs ~25% of the solve on these small KKT systems (measured 57 ->
    # 43 ms at equal iterations)
    "ipopt.mumps_permuting_scaling": 0,
    "ipopt.mumps_scaling": 0,
}


def default_cache_dir() -> Path:
    base = os.environ.get("CROWDNAV_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "crowdnav")
    return Path(base) / "kernels"


@dataclass
class SolveOutcome:
    w: np.ndarray
    success: bool
    status: str
    iterations: int
    objective: float
    complementarity: float
    violation: float
    time_s: float
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    x: np.ndarray | None = None


def _ipopt_options(cfg: PlannerConfig) -> dict[str, Any]:
    return {
        "ipopt.tol": cfg.tol,
        "ipopt.constr_viol_tol": cfg.tol,
        "ipopt.compl_inf_tol": cfg.tol,
        "ipopt.acceptable_tol": 1e2 * cfg.tol,
        "ipopt.acceptable_iter": 5,
        "ipopt.max_iter": cfg.max_iter,
    }


def backend_options(cfg: PlannerConfig) -> dict[str, Any]:
    if cfg.backend == "ipopt":
        opts = {**FAST_IPOPT, **_ipopt_options(cfg)}
        if cfg.time_budget is not None:
            # IPOPT stops itself at the budget (options are fixed at build time, so each solve
            # gets the whole budget; the second solve only starts before the deadline: a call
            # takes at most about twice the budget, and a late answer is not used)
            opts["ipopt.max_wall_time"] = float(cfg.time_budget)
    elif cfg.backend == "sqpmethod":
        opts = {"max_iter": cfg.max_iter, "tol_pr": cfg.tol, "tol_du": cfg.tol,
                "min_step_size": 1e-12}
    else:
        opts = {"fatrop.tol": cfg.tol, "fatrop.max_iter": cfg.max_iter}
    return {**opts, **cfg.nlp_options}


class MPCCNLP:
    """The relaxed NLP of one model and its solver (built once)."""

    def __init__(self, model: MPCModel, cfg: PlannerConfig):
        t0 = time.perf_counter()
        self.model, self.cfg = model, cfg
        self.mpcc = model.problem.to_mpcc()
        self.cm = self.mpcc.canonical()
        if cfg.side_slacks:
            self.cm = self.cm.with_side_slacks()
        self.strategy = bl.make_strategy(cfg.strategy, {"polish": False})
        self.nlp = self.strategy.relax(self.cm)
        self.compiled = False
        self.solver = self._build(backend_options(cfg))
        self._fun = ca.Function("mpcc_eval", [self.mpcc.w, self.mpcc.p],
                                [self.mpcc.f, self.mpcc.g, self.mpcc.G, self.mpcc.H])
        # positions in the NLP variables of each pair's sides (single variables after the
        # side slacks): the active-set solve fixes one side per pair through its bounds
        self._pair_vars = None
        if cfg.side_slacks:
            gi, hi = _variable_index(self.cm.G, self.cm.z), _variable_index(self.cm.H, self.cm.z)
            if (gi >= 0).all() and (hi >= 0).all():
                self._pair_vars = (gi, hi)
        self.build_time_s = time.perf_counter() - t0

    def _build(self, opts: dict) -> ca.Function:
        """nlpsol with the ORCA half-plane kernels differentiated once per kernel (compiled to
        C with ``compile=True``, cached under ``cache_dir``)."""
        kernels = self.mpcc.meta.get("kernels")
        cache = Path(self.cfg.cache_dir) if self.cfg.cache_dir else default_cache_dir()
        if self.cfg.compile and kernels:
            try:
                solver = build_nlp_solver(self.nlp, self.cfg.backend, opts, name="sicnav",
                                          kernels=kernels, compile_kernels=True,
                                          kernel_cache=str(cache))
                self.compiled = True
                return solver
            except RuntimeError as exc:  # no gcc, or it failed: same problem, CasADi's VM
                log.warning("kernel compilation failed, using CasADi's VM: %s", exc)
        return build_nlp_solver(self.nlp, self.cfg.backend, opts, name="sicnav",
                                kernels=kernels, compile_kernels=False)

    # --- evaluation -------------------------------------------------------------------------
    def evaluate(self, w: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
        """(objective, constraint violation, natural complementarity residual) of w."""
        f, g, G, H = (np.array(v).ravel() for v in self._fun(w, p))
        m = self.mpcc
        viol = max(np.max(np.maximum(m.lbg - g, 0), initial=0.0),
                   np.max(np.maximum(g - m.ubg, 0), initial=0.0),
                   np.max(np.maximum(m.lbw - w, 0), initial=0.0),
                   np.max(np.maximum(w - m.ubw, 0), initial=0.0))
        comp = float(np.max(np.abs(np.minimum(G, H)), initial=0.0))
        return float(f[0]), float(viol), comp

    @property
    def has_active_set_solve(self) -> bool:
        return self._pair_vars is not None

    def solve_active_set(self, p: np.ndarray, w0: np.ndarray, rounds: int = 2,
                         deadline: float | None = None) -> SolveOutcome:
        """The MPCC on the branch of the warm start's lower-level active sets.

        Per pair, the side that is smaller at ``w0`` is fixed at 0 through its bound (the row
        ``G = 0`` with ``lam >= 0`` free, or ``lam = 0`` with ``G >= 0`` free), so the NLP is
        smooth and every solution satisfies complementarity exactly. Then up to ``rounds``
        times: pairs that are biactive at the solution and whose fixed side's bound multiplier
        says that side wants to grow switch branch, and the NLP is solved again from there;
        kept if the objective drops (a multiplier-guided step towards B-stationarity).
        """
        t0 = time.perf_counter()
        nlp = self.nlp
        gi, hi = self._pair_vars
        z = np.clip(self.cm.lift_w(w0, p), nlp.lbx[: nlp.n_z], nlp.ubx[: nlp.n_z])
        x = nlp.x0(z)
        g_fixed = x[gi] <= x[hi]  # G = 0 where G is the smaller side
        best, iters, status = None, 0, "not_solved"
        for r in range(rounds + 1):
            if r and deadline is not None and time.perf_counter() > deadline:
                break
            lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
            lbx[gi[g_fixed]] = ubx[gi[g_fixed]] = 0.0
            lbx[hi[~g_fixed]] = ubx[hi[~g_fixed]] = 0.0
            sol = self.solver(x0=np.clip(x, lbx, ubx), p=np.append(p, self.cfg.sigma[-1]),
                              lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
            st = self.solver.stats()
            iters += int(st.get("iter_count", 0))
            status = str(st.get("return_status", ""))
            x_new = np.array(sol["x"]).ravel()
            if not (st.get("success") and np.all(np.isfinite(x_new))):
                break
            w = self.cm.w_of_z(x_new[: nlp.n_z])
            f, viol, comp = self.evaluate(w, p)
            ok = viol <= 1e-5 and comp <= self.cfg.comp_tol and np.isfinite(f)
            if not ok or (best is not None and f >= best.objective - 1e-9 * max(1.0, abs(f))):
                break
            lam_x = np.array(sol["lam_x"]).ravel()
            best = SolveOutcome(w, True, status, iters, f, comp, viol, 0.0, lam_x,
                                np.array(sol["lam_g"]).ravel(), x_new)
            x = x_new
            biactive = (np.abs(x[gi]) <= 1e-7) & (np.abs(x[hi]) <= 1e-7)
            fixed_mult = np.where(g_fixed, lam_x[gi], lam_x[hi])
            flip = biactive & (fixed_mult > 1e-6 * max(1.0, float(np.max(np.abs(lam_x)))))
            if not flip.any():
                break
            g_fixed = np.where(flip, ~g_fixed, g_fixed)
        if best is None:
            best = SolveOutcome(np.array(w0, float), False, status, iters, np.inf, np.inf,
                                np.inf, 0.0)
        best.iterations = iters
        best.time_s = time.perf_counter() - t0
        return best

    def solve(self, p: np.ndarray, w0: np.ndarray, sigmas, deadline: float | None = None,
              lam_x0=None, lam_g0=None) -> SolveOutcome:
        t0 = time.perf_counter()
        nlp = self.nlp
        z0 = np.clip(self.cm.lift_w(w0, p), nlp.lbx[: nlp.n_z], nlp.ubx[: nlp.n_z])
        x = nlp.x0(z0)
        lam_x, lam_g = lam_x0, lam_g0
        iters, status, best = 0, "not_solved", None
        for k, sigma in enumerate(sigmas):
            if k and deadline is not None and time.perf_counter() > deadline:
                status = "time_budget"
                break
            args = {"x0": x, "p": np.append(p, sigma), "lbx": nlp.lbx, "ubx": nlp.ubx,
                    "lbg": nlp.lbg, "ubg": nlp.ubg}
            if lam_x is not None:
                args["lam_x0"], args["lam_g0"] = lam_x, lam_g
            sol = self.solver(**args)
            st = self.solver.stats()
            iters += int(st.get("iter_count", 0))
            x_new = np.array(sol["x"]).ravel()
            if not np.all(np.isfinite(x_new)):
                status = "nan"
                break
            x = x_new
            lam_x, lam_g = np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()
            w = self.cm.w_of_z(x[: nlp.n_z])
            f, viol, comp = self.evaluate(w, p)
            status = str(st.get("return_status", "")) or ("ok" if st.get("success") else "fail")
            ok = viol <= 1e-5 and comp <= self.cfg.comp_tol and np.isfinite(f)
            best = SolveOutcome(w, ok, status, iters, f, comp, viol, 0.0, lam_x, lam_g, x)
            if ok:
                break
        if best is None:
            best = SolveOutcome(np.array(w0, float), False, status, iters, np.inf, np.inf,
                                np.inf, 0.0)
        best.time_s = time.perf_counter() - t0
        return best


def _variable_index(sides: ca.SX, z: ca.SX) -> np.ndarray:
    """Per entry of ``sides``: the index of z it equals (coefficient 1, no constant), else -1."""
    var, coef, _, rest = single_variable_terms(sides, z)
    return np.array([var[i] if var[i] >= 0 and coef[i] == 1.0 and rest[i].is_zero() else -1
                     for i in range(var.size)], dtype=int)


class OptiBaseline:
    """The same relaxed NLP as a CasADi Opti problem (MX), IPOPT with default options except
    the tolerances; built once, solved from the same warm start (primal only)."""

    def __init__(self, fast: MPCCNLP, sigma: float):
        t0 = time.perf_counter()
        nlp = fast.nlp
        self.fast = fast
        opti = ca.Opti()
        x = opti.variable(int(nlp.x.numel()))
        p = opti.parameter(int(nlp.p.numel()))
        # the SX graph re-expressed in MX by substitution, node by node (no SX expansion)
        mx_f, mx_g = _sx_to_mx([nlp.f, nlp.g], [nlp.x, nlp.p], [x, p])
        opti.minimize(mx_f)
        opti.subject_to(opti.bounded(nlp.lbg, mx_g, nlp.ubg))
        lbx, ubx = nlp.lbx, nlp.ubx
        finite_lo, finite_hi = np.isfinite(lbx), np.isfinite(ubx)
        if finite_lo.any():
            idx = np.where(finite_lo)[0]
            opti.subject_to(x[idx.tolist()] >= lbx[idx])
        if finite_hi.any():
            idx = np.where(finite_hi)[0]
            opti.subject_to(x[idx.tolist()] <= ubx[idx])
        opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                **_ipopt_options(fast.cfg)}
        opti.solver("ipopt", opts)
        self.opti, self.x, self.p, self.sigma = opti, x, p, float(sigma)
        self.build_time_s = time.perf_counter() - t0

    def solve(self, p: np.ndarray, w0: np.ndarray) -> tuple[np.ndarray, bool, float]:
        t0 = time.perf_counter()
        nlp = self.fast.nlp
        z0 = np.clip(self.fast.cm.lift_w(w0, p), nlp.lbx[: nlp.n_z], nlp.ubx[: nlp.n_z])
        self.opti.set_initial(self.x, nlp.x0(z0))
        self.opti.set_value(self.p, np.append(p, self.sigma))
        try:
            sol = self.opti.solve()
            xv, ok = np.array(sol.value(self.x)).ravel(), True
        except RuntimeError:
            xv, ok = np.array(self.opti.debug.value(self.x)).ravel(), False
        return self.fast.cm.w_of_z(xv[: nlp.n_z]), ok, time.perf_counter() - t0


def _sx_to_mx(exprs, sx_inputs, mx_inputs):
    """Rebuild SX expressions as MX expressions operation by operation (the MX graph an Opti
    user writes by hand), via CasADi's algorithm view of the SX function."""
    f = ca.Function("f", sx_inputs, exprs)
    # MX Function whose graph is expanded to elementary MX operations
    out = f.call(mx_inputs, True, False)  # always_inline=True: inline the SX ops into MX
    return out
