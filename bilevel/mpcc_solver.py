"""Solve an MPCC: reductions, homotopy, active-set polish, orchestration. Build once, solve many.

`MPCCSolver(mpcc, strategy, nlp)` applies the reduction chain (canonical form, optionally side
slacks, the strategy's relaxation) and builds one CasADi nlpsol whose parameters are
[mpcc parameters; sigma]. Each `solve(p, w0, warm)` walks the homotopy (`bilevel.homotopy`)
with new numbers, polishes on the identified branch (`bilevel.active_set`) and maps the answer
back through the chain; multistart, a strategy portfolio and a deadline sit on top.
`solve_active_set` solves the branch of a start directly.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .active_set import ActiveSetOptions, ActiveSetSolver, branch_nlp, sides_are_variables
from .backends import (
    BRANCH_IPOPT_OPTIONS,
    IPOPT_PROFILES,
    WARM_IPOPT_OPTIONS,
    build_nlp_solver,
)
from .errors import DeclarationError, UnknownStrategyError
from .homotopy import HomotopyStep, walk
from .mpcc import MPCC, CanonicalMPCC
from .realtime import RealTimeOptions, RealTimeSolver
from .reformulations import GLOBAL_STRATEGIES, LOCAL_STRATEGIES, HomotopyOptions, make_strategy
from .reformulations.base import Chain, RelaxedNLP, Solution
from .reformulations.canonical import Canonicalize
from .reformulations.side_slacks import SideSlacks, add_side_slacks
from .symbols import casadi_name, finite_vector
from .verify import OptimalityCertificate

STOP_RULES = ("converged", "acceptable")
ACTIVE_SET_NLPS = ("exact", "relaxed")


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
    nlp_status: str = ""  # the NLP solver's return status of the last solve used
    solution: Solution | None = None  # (w, multipliers of w's bounds and g's rows) mapped back
    g_fixed: np.ndarray | None = None  # branch of a branch solve: per pair, True where G = 0
    stats: dict[str, Any] = field(default_factory=dict)  # solve_realtime: residuals, time split
    optimality: OptimalityCertificate | None = None  # set by the global (mixed-integer) strategies

    def to_dict(self) -> dict[str, Any]:
        extra = {} if self.optimality is None else {
            "proven": bool(self.optimality.proven), "gap": float(self.optimality.gap),
            "bound": float(self.optimality.bound), "mip_solver": self.optimality.solver}
        return {
            "strategy": self.strategy,
            "status": self.status,
            "objective": float(self.objective),
            "complementarity_residual": float(self.complementarity_residual),
            "constraint_violation": float(self.constraint_violation),
            "iterations": int(self.iterations),
            "wall_time_s": float(self.wall_time_s),
            "w": [float(v) for v in self.w],
            **extra,
        }


class MPCCSolver:
    """Build once (reduction chain, nlpsol), solve many times with new parameters.

    Args:
        mpcc: the problem (its `kernels` keep their structure in every NLP built here).
        strategy: name in `bilevel.reformulations.STRATEGIES`.
        nlp: "ipopt" (default), "sqpmethod" or "fatrop".
        strategy_options: dict or options dataclass (sigma_0, sigma_N, kappa, max_homotopy_iter,
            comp_tol, polish, schedule_values, and strategy-specific fields).
        nlp_options: CasADi nlpsol options merged over the backend defaults.
        feas_tol: a result counts as solved when the constraint violation is at most this and
            the natural complementarity residual at most `residual_tol` (default feas_tol).
        ipopt_profile: how IPOPT is set up along the homotopy, one of `IPOPT_PROFILES`
            ("warm" by default: a second IPOPT instance with `WARM_IPOPT_OPTIONS` for every step
            after the first). Ignored for the other backends.
        polish_rounds: re-branching rounds of the polish (`ActiveSetOptions.rounds`) when
            `active_set` is not given.
        compile_kernels: compile the kernels' derivatives to C (gcc, cached under
            `kernel_cache`; without gcc CasADi's VM, with a warning); without, they are still
            assembled per kernel. Also switches `mpcc`'s own evaluation to the compiled kernels
            (`MPCC.compile_evaluation`).
        side_slacks: apply the `SideSlacks` reduction before the strategy.
        stop_rule: "converged" ends the homotopy at the first step the NLP solver converged on
            with canonical residual <= comp_tol; "acceptable" at the first step whose answer
            passes the solved test above, whatever the NLP solver's status.
        active_set: options of the polish and of `solve_active_set`.
        active_set_nlp: "exact" (default): branches are solved on the unrelaxed NLP (side
            slacks added where needed, its own nlpsol); "relaxed": on the strategy's NLP at the
            schedule's last sigma with the same nlpsol (needs every side to be a variable of
            it, see `active_set_available`).
    """

    def __init__(
        self,
        mpcc: MPCC,
        strategy: str = "scholtes",
        nlp: str = "ipopt",
        strategy_options: dict[str, Any] | HomotopyOptions | None = None,
        nlp_options: dict[str, Any] | None = None,
        feas_tol: float = 1e-6,
        *,
        ipopt_profile: str = "warm",
        polish_rounds: int = 3,
        compile_kernels: bool = False,
        kernel_cache: str | None = None,
        side_slacks: bool = False,
        residual_tol: float | None = None,
        stop_rule: str = "converged",
        active_set: ActiveSetOptions | None = None,
        active_set_nlp: str = "exact",
    ) -> None:
        t0 = time.perf_counter()
        if ipopt_profile not in IPOPT_PROFILES:
            raise UnknownStrategyError(
                f"unknown ipopt_profile {ipopt_profile!r}; available: {list(IPOPT_PROFILES)}"
            )
        if stop_rule not in STOP_RULES:
            raise UnknownStrategyError(
                f"unknown stop_rule {stop_rule!r}; available: {list(STOP_RULES)}")
        if active_set_nlp not in ACTIVE_SET_NLPS:
            raise UnknownStrategyError(
                f"unknown active_set_nlp {active_set_nlp!r}; available: {list(ACTIVE_SET_NLPS)}")
        if strategy in GLOBAL_STRATEGIES:
            raise UnknownStrategyError(
                f"{mpcc.name}: {strategy!r} is a mixed-integer strategy: solve it with "
                "MixedIntegerSolver, solve_mpcc or bl.solve (MPCCSolver runs the local ones: "
                f"{list(LOCAL_STRATEGIES)})")
        self.mpcc = mpcc
        self.strategy = make_strategy(strategy, strategy_options)
        self.backend = nlp
        for label, tol in (("feas_tol", feas_tol), ("residual_tol", residual_tol)):
            if tol is not None and not (isinstance(tol, (int, float)) and 0 < tol < np.inf):
                raise DeclarationError(f"{mpcc.name}: {label} must be a finite number > 0, "
                                       f"got {tol!r}")
        _count(polish_rounds, f"{mpcc.name}: polish_rounds")
        self.feas_tol = float(feas_tol)
        self.residual_tol = self.feas_tol if residual_tol is None else float(residual_tol)
        self.ipopt_profile = ipopt_profile if nlp == "ipopt" else "default"
        self.stop_rule = stop_rule
        self.active_set_options = active_set or ActiveSetOptions(rounds=int(polish_rounds))
        self.active_set_nlp = active_set_nlp
        self.side_slacks = bool(side_slacks)
        reductions: list[Any] = [Canonicalize()]
        if side_slacks:
            reductions.append(SideSlacks())
        self.chain = Chain([*reductions, self.strategy])
        self.relaxed: RelaxedNLP
        self.relaxed, inverses = self.chain.apply(mpcc)
        self.canonical: CanonicalMPCC = inverses[-1].source  # what the strategy saw
        self._mpcc_chain = Chain(reductions, inverses[:-1])
        self._nlp_options = dict(nlp_options or {})
        self._build_args = {"compile_kernels": bool(compile_kernels),
                            "kernel_cache": kernel_cache}
        if compile_kernels:  # the assessments of every answer use the compiled kernels too
            mpcc.compile_evaluation(kernel_cache)
        self.solver = build_nlp_solver(
            self.relaxed, nlp, self._nlp_options, name=casadi_name(mpcc.name, strategy),
            **self._build_args,
        )
        self._warm_solver: ca.Function | None = None
        cm = self.canonical
        self._pairs = ca.Function("pairs", [cm.z, cm.p], [cm.G, cm.H])
        self._active_set: ActiveSetSolver | None = None
        self._exact_branch: ActiveSetSolver | None = None
        self._realtime: RealTimeSolver | None = None
        self._sides_are_variables: bool | None = None
        self._portfolio: dict[str, MPCCSolver] = {}
        self.build_time_s = time.perf_counter() - t0

    # --- points ------------------------------------------------------------------------------
    def initial_point(self, w0: np.ndarray | None = None, p: np.ndarray | None = None
                      ) -> np.ndarray:
        """The NLP start for an MPCC point w0 (default mpcc.w0) at parameters p (default p0):
        lifted through the reductions, the MPCC variables projected onto their bounds."""
        m = self.mpcc
        w = m.w0 if w0 is None else np.asarray(w0, dtype=float).ravel()
        if w.size != m.n_w:
            raise ValueError(f"{m.name}: w0 must have {m.n_w} entries, got {w.size}")
        pv = m.p0 if p is None else np.asarray(p, dtype=float).ravel()
        return self.relaxed.x0(self._project(self._mpcc_chain.lift(w, pv)))

    def w_of_x(self, x: np.ndarray) -> np.ndarray:
        """The MPCC variables of an NLP point (the chain's inverse on primal values)."""
        return self.canonical.w_of_z(np.asarray(x, dtype=float).ravel()[: self.relaxed.n_z])

    def _canonical_residual(self, z: np.ndarray, p: np.ndarray) -> float:
        if not self.canonical.n_comp:
            return 0.0
        G, H = (np.array(v).ravel() for v in self._pairs(z, p))
        return float(np.max(np.abs(np.minimum(G, H))))

    def _project(self, z0: np.ndarray) -> np.ndarray:
        lb, ub = self.relaxed.lbx[: z0.size], self.relaxed.ubx[: z0.size]
        return np.clip(z0, lb, ub)

    def _accepts(self, w: np.ndarray, p: np.ndarray) -> tuple[bool, float]:
        a = self.mpcc.assess(w, p)
        ok = (a.violation <= self.feas_tol and a.complementarity <= self.residual_tol
              and np.isfinite(a.objective))
        return bool(ok), a.objective

    def _step_solver(self, k: int, profile: str | None = None) -> ca.Function:
        """The nlpsol for homotopy step k (k = 0 is the first step of a solve)."""
        profile = self.ipopt_profile if profile is None else profile
        if profile == "default" or (k == 0 and profile == "warm"):
            return self.solver
        if self._warm_solver is None:
            opts = {**WARM_IPOPT_OPTIONS, **self._nlp_options}
            self._warm_solver = build_nlp_solver(
                self.relaxed, self.backend, opts, name=casadi_name(self.mpcc.name, "warm"),
                **self._build_args,
            )
        return self._warm_solver

    # --- active set --------------------------------------------------------------------------
    @property
    def active_set_available(self) -> bool:
        """Can branches be solved (always with "exact"; with "relaxed" when every side is a
        variable of the strategy's NLP, e.g. after side slacks)?"""
        if self._sides_are_variables is None:
            self._sides_are_variables = sides_are_variables(self.canonical)
        return self.active_set_nlp == "exact" or self._sides_are_variables

    def _branch_solver(self) -> ActiveSetSolver:
        if self._active_set is None:
            if self.active_set_nlp == "relaxed":
                if not sides_are_variables(self.canonical):
                    raise UnknownStrategyError(
                        f"{self.mpcc.name}: active_set_nlp='relaxed' needs every side to be a "
                        "variable (side_slacks=True)")
                self._active_set = ActiveSetSolver(self.canonical, self.relaxed, self.solver,
                                                   self.strategy.schedule()[-1])
            else:
                cm_b = add_side_slacks(self.canonical)
                nlp_b = branch_nlp(cm_b)
                opts = self._nlp_options
                if self.backend == "ipopt":
                    opts = {**BRANCH_IPOPT_OPTIONS, **opts}
                solver = build_nlp_solver(nlp_b, self.backend, opts,
                                          name=casadi_name(self.mpcc.name, "branch"),
                                          **self._build_args)
                self._active_set = ActiveSetSolver(cm_b, nlp_b, solver, 0.0)
        return self._active_set

    def _branch_point(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """An NLP point of the branch solver for canonical variables z."""
        asv = self._branch_solver()
        if asv.nlp is self.relaxed:
            return self.relaxed.x0(z)
        x = z
        if asv.cm is not self.canonical:  # side slacks added for the branch NLP
            x = np.concatenate([z, np.array(asv.cm.side_values(z, p)).ravel()])
        return asv.nlp.x0(x)

    def solve_active_set(self, p: np.ndarray | None = None, w0: np.ndarray | None = None, *,
                         rounds: int | None = None, deadline: float | None = None
                         ) -> MPCCResult:
        """The MPCC on the branch of w0 (per pair the smaller side fixed at 0), re-branched by
        multipliers (`ActiveSetOptions`, `rounds` overriding its rounds). Exact
        complementarity; a local answer of that branch's neighbourhood."""
        t0 = time.perf_counter()
        m = self.mpcc
        p_val = self._parameters(p)
        opts = self.active_set_options
        if rounds is not None:
            opts = ActiveSetOptions(**{**opts.__dict__, "rounds": int(rounds)})
        z0 = self.initial_point(w0, p_val)[: self.relaxed.n_z]
        asv = self._branch_solver()
        n_z = self.relaxed.n_z
        res = asv.solve(p_val, self._branch_point(z0, p_val),
                        lambda x: self._accepts(self.w_of_x(x[:n_z]), p_val), opts,
                        deadline=deadline)
        if not res.success:
            w = self.canonical.w_of_z(z0)
            a = m.assess(w, p_val)
            return MPCCResult(w, np.inf, "not_converged", False, res.iterations,
                              time.perf_counter() - t0, a.complementarity, a.violation,
                              "active_set", self.backend, nlp_status=res.status)
        z = res.x[:n_z]
        w = self.canonical.w_of_z(z)
        a = m.assess(w, p_val)
        return MPCCResult(w, a.objective, "solved", True, res.iterations,
                          time.perf_counter() - t0, a.complementarity, a.violation,
                          "active_set", self.backend, polished=True, x=res.x, lam_x=res.lam_x,
                          lam_g=res.lam_g, z=z, nlp_status=res.status,
                          solution=Solution(res.x, res.lam_x, res.lam_g).truncate(m.n_w, m.n_g),
                          g_fixed=res.g_fixed)

    # --- MPC: shifted warm starts --------------------------------------------------------------
    def shift(self, result: MPCCResult,
              fill: Callable[[np.ndarray], np.ndarray | None] | None = None) -> MPCCResult:
        """`result` moved one stage forward with the MPCC's stage map (`MPCC.stages`), as the
        next control step's warm start: every vector of the result (w, z, the NLP's x and its
        multipliers lam_x / lam_g, the mapped-back `solution`, the branch `g_fixed`) gets the
        values of stage t+1 at stage t, matched by position within the stage, the last stage
        repeated, global entries unchanged (`bilevel.stages.StageMap.shift`).

        `fill(w)` may then overwrite the last stage of the MPCC variables w (in place, or by
        returning a new w); those values are copied into z and x, whose own appended entries of
        the last stage (lifted variables, slacks) stay repeated. The answer has status
        "shifted"; pass it as `warm` (or its `w` as w0) to the next solve. Raises
        DeclarationError when nothing is staged or the stages differ in size.
        """
        t0 = time.perf_counter()
        m, cm = self.mpcc, self.canonical
        w = m.stages.shift(np.asarray(result.w, dtype=float), fill=fill)

        def with_w(vec: np.ndarray | None, stages) -> np.ndarray | None:
            if vec is None:
                return None
            out = stages.shift(np.asarray(vec, dtype=float))
            out[: m.n_w] = w
            return out

        def dual(vec: np.ndarray | None, stages, over: str) -> np.ndarray | None:
            return None if vec is None else stages.shift(np.asarray(vec, dtype=float), over)

        z = with_w(result.z, cm.stages)
        x = lam_x = lam_g = None
        nlp = self._nlp_of(result)
        if nlp is not None:
            x = with_w(result.x, nlp.stages)
            lam_x = dual(result.lam_x, nlp.stages, "variables")
            lam_g = dual(result.lam_g, nlp.stages, "rows")
        solution = None
        if result.solution is not None:
            sol = result.solution
            solution = Solution(w.copy(), dual(sol.lam_x, m.stages, "variables"),
                                dual(sol.lam_g, m.stages, "rows"))
        g_fixed = None if result.g_fixed is None else cm.stages.shift(
            np.asarray(result.g_fixed, dtype=bool), "pairs")
        return MPCCResult(w, np.nan, "shifted", False, 0, time.perf_counter() - t0, np.nan,
                          np.nan, result.strategy, result.nlp, polished=result.polished, x=x,
                          lam_x=lam_x, lam_g=lam_g, z=z, nlp_status="shifted",
                          solution=solution, g_fixed=g_fixed)

    def _nlp_of(self, result: MPCCResult) -> RelaxedNLP | None:
        """The NLP whose point `result.x` is (the branch NLP for active-set answers, else the
        strategy's), or None when x is missing or fits neither."""
        if result.x is None:
            return None
        nlp = self.relaxed
        if result.strategy == "active_set" and self._active_set is not None:
            nlp = self._active_set.nlp
        elif result.strategy == "realtime":
            nlp = self._exact_branch_solver().nlp
        n_x = int(nlp.x.numel())
        ok = np.asarray(result.x).size == n_x and (
            result.lam_g is None or np.asarray(result.lam_g).size == int(nlp.g.numel()))
        return nlp if ok else None

    def _polish(self, z: np.ndarray, p_val: np.ndarray) -> tuple[Any, int]:
        """The branch of the homotopy's answer z (`ActiveSetSolver`); used if feasible and not
        worse than z (or z is infeasible)."""
        m, cm = self.mpcc, self.canonical
        n_z = self.relaxed.n_z
        w_old = cm.w_of_z(z)
        old_ok, f_old = self._accepts(w_old, p_val)
        asv = self._branch_solver()
        res = asv.solve(p_val, self._branch_point(z, p_val),
                        lambda x: self._accepts(self.w_of_x(x[:n_z]), p_val),
                        self.active_set_options)
        if not res.success:
            return None, res.iterations
        if m.constraint_violation(cm.w_of_z(res.x[:n_z]), p_val) > self.feas_tol:
            return None, res.iterations
        if res.objective <= f_old + 1e-6 * max(1.0, abs(f_old)) or not old_ok:
            return res, res.iterations
        return None, res.iterations

    def _exact_branch_solver(self) -> ActiveSetSolver:
        """The unrelaxed branch NLP (side slacks added where needed): the active-set solver's
        with active_set_nlp="exact", else one without an nlpsol (the real-time iterations use
        only its NLP and branch bookkeeping)."""
        if self.active_set_nlp == "exact":
            return self._branch_solver()
        if self._exact_branch is None:
            cm_b = add_side_slacks(self.canonical)
            self._exact_branch = ActiveSetSolver(cm_b, branch_nlp(cm_b), None, 0.0)
        return self._exact_branch

    def solve_realtime(self, p: np.ndarray | None = None, w0: np.ndarray | None = None, *,
                       warm: MPCCResult | None = None, g_fixed: np.ndarray | None = None,
                       options: RealTimeOptions | None = None,
                       deadline: float | None = None) -> MPCCResult:
        """A real-time call (MPC mode): a few Gauss-Newton SQP iterations on one branch.

        The start is w0 (e.g. a shifted or rolled-out previous plan), else `warm.w`; the
        branch is `g_fixed`, else `warm.g_fixed`, else the start's (per pair the smaller side
        fixed at 0, ties fixing H). The answer satisfies complementarity exactly; it is
        `success` when the iterations converged (`RealTimeOptions.tol`) and it passes the
        solved test of `feas_tol` / `residual_tol`. `stats` holds the residuals, iterations
        and the time split (function evaluations / QP / rest). See `bilevel.realtime`.
        """
        t0 = time.perf_counter()
        m = self.mpcc
        opts = options or RealTimeOptions()
        p_val = self._parameters(None if p is None else finite_vector(
            p, m.n_p, f"{m.name}: parameter values p"))
        if w0 is None and warm is not None:
            w0 = warm.w
        w0 = None if w0 is None else finite_vector(w0, m.n_w, f"{m.name}: start w0")
        asv = self._exact_branch_solver()
        if self._realtime is None:
            self._realtime = RealTimeSolver(asv.nlp, name=casadi_name(m.name, "rti"),
                                            **self._build_args)
        z0 = self.initial_point(w0, p_val)[: self.relaxed.n_z]
        x0 = asv.nlp.x0(np.concatenate([z0, np.array(asv.cm.side_values(z0, p_val)).ravel()])
                        if asv.cm is not self.canonical else z0)
        if g_fixed is None and warm is not None and warm.g_fixed is not None:
            g_fixed = warm.g_fixed
        if g_fixed is None:
            G, H = asv.sides(x0)
            g_fixed = G <= H
        g_fixed = _branch_vector(g_fixed, self.canonical.n_comp, m.name)
        pn = np.append(p_val, 0.0)
        rt = self._realtime.solve(pn, x0, *asv.bounds(g_fixed), opts, deadline=deadline)
        runs = [rt]
        for _ in range(int(opts.rebranch_rounds)):
            if not rt.converged or (deadline is not None and time.perf_counter() > deadline):
                break
            flipped = asv.rebranch(rt.x, rt.lam_x, g_fixed, self.active_set_options)
            if flipped is None:
                break
            cand = self._realtime.solve(pn, rt.x, *asv.bounds(flipped), opts, deadline=deadline)
            runs.append(cand)
            if not (cand.converged and cand.objective < rt.objective - 1e-9 * max(
                    1.0, abs(rt.objective))):
                break
            rt, g_fixed = cand, flipped
        n_z = self.relaxed.n_z
        z = rt.x[:n_z].copy()
        w = np.array(self.canonical.w_of_z(z), dtype=float)
        a = m.assess(w, p_val)  # judged on the MPCC itself, as the other solves are
        comp, violation = a.complementarity, a.violation
        ok = (rt.converged and violation <= self.feas_tol and comp <= self.residual_tol
              and np.isfinite(a.objective))
        stats = rt.stats()
        for key in ("eval_s", "qp_s", "qp_iterations", "backtracks", "iterations"):
            stats[key] = sum(getattr(r, key) for r in runs)
        stats["rebranch_rounds"] = len(runs) - 1
        iterations = stats["iterations"]
        stats["total_s"] = time.perf_counter() - t0
        stats["overhead_s"] = max(0.0, stats["total_s"] - stats["eval_s"] - stats["qp_s"])
        return MPCCResult(
            w, a.objective, "solved" if ok else "not_converged", bool(ok), iterations,
            stats["total_s"], comp, violation, "realtime", opts.qp_solver,
            polished=True, x=rt.x, lam_x=rt.lam_x, lam_g=rt.lam_g, z=z, nlp_status=rt.status,
            solution=Solution(rt.x, rt.lam_x, rt.lam_g).truncate(m.n_w, m.n_g),
            g_fixed=g_fixed, stats=stats)

    # --- solve ------------------------------------------------------------------------------
    def _parameters(self, p: np.ndarray | None) -> np.ndarray:
        m = self.mpcc
        p_val = m.p0 if p is None else np.asarray(p, dtype=float).ravel()
        if p_val.size != m.n_p:
            raise ValueError(f"{m.name}: expected {m.n_p} parameter values, got {p_val.size}")
        return p_val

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
        time_limit: float | None = None,
        deadline: float | None = None,
        portfolio: Sequence[str] = (),
    ) -> MPCCResult:
        """Walk the homotopy; with `multistart` > 0 also try that many seeded random starts.

        `warm` reuses a previous result's NLP point and multipliers; a result without a point of
        this NLP (a global strategy's incumbent, another strategy's answer) starts from its w.

        `portfolio` names further strategies (e.g. `("fischer_burmeister", "penalty")`) that are
        each run once from the same start after this solver's own runs; their solvers are built
        on first use and kept. The best result over everything tried wins (same order as below).

        Multistart (IPOPT): start 1 is w0 again with the other warm profile ("warm_all" when the
        solver's profile is "warm", else "warm"), start 2 is w0 with the "default" profile (for
        other backends these two are random starts too); every further start is
        w0 + s * N(0, 1) per entry with s = max(1, |w0_j|), projected onto the bounds (uniform in
        [lbw, ubw] where both bounds are finite and the box is narrower than 2 s), walked with
        the solver's profile. The best result wins: solved before unsolved, then the lower
        objective. `time_limit` (seconds from now) or `deadline` (a `time.perf_counter()`
        value; the earlier counts) stops further homotopy steps and further starts once
        exceeded (the polish of the current start still runs).
        """
        t_start = time.perf_counter()
        m = self.mpcc
        p = m.p0 if p is None else finite_vector(p, m.n_p, f"{m.name}: parameter values p")
        w0 = None if w0 is None else finite_vector(w0, m.n_w, f"{m.name}: start w0")
        n_x, n_g = int(self.relaxed.x.numel()), int(self.relaxed.g.numel())
        if lam_x0 is not None:
            lam_x0 = finite_vector(lam_x0, n_x, f"{m.name}: lam_x0")
        if lam_g0 is not None:
            lam_g0 = finite_vector(lam_g0, n_g, f"{m.name}: lam_g0")
        if time_limit is not None and not (float(time_limit) > 0 and np.isfinite(time_limit)):
            raise DeclarationError(f"{m.name}: time_limit must be a positive number of seconds, "
                                   f"got {time_limit!r}")
        _count(multistart, f"{m.name}: multistart")
        if time_limit is not None:
            limit = t_start + float(time_limit)
            deadline = limit if deadline is None else min(deadline, limit)
        if warm is not None and self._nlp_of(warm) is not self.relaxed:
            # a result without a point of this NLP (a global strategy's, a branch solve's, a
            # real-time call's): start from its w unless w0 is given
            if w0 is None:
                w0 = finite_vector(warm.w, m.n_w, f"{m.name}: warm.w")
            warm = None
        best = self._solve_once(p, w0, warm, lam_x0, lam_g0, deadline)
        if multistart:
            rng = np.random.default_rng(seed)
            base = m.w0 if w0 is None else np.asarray(w0, dtype=float).ravel()
            alternates = []
            if self.ipopt_profile != "default":
                other = "warm_all" if self.ipopt_profile == "warm" else "warm"
                alternates = [other, "default"]
            for k in range(int(multistart)):
                if deadline is not None and time.perf_counter() > deadline:
                    break
                if k < len(alternates):
                    start, profile = base, alternates[k]
                else:
                    start, profile = _random_start(base, m.lbw, m.ubw, rng), None
                cand = self._solve_once(p, start, None, None, None, deadline, profile)
                if _better(cand, best):
                    best = cand
        for name in portfolio:
            if deadline is not None and time.perf_counter() > deadline:
                break
            cand = self._portfolio_solver(name)._solve_once(p, w0, None, None, None, deadline)
            if _better(cand, best):
                best = cand
        best.wall_time_s = time.perf_counter() - t_start
        return best

    def _portfolio_solver(self, name: str) -> MPCCSolver:
        """A solver for another strategy on the same MPCC and backend, built once."""
        if name not in self._portfolio:
            self._portfolio[name] = MPCCSolver(
                self.mpcc, name, self.backend, None, self._nlp_options, self.feas_tol,
                ipopt_profile=self.ipopt_profile, side_slacks=self.side_slacks,
                residual_tol=self.residual_tol, stop_rule=self.stop_rule,
                active_set=self.active_set_options, active_set_nlp=self.active_set_nlp,
                **self._build_args,
            )  # fmt: skip
        return self._portfolio[name]

    def _solve_once(self, p, w0, warm, lam_x0, lam_g0, deadline=None, profile=None) -> MPCCResult:
        t_start = time.perf_counter()
        m, nlp = self.mpcc, self.relaxed
        p_val = self._parameters(p)
        warm_started = warm is not None and warm.x is not None
        if warm_started:
            x = warm.x.copy()
            lam_x = None if warm.lam_x is None else warm.lam_x.copy()
            lam_g = None if warm.lam_g is None else warm.lam_g.copy()
        else:
            x = self.initial_point(w0, p_val)
            lam_x, lam_g = lam_x0, lam_g0
        # a warm start from a previous result already has multipliers: use the warm solver
        offset = 1 if warm_started and lam_g is not None else 0
        comp_tol = self.strategy.options.comp_tol
        seen: dict[bytes, Any] = {}  # assessments of the stop rule, reused for the result

        def assess(w: np.ndarray):
            key = w.tobytes()
            if key not in seen:
                seen.clear()
                seen[key] = m.assess(w, p_val)
            return seen[key]

        if self.stop_rule == "converged":
            def stop(x, ok, res):
                return ok and res <= comp_tol
        else:
            def stop(x, ok, res):
                a = assess(self.w_of_x(x))
                return bool(a.violation <= self.feas_tol and a.complementarity
                            <= self.residual_tol and np.isfinite(a.objective))
        run = walk(nlp, lambda k: self._step_solver(k + offset, profile), p_val, x,
                   self.strategy.schedule(),
                   residual=lambda x: self._canonical_residual(x[: nlp.n_z], p_val),
                   stop=stop, lam_x0=lam_x, lam_g0=lam_g, deadline=deadline)
        x, lam_x, lam_g = run.x, run.lam_x, run.lam_g
        iterations = run.iterations
        history: list[HomotopyStep] = run.history
        z = x[: nlp.n_z]
        dual = self.chain.invert(Solution(x, lam_x, lam_g))
        polished = False
        opts = self.strategy.options
        if opts.polish and self.canonical.n_comp and self._canonical_residual(z, p_val) > 0:
            pol, pol_it = self._polish(z, p_val)
            iterations += pol_it
            if pol is not None:
                z, polished = pol.x[: nlp.n_z], True
                # the branch NLP keeps the MPCC's variables and rows as a prefix, too
                dual = Solution(pol.x, pol.lam_x, pol.lam_g).truncate(m.n_w, m.n_g)
        w = self.canonical.w_of_z(z)
        a = assess(w)
        comp, viol, f_val = a.complementarity, a.violation, a.objective
        success = comp <= self.residual_tol and viol <= self.feas_tol and np.isfinite(f_val)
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
            nlp_status=run.nlp_status,
            solution=dual,
        )


