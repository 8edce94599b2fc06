"""NLP solvers for the SICNav MPCC: the fast path and the Opti/IPOPT baseline.

Fast path: a configuration of `bilevel.MPCCSolver` (reductions, one ``nlpsol`` whose constraint
Jacobian and Lagrangian Hessian are assembled per ORCA half-plane kernel: the geometry is
differentiated once and mapped over every human pair and step, compiled to C by gcc and cached
on disk), solved from the feasible warm start at a short list of relaxation values, stopping at
the first acceptable answer or at the time budget; or the library's active-set solve on the
warm start's branch.

Baseline: the same relaxed NLP written as a CasADi ``Opti`` problem (MX graph, no SX expansion,
no code generation, no kernels, IPOPT with its default barrier start), built once; the original
SICNav implementation's approach.
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

import bilevel as bl

from .config import PlannerConfig
from .model import MPCModel
from .warm_start import fill_slacks

FAST_IPOPT: dict[str, Any] = {
    # start from the feasible warm start without pushing it far into the interior, with
    # least-squares multipliers (the warm start has no upper-level multipliers; zeros made
    # the first steps wander: docs/design-notes.md, "IPOPT options")
    "ipopt.warm_start_init_point": "no",
    "ipopt.bound_push": 1e-6,
    "ipopt.bound_frac": 1e-6,
    "ipopt.mu_init": 1e-2,
    "ipopt.linear_solver": "mumps",
    # MUMPS' own scaling costs a quarter of the solve on these small KKT systems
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
    stats: dict | None = None
    converged: bool | None = None  # None: the same as success
    certificate: float | None = None  # the certificate, where the planner computed it

    @property
    def is_converged(self) -> bool:
        return self.success if self.converged is None else self.converged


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
            # a backstop only: options are fixed at build time, so this bounds one IPOPT solve
            # by the whole budget; `DeadlineStop` stops it at the call's deadline
            opts["ipopt.max_wall_time"] = float(cfg.time_budget)
    elif cfg.backend == "sqpmethod":
        opts = {"max_iter": cfg.max_iter, "tol_pr": cfg.tol, "tol_du": cfg.tol,
                "min_step_size": 1e-12}
    else:
        opts = {"fatrop.tol": cfg.tol, "fatrop.max_iter": cfg.max_iter}
    return {**opts, **cfg.nlp_options}


class DeadlineStop(ca.Callback):
    """An nlpsol ``iteration_callback`` that stops the solve (IPOPT: User_Requested_Stop) at
    the first iteration past `deadline` (a `time.perf_counter()` value; None: never). Its
    inputs are declared empty, so CasADi checks no sizes and one instance serves every nlpsol
    the library builds (relaxed, branch) and passes it no iterate (about 1 us per iteration)."""

    def __init__(self):
        ca.Callback.__init__(self)
        self.deadline: float | None = None
        self.stops = 0
        self.construct("deadline_stop", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        stop = self.deadline is not None and time.perf_counter() > self.deadline
        self.stops += stop
        return [int(stop)]

    @contextlib.contextmanager
    def until(self, deadline: float | None):
        """Stop solves at `deadline` inside the block."""
        self.deadline = deadline
        try:
            yield
        finally:
            self.deadline = None


STOPPABLE_BACKENDS = ("ipopt", "sqpmethod")
"""Backends whose solves `DeadlineStop` can end mid-solve (fatrop: only between solves)."""


class MPCCNLP:
    """The planner's configuration of `bilevel.MPCCSolver` for one model (built once).

    Penalty MPCC (``cfg.strategy``) with side slacks on IPOPT, one IPOPT instance for every
    relaxation value of ``cfg.sigma`` (tried in order, stopping at the first acceptable answer:
    violation <= 1e-5 and natural residual <= ``cfg.comp_tol``), ORCA half-plane kernels
    compiled to C; the active-set solve on the same NLP at ``cfg.sigma[-1]``. With a time
    budget every solve stops at the deadline it is given (`DeadlineStop`; the real-time
    iterations check it themselves).
    """

    def __init__(self, model: MPCModel, cfg: PlannerConfig):
        t0 = time.perf_counter()
        self.model, self.cfg = model, cfg
        self.mpcc = model.problem.to_mpcc()
        cache = Path(cfg.cache_dir) if cfg.cache_dir else default_cache_dir()
        options = backend_options(cfg)
        self.stop = DeadlineStop()
        if cfg.time_budget is not None and cfg.backend in STOPPABLE_BACKENDS:
            options["iteration_callback"] = self.stop
        self.solver = bl.MPCCSolver(
            self.mpcc, cfg.strategy, cfg.backend,
            {"polish": False, "schedule_values": tuple(cfg.sigma)}, options,
            feas_tol=ACCEPT_VIOLATION, residual_tol=cfg.comp_tol, ipopt_profile="default",
            compile_kernels=cfg.compile, kernel_cache=str(cache), side_slacks=cfg.side_slacks,
            stop_rule="acceptable", active_set_nlp="relaxed",
            active_set=bl.ActiveSetOptions(rounds=cfg.active_set_rounds,
                                           retry_near_biactive=False),
        )
        self.nlp = self.solver.relaxed
        self.prepared = False  # every solve kind run once (`SICNavPlanner._solve`)
        self.implicit: bl.ImplicitSolver | None = None  # built by the first implicit solve
        self.build_time_s = time.perf_counter() - t0

    # --- evaluation -------------------------------------------------------------------------
    def evaluate(self, w: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
        """(objective, constraint violation, natural complementarity residual) of w."""
        a = self.mpcc.assess(w, p)
        return a.objective, a.violation, a.complementarity

    @property
    def has_active_set_solve(self) -> bool:
        return self.solver.active_set_available

    def solve_active_set(self, p: np.ndarray, w0: np.ndarray, rounds: int = 2,
                         deadline: float | None = None) -> SolveOutcome:
        """The MPCC on the branch of the warm start's lower-level active sets, re-branched
        ``rounds`` times (`bilevel.MPCCSolver.solve_active_set`)."""
        with self.stop.until(deadline):
            r = self.solver.solve_active_set(p, w0, rounds=rounds, deadline=deadline)
        return _outcome(r, w0)

    def solve_realtime(self, p: np.ndarray, w0: np.ndarray, options: bl.RealTimeOptions,
                       deadline: float | None = None) -> SolveOutcome:
        """Real-time iterations on the warm start's branch (`bilevel.MPCCSolver.solve_realtime`)
        with the calling planner's options (they are not part of the structure cache key)."""
        r = self.solver.solve_realtime(p, w0, options=options, deadline=deadline)
        out = _outcome(r, w0)
        out.stats = r.stats
        return out

    def solve_implicit(self, p: np.ndarray, w0: np.ndarray, options: bl.ImplicitOptions,
                       deadline: float | None = None, accept_unconverged: bool = False
                       ) -> SolveOutcome:
        """The implicit strategy from w0's controls and slacks (`bilevel.ImplicitSolver`,
        built on first use): every iterate's human predictions are relaxed-ORCA argmins. With
        `accept_unconverged` a feasible unconverged answer counts as a success (not as
        converged)."""
        if self.implicit is None:
            cache = Path(self.cfg.cache_dir) if self.cfg.cache_dir else default_cache_dir()
            self.implicit = bl.ImplicitSolver(self.model.problem, options, certify=False,
                                              mpcc=self.mpcc, compile_kernels=self.cfg.compile,
                                              kernel_cache=str(cache))
        r = self.implicit.solve(p, w0, options=options, deadline=deadline).mpcc_result
        ok = r.success and r.constraint_violation <= ACCEPT_VIOLATION
        w, objective, violation, comp = r.w, r.objective, r.constraint_violation, \
            r.complementarity_residual
        usable = ok
        if (not ok and accept_unconverged and r.stats["lower_levels_solved"]
                and r.nlp_status in ("line_search_failed", "max_iter")):
            # the last step's linearised clearance rows can leave a small violation: the
            # clearance slacks at their smallest feasible values remove it (they feed nothing
            # else)
            w = r.w.copy()
            fill_slacks(self.model, w, p)
            objective, violation, comp = self.evaluate(w, p)
            usable = violation <= ACCEPT_VIOLATION
        out = SolveOutcome(w, usable, r.nlp_status, r.iterations, objective, comp, violation,
                           r.wall_time_s, converged=ok)
        out.stats = {k: v for k, v in r.stats.items() if k != "history"}
        return out

    def solve(self, p: np.ndarray, w0: np.ndarray, deadline: float | None = None
              ) -> SolveOutcome:
        """The penalty MPCC from w0 (`bilevel.MPCCSolver.solve`)."""
        with self.stop.until(deadline):
            r = self.solver.solve(p, w0, deadline=deadline)
        return _outcome(r, w0)


