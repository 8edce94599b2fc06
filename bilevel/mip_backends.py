"""Mixed-integer backends: one solver-agnostic model, solved by HiGHS (highspy) or SCIP
(pyscipopt).

    min 0.5 x'Qx + c'x + c0  s.t.  row_lb <= A x <= row_ub,  lb <= x <= ub,
        x_j integer where `integer[j]`,  x_j = 0 or x_k = 0 for every (j, k) in `sos1`

HiGHS solves LPs, convex QPs and MILPs (no SOS1, no MIQP); SCIP solves all of them, a convex
quadratic objective through an epigraph variable. Both run single-threaded with a fixed seed
by default, so repeated solves give the same answer. `HighsLP` keeps one LP for many solves with
changed costs and row bounds (the bound tightening).
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .errors import OptionError

#: Backends a mixed-integer strategy can be told to use ("auto": by problem class).
MIP_BACKENDS = ("auto", "highs", "scip")

_INSTALL = "install them with: pip install 'sicnav-bilevel[mip]'"


@dataclass
class MIPModel:
    """The model above; `names` label the columns (messages, SCIP variable names)."""

    c: np.ndarray
    A: sp.csr_matrix
    row_lb: np.ndarray
    row_ub: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    integer: np.ndarray  # bool per column
    c0: float = 0.0
    Q: np.ndarray | None = None  # dense symmetric PSD matrix, or None for a linear objective
    sos1: list[tuple[int, int]] = field(default_factory=list)
    names: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(self.c.size)

    def objective(self, x: np.ndarray) -> float:
        quad = 0.0 if self.Q is None else 0.5 * float(x @ self.Q @ x)
        return quad + float(self.c @ x) + self.c0

    def violation(self, x: np.ndarray) -> float:
        """Largest violation of the rows, bounds, integrality and SOS1 conditions at x."""
        ax = self.A @ x
        parts = [self.row_lb - ax, ax - self.row_ub, self.lb - x, x - self.ub,
                 np.abs(x - np.round(x))[self.integer]]
        parts += [np.array([min(abs(x[j]), abs(x[k]))]) for j, k in self.sos1]
        return float(max((np.max(q, initial=0.0) for q in parts), default=0.0))


@dataclass
class MIPOutcome:
    """What a backend returns: status is "optimal", "time_limit", "infeasible", "unbounded",
    "infeasible_or_unbounded" or "limit" (another limit or an error; `message` says which)."""

    status: str
    x: np.ndarray | None
    objective: float
    bound: float
    nodes: int
    time_s: float
    solver: str
    start: str = "none"  # "accepted", "rejected" or "none"
    message: str = ""


def quiet_highs():
    """A `highspy.Highs` with output off. HiGHS prints its banner on stdout when the first
    instance of a process is created, so that one is created with stdout silenced."""
    try:
        import highspy
    except ImportError as exc:  # pragma: no cover - the [mip] extra is part of [dev]
        raise OptionError(f"the HiGHS backend needs highspy; {_INSTALL}") from exc
    global _BANNER_SHOWN
    if _BANNER_SHOWN:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        _BANNER_SHOWN = True
    h.setOptionValue("output_flag", False)
    return h


_BANNER_SHOWN = False


def _finite_or_inf(a: np.ndarray, inf: float) -> np.ndarray:
    out = np.asarray(a, dtype=float).copy()
    out[out >= 1e20] = inf
    out[out <= -1e20] = -inf
    return out


class HighsLP:
    """One HiGHS model kept for many solves (costs and row bounds changed in between)."""

    def __init__(self, model: MIPModel, *, seed: int = 0, threads: int = 1,
                 time_limit: float | None = None, mip_gap: float = 0.0,
                 integer: bool = False) -> None:
        import highspy

        self._hs = highspy
        h = quiet_highs()
        inf = highspy.kHighsInf
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = model.n, int(model.A.shape[0])
        lp.col_cost_ = np.asarray(model.c, dtype=float)
        lp.offset_ = float(model.c0)
        lp.col_lower_ = _finite_or_inf(model.lb, inf)
        lp.col_upper_ = _finite_or_inf(model.ub, inf)
        lp.row_lower_ = _finite_or_inf(model.row_lb, inf)
        lp.row_upper_ = _finite_or_inf(model.row_ub, inf)
        A = sp.csc_matrix(model.A)
        A.sort_indices()
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = A.indptr.astype(np.int32)
        lp.a_matrix_.index_ = A.indices.astype(np.int32)
        lp.a_matrix_.value_ = A.data.astype(float)
        self.is_mip = bool(integer and np.any(model.integer))
        if self.is_mip:
            lp.integrality_ = [highspy.HighsVarType.kInteger if b else
                               highspy.HighsVarType.kContinuous for b in model.integer]
        hm = highspy.HighsModel()
        hm.lp_ = lp
        if model.Q is not None and np.any(model.Q):
            lower = sp.csc_matrix(np.tril(model.Q))
            lower.sort_indices()
            hm.hessian_.dim_ = model.n
            hm.hessian_.format_ = highspy.HessianFormat.kTriangular
            hm.hessian_.start_ = lower.indptr.astype(np.int32)
            hm.hessian_.index_ = lower.indices.astype(np.int32)
            hm.hessian_.value_ = lower.data.astype(float)
        h.passModel(hm)
        for key, value in (("random_seed", int(seed)), ("threads", int(threads)),
                           ("mip_rel_gap", float(mip_gap)), ("mip_abs_gap", 0.0)):
            h.setOptionValue(key, value)
        if time_limit is not None:
            h.setOptionValue("time_limit", float(max(time_limit, 1e-3)))
        self.h = h
        self.model = model

    def set_cost(self, c: np.ndarray) -> None:
        idx = np.arange(self.model.n, dtype=np.int32)
        self.h.changeColsCost(self.model.n, idx, np.asarray(c, dtype=float))

    def set_row_bounds(self, i: int, lo: float, hi: float) -> None:
        inf = self._hs.kHighsInf
        lo = -inf if lo <= -1e20 else lo
        hi = inf if hi >= 1e20 else hi
        self.h.changeRowBounds(int(i), float(lo), float(hi))

    def set_start(self, x: np.ndarray) -> bool:
        sol = self._hs.HighsSolution()
        sol.col_value = [float(v) for v in x]
        sol.value_valid = True
        return self.h.setSolution(sol) == self._hs.HighsStatus.kOk

    def run(self) -> MIPOutcome:
        """Solve; x is the primal point when one exists (optimal or an incumbent)."""
        t0 = time.perf_counter()
        self.h.run()
        dt = time.perf_counter() - t0
        hs, h = self._hs, self.h
        ms = h.getModelStatus()
        status = {
            hs.HighsModelStatus.kOptimal: "optimal",
            hs.HighsModelStatus.kTimeLimit: "time_limit",
            hs.HighsModelStatus.kInfeasible: "infeasible",
            hs.HighsModelStatus.kUnbounded: "unbounded",
            hs.HighsModelStatus.kUnboundedOrInfeasible: "infeasible_or_unbounded",
        }.get(ms, "limit")
        info = h.getInfo()
        has_x = info.primal_solution_status == hs.SolutionStatus.kSolutionStatusFeasible
        x = np.array(h.getSolution().col_value, dtype=float) if has_x else None
        objective = float(info.objective_function_value) if has_x else np.inf
        if self.is_mip:
            bound = float(info.mip_dual_bound)
            bound = -np.inf if bound <= -1e20 else bound
            nodes = int(info.mip_node_count)
        else:
            bound = objective if status == "optimal" else -np.inf
            nodes = 0
        return MIPOutcome(status, x, objective, bound, nodes, dt, "highs",
                          message=h.modelStatusToString(ms))


def _solve_highs(model: MIPModel, start: np.ndarray | None, **opts) -> MIPOutcome:
    if model.sos1:
        raise OptionError("HiGHS has no SOS1 constraints: use backend 'scip' (or 'auto')")
    if model.Q is not None and np.any(model.Q) and np.any(model.integer):
        raise OptionError("HiGHS solves no mixed-integer QPs: use backend 'scip' (or 'auto')")
    lp = HighsLP(model, integer=True, **opts)
    accepted = "none"
    if start is not None:
        accepted = "accepted" if lp.set_start(start) else "rejected"
    out = lp.run()
    out.start = accepted
    return out


def _solve_scip(model: MIPModel, start: np.ndarray | None, *, seed: int = 0, threads: int = 1,
                time_limit: float | None = None, mip_gap: float = 0.0) -> MIPOutcome:
    try:
        import pyscipopt as ps
    except ImportError as exc:  # pragma: no cover - the [mip] extra is part of [dev]
        raise OptionError(f"the SCIP backend needs pyscipopt; {_INSTALL}") from exc
    m = ps.Model()
    m.hideOutput()
    m.setParam("randomization/randomseedshift", int(seed))
    m.setParam("limits/gap", float(mip_gap))
    m.setParam("limits/absgap", 0.0)
    m.setParam("parallel/maxnthreads", int(threads))
    if time_limit is not None:
        m.setParam("limits/time", float(max(time_limit, 1e-3)))
    names = model.names or [f"x{j}" for j in range(model.n)]
    xs = []
    for j in range(model.n):
        lo = None if not np.isfinite(model.lb[j]) else float(model.lb[j])
        hi = None if not np.isfinite(model.ub[j]) else float(model.ub[j])
        vtype = "I" if model.integer[j] else "C"
        if vtype == "I" and lo is not None and hi is not None and lo >= 0 and hi <= 1:
            vtype = "B"
        xs.append(m.addVar(name=f"c{j}_{names[j]}"[:60], vtype=vtype, lb=lo, ub=hi))
    A = sp.csr_matrix(model.A)
    for i in range(A.shape[0]):
        cols, vals = A.indices[A.indptr[i]:A.indptr[i + 1]], A.data[A.indptr[i]:A.indptr[i + 1]]
        expr = ps.quicksum(float(v) * xs[int(j)] for j, v in zip(cols, vals, strict=True))
        lo, hi = model.row_lb[i], model.row_ub[i]
        if np.isfinite(lo) and np.isfinite(hi) and lo == hi:
            m.addCons(expr == float(lo))
            continue
        if np.isfinite(lo):
            m.addCons(expr >= float(lo))
        if np.isfinite(hi):
            m.addCons(expr <= float(hi))
    obj = ps.quicksum(float(model.c[j]) * xs[j] for j in range(model.n) if model.c[j] != 0)
    epigraph = None
    if model.Q is not None and np.any(model.Q):
        # the epigraph row's tolerance is what the dual bound can be off by: keep it small
        m.setParam("numerics/feastol", 1e-9)
        epigraph = m.addVar(name="objective_quadratic_part", lb=None, ub=None)
        rows, cols = np.nonzero(np.triu(model.Q))
        quad = ps.quicksum((0.5 if r == c else 1.0) * float(model.Q[r, c]) * xs[r] * xs[c]
                           for r, c in zip(rows, cols, strict=True))
        m.addCons(quad <= epigraph)
        obj = obj + epigraph
    m.setObjective(obj + float(model.c0), "minimize")
    for j, k in model.sos1:
        m.addConsSOS1([xs[j], xs[k]])
    accepted = "none"
    if start is not None:
        sol = m.createSol()
        for j in range(model.n):
            m.setSolVal(sol, xs[j], float(start[j]))
        if epigraph is not None:
            m.setSolVal(sol, epigraph, 0.5 * float(start @ model.Q @ start))
        accepted = "accepted" if m.addSol(sol, free=True) else "rejected"
    t0 = time.perf_counter()
    m.optimize()
    dt = time.perf_counter() - t0
    st = m.getStatus()
    status = {"optimal": "optimal", "gaplimit": "optimal", "timelimit": "time_limit",
              "infeasible": "infeasible", "unbounded": "unbounded",
              "inforunbd": "infeasible_or_unbounded"}.get(st, "limit")
    x, objective = None, np.inf
    if m.getNSols() > 0:
        best = m.getBestSol()
        x = np.array([m.getSolVal(best, v) for v in xs], dtype=float)
        objective = float(m.getSolObjVal(best))
    bound = float(m.getDualbound()) if status != "infeasible" else np.inf
    bound = -np.inf if bound <= -1e20 else (np.inf if bound >= 1e20 else bound)
    return MIPOutcome(status, x, objective, bound, int(m.getNNodes()), dt, "scip", accepted, st)


def solve_mip(model: MIPModel, backend: str, *, start: np.ndarray | None = None,
              seed: int = 0, threads: int = 1, time_limit: float | None = None,
              mip_gap: float = 0.0) -> MIPOutcome:
    """Solve `model` with backend "highs" or "scip" (see the module docstring); `start` is a
    candidate incumbent (a full column vector), handed to the solver before it starts."""
    if backend not in ("highs", "scip"):
        raise OptionError(f"unknown MIP backend {backend!r}; available: ['highs', 'scip']")
    solve = _solve_highs if backend == "highs" else _solve_scip
    return solve(model, start, seed=seed, threads=threads, time_limit=time_limit,
                 mip_gap=mip_gap)
