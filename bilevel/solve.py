"""Strategy + NLP backend + homotopy loop: build once, solve many times.

`MPCCSolver(mpcc, strategy, nlp)` canonicalises the MPCC, relaxes it with the strategy, and builds
one CasADi `nlpsol` whose parameters are [mpcc parameters; sigma]. Each `solve(p, w0, warm)` then
only walks the homotopy schedule with new numbers, warm-starting primal and dual values from the
previous step (or from a previous result, as an MPC does every step).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .errors import UnknownStrategyError
from .mpcc import MPCC, CanonicalMPCC
from .reformulations import HomotopyOptions, make_strategy
from .reformulations.base import RelaxedNLP

log = logging.getLogger(__name__)

NLP_BACKENDS = ("ipopt", "sqpmethod", "fatrop")

_DEFAULT_NLP_OPTIONS: dict[str, dict[str, Any]] = {
    "ipopt": {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": 3000,
        "ipopt.tol": 1e-9,
        "ipopt.acceptable_tol": 1e-7,
    },
    "sqpmethod": {
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
        "convexify_strategy": "regularize",
        "max_iter": 200,
        "error_on_fail": False,
    },
    "fatrop": {
        "print_time": False,
        "structure_detection": "auto",
        "fatrop.print_level": 0,
    },
}


def build_nlp_solver(
    nlp: RelaxedNLP,
    backend: str = "ipopt",
    options: dict[str, Any] | None = None,
    name: str = "bilevel_nlp",
) -> ca.Function:
    """A CasADi nlpsol for `nlp` with backend defaults overridden by `options`."""
    if backend not in NLP_BACKENDS:
        raise UnknownStrategyError(
            f"unknown NLP backend {backend!r}; available: {list(NLP_BACKENDS)}"
        )
    opts = dict(_DEFAULT_NLP_OPTIONS[backend])
    for key, value in (options or {}).items():
        if isinstance(value, dict) and isinstance(opts.get(key), dict):
            opts[key] = {**opts[key], **value}
        else:
            opts[key] = value
    problem = {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}
    return ca.nlpsol(name, backend, problem, opts)


@dataclass
class HomotopyStep:
    sigma: float
    status: str
    success: bool
    iterations: int
    objective: float
    complementarity: float  # natural residual on the canonical pairs after this step
    wall_time_s: float


@dataclass
class MPCCResult:
    """Solution of an MPCC with its certificates (natural residual, constraint violation)."""

    w: np.ndarray
    objective: float
    status: str  # "solved", "not_converged", "infeasible"
    success: bool
    iterations: int
    wall_time_s: float
    complementarity_residual: float
    constraint_violation: float
    strategy: str
    nlp: str
    history: list[HomotopyStep] = field(default_factory=list)
    polished: bool = False
    x: np.ndarray | None = None  # last NLP primal (for warm starts)
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    z: np.ndarray | None = None  # canonical variables (w plus lifted box-pair variables)

    def to_dict(self) -> dict[str, Any]:
        return {
            "strategy": self.strategy,
            "status": self.status,
            "objective": float(self.objective),
            "complementarity_residual": float(self.complementarity_residual),
            "constraint_violation": float(self.constraint_violation),
            "iterations": int(self.iterations),
            "wall_time_s": float(self.wall_time_s),
            "w": [float(v) for v in self.w],
        }


class MPCCSolver:
    """Build once (canonical form, relaxation, nlpsol), solve many times with new parameters.

    Args:
        mpcc: the problem.
        strategy: name in `bilevel.reformulations.STRATEGIES`.
        nlp: "ipopt" (default), "sqpmethod" or "fatrop".
        strategy_options: dict or options dataclass (sigma_0, sigma_N, kappa, max_homotopy_iter,
            comp_tol, polish, and strategy-specific fields).
        nlp_options: CasADi nlpsol options merged over the backend defaults.
        feas_tol: a result counts as solved when the natural complementarity residual and the
            constraint violation are both at most this.
    """

    def __init__(
        self,
        mpcc: MPCC,
        strategy: str = "scholtes",
        nlp: str = "ipopt",
        strategy_options: dict[str, Any] | HomotopyOptions | None = None,
        nlp_options: dict[str, Any] | None = None,
        feas_tol: float = 1e-6,
    ) -> None:
        t0 = time.perf_counter()
        self.mpcc = mpcc
        self.strategy = make_strategy(strategy, strategy_options)
        self.backend = nlp
        self.feas_tol = float(feas_tol)
        self.canonical: CanonicalMPCC = mpcc.canonical()
        self.relaxed: RelaxedNLP = self.strategy.relax(self.canonical)
        self.solver = build_nlp_solver(
            self.relaxed, nlp, nlp_options, name=f"{mpcc.name}_{strategy}"
        )
        cm = self.canonical
        self._pairs = ca.Function("pairs", [cm.z, cm.p], [cm.G, cm.H])
        self._nlp_options = nlp_options
        self._polish_solver: ca.Function | None = None
        self.build_time_s = time.perf_counter() - t0

    # --- helpers ----------------------------------------------------------------------------
    def _canonical_residual(self, z: np.ndarray, p: np.ndarray) -> float:
        if not self.canonical.n_comp:
            return 0.0
        G, H = (np.array(v).ravel() for v in self._pairs(z, p))
        return float(np.max(np.abs(np.minimum(G, H))))

    def _polish(self) -> ca.Function:
        """Tightened NLP for an identified active set: rows G and H with per-solve bounds."""
        if self._polish_solver is None:
            cm = self.canonical
            nlp = RelaxedNLP(
                x=cm.z,
                p=ca.vertcat(cm.p, ca.SX.sym("unused")),
                f=cm.f,
                g=ca.vertcat(cm.g, cm.G, cm.H),
                lbx=cm.lbz,
                ubx=cm.ubz,
                lbg=np.zeros(0),
                ubg=np.zeros(0),
                n_z=int(cm.z.numel()),
                extra_x0=np.zeros(0),
            )
            self._polish_solver = build_nlp_solver(
                nlp, self.backend, self._nlp_options, name=f"{self.mpcc.name}_polish"
            )
        return self._polish_solver

    def _project(self, z0: np.ndarray) -> np.ndarray:
        lb, ub = self.relaxed.lbx[: z0.size], self.relaxed.ubx[: z0.size]
        return np.clip(z0, lb, ub)

    # --- solve ------------------------------------------------------------------------------
    def solve(
        self,
        p: np.ndarray | None = None,
        w0: np.ndarray | None = None,
        *,
        warm: MPCCResult | None = None,
        lam_x0: np.ndarray | None = None,
        lam_g0: np.ndarray | None = None,
        multistart: int = 0,
        seed: int = 0,
    ) -> MPCCResult:
        """Walk the homotopy; with `multistart` > 0 also try that many seeded random starts."""
        best = self._solve_once(p, w0, warm, lam_x0, lam_g0)
        if multistart:
            rng = np.random.default_rng(seed)
            base = self.mpcc.w0 if w0 is None else np.asarray(w0, dtype=float)
            for _ in range(int(multistart)):
                scale = np.maximum(1.0, np.abs(base))
                start = base + scale * rng.standard_normal(base.size)
                cand = self._solve_once(p, start, None, None, None)
                cand.wall_time_s += best.wall_time_s
                if _better(cand, best):
                    best = cand
                else:
                    best.wall_time_s = cand.wall_time_s
        return best

    def _solve_once(self, p, w0, warm, lam_x0, lam_g0) -> MPCCResult:
        t_start = time.perf_counter()
        m, nlp = self.mpcc, self.relaxed
        p_val = m.p0 if p is None else np.asarray(p, dtype=float).ravel()
        if p_val.size != m.n_p:
            raise ValueError(f"{m.name}: expected {m.n_p} parameter values, got {p_val.size}")
        if warm is not None and warm.x is not None:
            x = warm.x.copy()
            lam_x = None if warm.lam_x is None else warm.lam_x.copy()
            lam_g = None if warm.lam_g is None else warm.lam_g.copy()
        else:
            w_init = m.w0 if w0 is None else np.asarray(w0, dtype=float).ravel()
            if w_init.size != m.n_w:
                raise ValueError(f"{m.name}: w0 must have {m.n_w} entries, got {w_init.size}")
            z0 = self._project(self.canonical.lift_w(w_init))
            x = nlp.x0(z0)
            lam_x, lam_g = lam_x0, lam_g0
        history: list[HomotopyStep] = []
        iterations = 0
        last_good: tuple | None = None
        for sigma in self.strategy.schedule():
            t0 = time.perf_counter()
            args = {
                "x0": x,
                "p": np.append(p_val, sigma),
                "lbx": nlp.lbx,
                "ubx": nlp.ubx,
                "lbg": nlp.lbg,
                "ubg": nlp.ubg,
            }
            if lam_x is not None:
                args["lam_x0"] = lam_x
            if lam_g is not None:
                args["lam_g0"] = lam_g
            sol = self.solver(**args)
            stats = self.solver.stats()
            it = int(stats.get("iter_count", 0))
            iterations += it
            x_new = np.array(sol["x"]).ravel()
            ok = bool(stats.get("success", False))
            if np.all(np.isfinite(x_new)):
                x = x_new
                lam_x = np.array(sol["lam_x"]).ravel()
                lam_g = np.array(sol["lam_g"]).ravel()
            res = self._canonical_residual(x[: nlp.n_z], p_val)
            history.append(
                HomotopyStep(
                    float(sigma),
                    str(stats.get("return_status", "")),
                    ok,
                    it,
                    float(sol["f"]),
                    res,
                    time.perf_counter() - t0,
                )
            )
            if ok:
                last_good = (x.copy(), lam_x.copy(), lam_g.copy())
            if res <= self.strategy.options.comp_tol and ok:
                break
        if not history[-1].success and last_good is not None:
            x, lam_x, lam_g = last_good
        z = x[: nlp.n_z]
        polished = False
        opts = self.strategy.options
        if opts.polish and self.canonical.n_comp and self._canonical_residual(z, p_val) > 0:
            z_pol, pol_it = self._try_polish(z, p_val)
            iterations += pol_it
            if z_pol is not None:
                z, polished = z_pol, True
        w = self.canonical.w_of_z(z)
        comp = m.complementarity_residual(w, p_val)
        viol = m.constraint_violation(w, p_val)
        f_val = float(m.evaluate(w, p_val)["f"])
        success = comp <= self.feas_tol and viol <= self.feas_tol and np.isfinite(f_val)
        if success:
            status = "solved"
        elif viol > self.feas_tol and not any(h.success for h in history):
            status = "infeasible"
        else:
            status = "not_converged"
        return MPCCResult(
            w=w,
            objective=f_val,
            status=status,
            success=success,
            iterations=iterations,
            wall_time_s=time.perf_counter() - t_start,
            complementarity_residual=comp,
            constraint_violation=viol,
            strategy=self.strategy.name,
            nlp=self.backend,
            history=history,
            polished=polished,
            x=x,
            lam_x=lam_x,
            lam_g=lam_g,
            z=z,
        )

    def _try_polish(self, z: np.ndarray, p_val: np.ndarray) -> tuple[np.ndarray | None, int]:
        """Fix G_i = 0 where G_i <= H_i (else H_i = 0) and re-solve; accept if not worse."""
        cm = self.canonical
        G, H = (np.array(v).ravel() for v in self._pairs(z, p_val))
        n = cm.n_comp
        g_is_zero = G <= H
        lb_pairs = np.zeros(2 * n)
        ub_pairs = np.concatenate(
            [np.where(g_is_zero, 0.0, np.inf), np.where(g_is_zero, np.inf, 0.0)]
        )
        solver = self._polish()
        sol = solver(
            x0=z,
            p=np.append(p_val, 0.0),
            lbx=cm.lbz,
            ubx=cm.ubz,
            lbg=np.concatenate([cm.lbg, lb_pairs]),
            ubg=np.concatenate([cm.ubg, ub_pairs]),
        )
        stats = solver.stats()
        it = int(stats.get("iter_count", 0))
        z_new = np.array(sol["x"]).ravel()
        if not stats.get("success", False) or not np.all(np.isfinite(z_new)):
            return None, it
        m = self.mpcc
        w_old, w_new = cm.w_of_z(z), cm.w_of_z(z_new)
        f_old = float(m.evaluate(w_old, p_val)["f"])
        f_new = float(m.evaluate(w_new, p_val)["f"])
        ok_feas = m.constraint_violation(w_new, p_val) <= self.feas_tol
        if ok_feas and f_new <= f_old + 1e-6 * max(1.0, abs(f_old)):
            return z_new, it
        old_ok = (
            m.complementarity_residual(w_old, p_val) <= self.feas_tol
            and m.constraint_violation(w_old, p_val) <= self.feas_tol
        )
        return (None if old_ok else z_new if ok_feas else None), it


def _better(a: MPCCResult, b: MPCCResult) -> bool:
    """Prefer solved over unsolved, then lower objective, then lower residual."""
    if a.success != b.success:
        return a.success
    if a.success:
        return a.objective < b.objective - 1e-9 * max(1.0, abs(b.objective))
    return max(a.complementarity_residual, a.constraint_violation) < max(
        b.complementarity_residual, b.constraint_violation
    )


def solve_mpcc(
    mpcc: MPCC, strategy: str = "scholtes", nlp: str = "ipopt", **kwargs: Any
) -> MPCCResult:
    """One-shot convenience: build an MPCCSolver and solve once (kwargs split by name)."""
    build_keys = {"strategy_options", "nlp_options", "feas_tol"}
    build = {k: v for k, v in kwargs.items() if k in build_keys}
    run = {k: v for k, v in kwargs.items() if k not in build_keys}
    return MPCCSolver(mpcc, strategy, nlp, **build).solve(**run)