def _count(value: object, what: str) -> None:
    """An integer >= 0 (not a bool), else DeclarationError naming `what` and the value."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise DeclarationError(f"{what} must be a non-negative integer, got {value!r}")


def _branch_vector(g_fixed: object, n: int, name: str) -> np.ndarray:
    """A branch (per pair: True where G is fixed at 0) as a fresh bool vector, or a clear
    error: booleans or 0/1 integers only, one per pair."""
    arr = np.asarray(g_fixed)
    if arr.dtype != bool:
        if not (np.issubdtype(arr.dtype, np.integer) and np.all((arr == 0) | (arr == 1))):
            raise DeclarationError(f"{name}: g_fixed must be booleans (or 0/1) per pair, got "
                                   f"dtype {arr.dtype}")
    arr = arr.astype(bool).ravel().copy()
    if arr.size != n:
        raise DeclarationError(f"{name}: g_fixed must have {n} entries (one per pair), got "
                               f"{arr.size}")
    return arr


def _random_start(
    base: np.ndarray, lb: np.ndarray, ub: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """A random start around `base` (see `MPCCSolver.solve`), inside the bounds."""
    scale = np.maximum(1.0, np.abs(base))
    start = base + scale * rng.standard_normal(base.size)
    box = np.isfinite(lb) & np.isfinite(ub) & (ub - lb < 2 * scale)
    if box.any():
        start[box] = rng.uniform(lb[box], ub[box])
    return np.clip(start, lb, ub)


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
    """One-shot convenience: build an MPCCSolver (a `MixedIntegerSolver` for the global
    strategies) and solve once (kwargs split by name)."""
    if strategy in GLOBAL_STRATEGIES:
        from .mixed_integer_solver import MixedIntegerSolver

        keys = {"strategy_options", "feas_tol", "residual_tol"}
        solver = MixedIntegerSolver(mpcc, strategy, **{k: v for k, v in kwargs.items()
                                                       if k in keys})
        return solver.solve(**{k: v for k, v in kwargs.items() if k not in keys})
    build_keys = {"strategy_options", "nlp_options", "feas_tol", "ipopt_profile",
                  "polish_rounds", "compile_kernels", "kernel_cache", "side_slacks",
                  "residual_tol", "stop_rule", "active_set", "active_set_nlp"}
    build = {k: v for k, v in kwargs.items() if k in build_keys}
    run = {k: v for k, v in kwargs.items() if k not in build_keys}
    return MPCCSolver(mpcc, strategy, nlp, **build).solve(**run)