ACCEPT_VIOLATION = 1e-5
"""Largest constraint violation of an accepted solve."""


def _outcome(r: bl.MPCCResult, w0: np.ndarray) -> SolveOutcome:
    status = r.nlp_status or ("ok" if r.success else "fail")
    if not np.isfinite(r.objective) or r.x is None:
        return SolveOutcome(np.array(w0, float), False, status, r.iterations, np.inf, np.inf,
                            np.inf, r.wall_time_s)
    return SolveOutcome(r.w, r.success, status, r.iterations, r.objective,
                        r.complementarity_residual, r.constraint_violation, r.wall_time_s,
                        r.lam_x, r.lam_g, r.x)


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
        self.opti.set_initial(self.x, self.fast.solver.initial_point(w0, p))
        self.opti.set_value(self.p, np.append(p, self.sigma))
        try:
            sol = self.opti.solve()
            xv, ok = np.array(sol.value(self.x)).ravel(), True
        except RuntimeError:
            xv, ok = np.array(self.opti.debug.value(self.x)).ravel(), False
        return self.fast.solver.w_of_x(xv), ok, time.perf_counter() - t0


def _sx_to_mx(exprs, sx_inputs, mx_inputs):
    """Rebuild SX expressions as MX expressions operation by operation (the MX graph an Opti
    user writes by hand), via CasADi's algorithm view of the SX function."""
    f = ca.Function("f", sx_inputs, exprs)
    # MX Function whose graph is expanded to elementary MX operations
    out = f.call(mx_inputs, True, False)  # always_inline=True: inline the SX ops into MX
    return out
