"""Solve a BilevelProblem through its KKT-reformulated MPCC, with certificates.

`BilevelSolver` builds the MPCC and the MPCC solver once; `solve(parameter_values, ...)` can be
called again and again with new parameters and warm starts (the MPC use case), and every result
carries a certificate that re-solves each lower level independently (`bilevel.verify`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .errors import OptionError
from .mixed_integer_solver import MixedIntegerSolver
from .mpcc_solver import MPCCResult, MPCCSolver
from .problem import BilevelProblem, LowerLevelHandle
from .realtime import RealTimeOptions
from .reformulations import GLOBAL_STRATEGIES
from .stationarity import StationarityChecker
from .symbols import finite_vector
from .verify import Certificate, certify_lower_level


@dataclass
class BilevelResult:
    """A solved bilevel problem: values of any expression, lower-level parts, certificate."""

    problem: BilevelProblem
    mpcc_result: MPCCResult
    parameter_values: np.ndarray
    certificate: Certificate | None
    _value_fun: Any = None

    @property
    def w(self) -> np.ndarray:
        return self.mpcc_result.w

    @property
    def success(self) -> bool:
        return self.mpcc_result.success

    @property
    def status(self) -> str:
        return self.mpcc_result.status

    @property
    def objective(self) -> float:
        return self.mpcc_result.objective

    def value(self, expr: ca.SX | float) -> np.ndarray | float:
        """Evaluate an expression of upper-level variables, parameters and lower-level symbols."""
        prob = self.problem
        fun = ca.Function("value", [prob.decision_vector(), prob.p], [ca.SX(expr)])
        out = np.array(fun(self.w, self.parameter_values), dtype=float)
        return float(out[0, 0]) if out.size == 1 else out.ravel()

    def lower_level(self, handle: LowerLevelHandle) -> dict[str, np.ndarray]:
        """y, lam, nu and the parameters of one lower-level instance."""
        return {
            "y": np.atleast_1d(self.value(handle.y)) if handle.y.numel() else np.zeros(0),
            "lam": np.atleast_1d(self.value(handle.lam)) if handle.lam.numel() else np.zeros(0),
            "nu": np.atleast_1d(self.value(handle.nu)) if handle.nu.numel() else np.zeros(0),
            "p": np.atleast_1d(self.value(handle.parameters))
            if handle.parameters.numel()
            else np.zeros(0),
        }


class BilevelSolver:
    """Build once, solve many: KKT reformulation + MPCC strategy + NLP backend.

    Args mirror `MPCCSolver` (further keyword options, e.g. ``side_slacks=True`` or
    ``active_set=...``, go to its constructor); `certify=True` re-solves every lower level
    after each solve. A global strategy ("global", "big_m", "sos1") builds a
    `MixedIntegerSolver` instead (`nlp` is then unused; it takes `feas_tol` / `residual_tol`),
    and its results' certificates carry `optimality`.
    """

    def __init__(
        self,
        problem: BilevelProblem,
        strategy: str = "scholtes",
        nlp: str = "ipopt",
        strategy_options: Any = None,
        nlp_options: dict[str, Any] | None = None,
        certify: bool = True,
        **solver_options: Any,
    ) -> None:
        t0 = time.perf_counter()
        self.problem = problem
        self.mpcc = problem.to_mpcc()
        self.mpcc_solver: MPCCSolver | MixedIntegerSolver
        if strategy in GLOBAL_STRATEGIES:
            unknown = sorted(set(solver_options) - {"feas_tol", "residual_tol"})
            if nlp_options or unknown:
                raise OptionError(
                    f"{problem.name}: option(s) {unknown or ['nlp_options']} do not apply to the "
                    f"mixed-integer strategy {strategy!r} (it takes strategy_options, feas_tol, "
                    "residual_tol)")
            self.mpcc_solver = MixedIntegerSolver(self.mpcc, strategy, strategy_options,
                                                  **solver_options)
        else:
            self.mpcc_solver = MPCCSolver(self.mpcc, strategy, nlp, strategy_options,
                                          nlp_options, **solver_options)
        self.certify = certify
        self._stationarity: StationarityChecker | None = None
        self._ll_args = lower_level_arguments(problem)
        self.build_time_s = time.perf_counter() - t0

    def solve(
        self,
        parameter_values: object = None,
        w0: np.ndarray | dict | None = None,
        *,
        warm: BilevelResult | None = None,
        **kwargs: Any,
    ) -> BilevelResult:
        """Solve at `parameter_values` (default: declared values) from `w0` or a warm result."""
        p, w0 = self._inputs(parameter_values, w0)
        res = self.mpcc_solver.solve(
            p, w0, warm=None if warm is None else warm.mpcc_result, **kwargs
        )
        return self._result(res, p)

    def solve_realtime(
        self,
        parameter_values: object = None,
        w0: np.ndarray | dict | None = None,
        *,
        warm: BilevelResult | None = None,
        options: RealTimeOptions | None = None,
        deadline: float | None = None,
    ) -> BilevelResult:
        """A real-time call (MPC mode, `MPCCSolver.solve_realtime`): a few Gauss-Newton SQP
        iterations on one branch, from `w0` or `warm` (typically `shift` of the previous
        answer: its plan and its branch), at `parameter_values`."""
        self._local_only("solve_realtime")
        p, w0 = self._inputs(parameter_values, w0)
        res = self.mpcc_solver.solve_realtime(
            p, w0, warm=None if warm is None else warm.mpcc_result, options=options,
            deadline=deadline)
        return self._result(res, p)

    def _local_only(self, what: str) -> None:
        if not isinstance(self.mpcc_solver, MPCCSolver):
            raise OptionError(f"{self.problem.name}: {what} needs a local strategy (one of "
                              f"LOCAL_STRATEGIES); this solver uses a global one")

    def _inputs(self, parameter_values: object, w0: np.ndarray | dict | None
                ) -> tuple[np.ndarray, np.ndarray | None]:
        """Checked parameter values (default: the declared ones) and start (a dict of
        `initial_guess` entries allowed)."""
        prob = self.problem
        p = prob.p0 if parameter_values is None else finite_vector(
            parameter_values, int(prob.p.numel()), f"{prob.name}: parameter_values")
        if isinstance(w0, dict):
            w0 = prob.initial_guess(w0)
        if w0 is not None:
            w0 = finite_vector(w0, self.mpcc.n_w, f"{prob.name}: w0")
        return np.asarray(p, dtype=float).ravel(), w0

    def _result(self, res: MPCCResult, p: np.ndarray) -> BilevelResult:
        cert = self.certificate(res.w, p, res) if self.certify else None
        return BilevelResult(self.problem, res, p, cert)

    def shift(self, result: BilevelResult,
              fill: Callable[[np.ndarray], np.ndarray | None] | None = None) -> BilevelResult:
        """`result` moved one stage forward as the next control step's warm start, with the
        stages declared by `BilevelProblem.stage` (see `MPCCSolver.shift`): each declared symbol
        of stage t takes the value of its counterpart (same position) of stage t+1, the last
        stage keeps its values, global ones are unchanged; multipliers and the branch move the
        same way. `fill(w)` may overwrite the last stage of the decision vector w (write it by
        expression, ``w[problem.index_of(x_last)] = ...``; in place or returning a new w).

        Read the warm start by expression (`value`); pass it as ``warm=`` (or its ``w`` as
        ``w0``) to the next solve. It carries no certificate.
        """
        self._local_only("shift")
        res = self.mpcc_solver.shift(result.mpcc_result, fill)
        return BilevelResult(self.problem, res, result.parameter_values, None)

    def certificate(self, w: np.ndarray, p: np.ndarray, res: MPCCResult) -> Certificate:
        cert = Certificate(res.complementarity_residual, res.constraint_violation,
                           optimality=res.optimality)
        if res.z is not None:
            if self._stationarity is None:
                self._stationarity = StationarityChecker(self.mpcc_solver.canonical)
            cert.stationarity = self._stationarity.classify(res.z, p).kind
        return certify_point(self.problem, w, p, res, cert, self._ll_args)


def lower_level_arguments(problem: BilevelProblem) -> ca.Function:
    """(w, p) -> per lower-level instance [y; q; lam; nu] (for the certificates)."""
    handles = problem.lower_levels
    return ca.Function(
        "ll_args",
        [problem.decision_vector(), problem.p],
        [ca.vertcat(h.y, h.parameters, h.lam, h.nu) for h in handles]
        if handles
        else [ca.SX(0, 1)],
    )


def certify_point(problem: BilevelProblem, w: np.ndarray, p: np.ndarray, res: MPCCResult,
                  cert: Certificate | None = None, ll_args: ca.Function | None = None
                  ) -> Certificate:
    """The certificate of a point w of `problem` at parameters p: the MPCC residuals of `res`
    and every lower level re-solved independently at its parameters (`certify_lower_level`)."""
    if cert is None:
        cert = Certificate(res.complementarity_residual, res.constraint_violation,
                           optimality=res.optimality)
    handles = problem.lower_levels
    if not handles:
        return cert
    args = (ll_args if ll_args is not None else lower_level_arguments(problem))(w, p)
    args = [args] if len(handles) == 1 else args
    for h, a in zip(handles, args, strict=True):
        a = np.array(a).ravel()
        ll = h.lower_level
        n_y, n_p = ll.n_y, ll.n_p
        cert.lower_levels.append(
            certify_lower_level(
                ll, a[:n_y], a[n_y : n_y + n_p], name=h.name, multipliers=a[n_y + n_p :]
            )
        )
    return cert

def solve(
    problem: BilevelProblem,
    strategy: str = "scholtes",
    nlp: str = "ipopt",
    *,
    strategy_options: Any = None,
    nlp_options: dict[str, Any] | None = None,
    parameter_values: object = None,
    warm_start: np.ndarray | dict | None = None,
    certify: bool = True,
    **kwargs: Any,
) -> BilevelResult:
    """One-shot: build a BilevelSolver and solve once."""
    solver = BilevelSolver(problem, strategy, nlp, strategy_options, nlp_options, certify)
    return solver.solve(parameter_values, warm_start, **kwargs)
