"""Constraint-qualification and convexity checks for a lower level, with readable reports.

What each check means for the KKT reformulation (SICNav paper, section V):
- convexity in y: without it the KKT conditions are only necessary, so a KKT point need not be the
  lower level's argmin. Non-convexity refuses the declaration.
- Slater (refined: strict feasibility only for the non-affine inequalities): with convexity the KKT
  conditions are then necessary and sufficient, and global optima of the reformulation are global
  optima of the bilevel problem.
- strong convexity: the lower-level solution is unique, so "the" follower response is well defined.
- LICQ at a solution: the multipliers are unique; without it the multiplier set may be unbounded and
  a local optimum of the MPCC need not be a local optimum of the bilevel problem.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .errors import NonConvexError, QualificationWarning

if TYPE_CHECKING:
    from .lower_level import ConvexLowerLevel

EIG_TOL = 1e-9


def _default_parameter_samples(ll: ConvexLowerLevel, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.standard_normal((n, ll.n_p))


def _parameter_samples(ll: ConvexLowerLevel, samples: np.ndarray | None, seed: int) -> np.ndarray:
    if samples is None:
        return _default_parameter_samples(ll, 8, seed)
    arr = np.asarray(samples, dtype=float)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1) if ll.n_p else arr.reshape(-1, 0)
    if arr.shape[1] != ll.n_p:
        raise ValueError(
            f"{ll.name}: parameter samples must have {ll.n_p} columns, got shape {arr.shape}"
        )
    return arr


@dataclass
class ConvexityResult:
    """Outcome of the convexity check: `convex` is False only on evidence of non-convexity."""

    lower_level: str
    convex: bool
    method: dict[str, str] = field(default_factory=dict)  # expression name -> how it was checked
    violations: list[str] = field(default_factory=list)
    min_objective_eigenvalue: float = np.nan  # smallest Hessian eigenvalue of f seen (in y)

    def raise_error(self) -> None:
        raise NonConvexError(
            f"lower level '{self.lower_level}' is not convex in its variables: "
            + "; ".join(self.violations)
            + ". Its KKT conditions would be necessary but not sufficient, so the MPCC could "
            "return points that are not the lower level's argmin. Reformulate it, or pass "
            "allow_nonconvex=True to accept this."
        )


def _min_eig(mat: np.ndarray) -> float:
    if mat.size == 0:
        return np.inf
    sym = 0.5 * (mat + mat.T)
    return float(np.linalg.eigvalsh(sym).min())


def _hessian_check(
    expr: ca.SX, ll: ConvexLowerLevel, p_samples: np.ndarray, rng: np.random.Generator
) -> tuple[float, str, np.ndarray | None]:
    """Smallest eigenvalue of d2 expr / dy2 over samples; returns (min_eig, method, worst_p)."""
    hess = ca.hessian(expr, ll.y)[0]
    if hess.nnz() == 0:
        return 0.0, "affine", None
    quadratic = not ca.depends_on(hess, ll.y)
    if quadratic and not ca.depends_on(hess, ll.p):
        mat = np.array(ca.DM(ca.evalf(hess)))
        return _min_eig(mat), "quadratic (constant Hessian)", None
    fun = ca.Function("hessian_in_y", [ll.y, ll.p], [hess])
    worst, worst_p = np.inf, None
    n_y_samples = 1 if quadratic else 16
    for p_val in p_samples:
        for _ in range(n_y_samples):
            y_val = rng.standard_normal(ll.n_y) * 2.0
            mat = np.array(fun(y_val, p_val))
            if not np.all(np.isfinite(mat)):
                continue
            e = _min_eig(mat)
            if e < worst:
                worst, worst_p = e, p_val
    method = "quadratic (sampled in p)" if quadratic else "sampled Hessian in (y, p)"
    return worst, method, worst_p


def check_convexity(
    ll: ConvexLowerLevel, parameter_samples: np.ndarray | None = None, seed: int = 0
) -> ConvexityResult:
    """Check f and every row of g for convexity in y (structurally where possible)."""
    rng = np.random.default_rng(seed)
    p_samples = _parameter_samples(ll, parameter_samples, seed)
    result = ConvexityResult(lower_level=ll.name, convex=True)
    entries = [("objective", ll.f)] + [(ll.inequality_names[i], ll.g[i]) for i in range(ll.n_g)]
    for label, expr in entries:
        eig, method, p_at = _hessian_check(expr, ll, p_samples, rng)
        result.method[label] = method
        if label == "objective":
            result.min_objective_eigenvalue = eig
        scale = 1.0
        if eig < -EIG_TOL * scale:
            result.convex = False
            where = "" if p_at is None else f" at parameters {np.round(p_at, 6).tolist()}"
            result.violations.append(
                f"{label} has a Hessian eigenvalue {eig:.3g} < 0{where} ({method}): {expr}"
            )
    return result


@dataclass
class SlaterResult:
    """Refined Slater: some y strictly satisfies the non-affine inequalities, all others hold."""

    holds: bool
    margins: list[float]  # per parameter sample: -max_i g_i(y*) over non-affine rows (>0: strict)
    failed_samples: list[int]
    nonaffine: list[str]


@dataclass
class LICQResult:
    """LICQ at a point: active-constraint gradients linearly independent."""

    holds: bool
    active: list[str]
    rank: int
    dependent: list[list[str]]  # groups of constraints whose gradients are linearly dependent


@dataclass
class QualificationReport:
    """All checks for one lower level, printable."""

    lower_level: str
    convexity: ConvexityResult
    strongly_convex: bool
    min_objective_eigenvalue: float
    slater: SlaterResult | None
    licq: LICQResult | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.convexity.convex and not self.warnings

    def __str__(self) -> str:
        lines = [f"Qualification report for lower level '{self.lower_level}'"]
        conv = "convex" if self.convexity.convex else "NOT convex"
        lines.append(f"  convexity in y: {conv}")
        for name, method in self.convexity.method.items():
            lines.append(f"    {name}: {method}")
        for v in self.convexity.violations:
            lines.append(f"    violation: {v}")
        sc = "yes" if self.strongly_convex else "not shown"
        lines.append(
            f"  strong convexity (unique solution): {sc} "
            f"(smallest objective Hessian eigenvalue {self.min_objective_eigenvalue:.3g})"
        )
        if self.slater is not None:
            s = self.slater
            if not s.nonaffine:
                lines.append("  Slater: holds (all inequalities affine; feasibility suffices)")
            else:
                status = "holds" if s.holds else f"FAILS at samples {s.failed_samples}"
                lines.append(
                    f"  Slater (strict for {len(s.nonaffine)} non-affine rows): {status}; "
                    f"margins {np.round(s.margins, 6).tolist()}"
                )
        if self.licq is not None:
            lq = self.licq
            status = "holds" if lq.holds else f"FAILS (dependent: {lq.dependent})"
            lines.append(f"  LICQ: {status}; active {lq.active}, rank {lq.rank}")
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)


def check_slater(
    ll: ConvexLowerLevel, parameter_samples: np.ndarray | None = None, seed: int = 0
) -> SlaterResult:
    """Solve a phase-I problem per parameter sample: min s s.t. g_na(y,p) <= s, g_aff <= 0, h = 0.

    Slater holds at p if the optimal s is negative (an interior point of the non-affine rows).
    Affine rows only need feasibility (refined Slater). A phase-I solve that fails counts as a
    failure at that sample.
    """
    p_samples = _parameter_samples(ll, parameter_samples, seed)
    nonaffine = [i for i in range(ll.n_g) if not ca.is_linear(ll.g[i], ll.y)]
    affine = [i for i in range(ll.n_g) if i not in nonaffine]
    s = ca.SX.sym("s")
    cons = (
        [ll.g[i] - s for i in nonaffine]
        + [ll.g[i] for i in affine]
        + [ll.h[i] for i in range(ll.n_h)]
    )
    lbg = [-np.inf] * (len(nonaffine) + len(affine)) + [0.0] * ll.n_h
    ubg = [0.0] * (len(nonaffine) + len(affine) + ll.n_h)
    x = ca.vertcat(ll.y, s)
    nlp = {
        "x": x,
        "p": ll.p,
        "f": s + 1e-8 * ca.sumsqr(ll.y),
        "g": ca.vertcat(*cons) if cons else ca.SX(0, 1),
    }
    solver = ca.nlpsol(
        "phase1",
        "ipopt",
        nlp,
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10},
    )
    lbx = [-np.inf] * ll.n_y + [-1.0]
    margins, failed = [], []
    for k, p_val in enumerate(p_samples):
        sol = solver(x0=np.zeros(ll.n_y + 1), p=p_val, lbx=lbx, ubx=np.inf, lbg=lbg, ubg=ubg)
        ok = solver.stats()["success"]
        s_val = float(sol["x"][-1])
        y_val = np.array(sol["x"][:-1]).ravel()
        gval = np.array(ll.functions(y_val, p_val)[1]).ravel()
        hval = np.array(ll.functions(y_val, p_val)[2]).ravel()
        feas = (not affine or gval[affine].max() <= 1e-7) and (
            not ll.n_h or np.abs(hval).max() <= 1e-7
        )
        margin = -float(gval[nonaffine].max()) if nonaffine else (0.0 if feas else -np.inf)
        margins.append(margin if ok else -np.inf)
        strict = margin > 1e-7 if nonaffine else True
        if not (ok and feas and strict):
            failed.append(k)
        del s_val
    return SlaterResult(
        holds=not failed,
        margins=margins,
        failed_samples=failed,
        nonaffine=[ll.inequality_names[i] for i in nonaffine],
    )


@lru_cache(maxsize=256)
def _licq_jacobians(ll: ConvexLowerLevel) -> ca.Function:
    return ca.Function(
        "licq_jacobians", [ll.y, ll.p], [ll.g, ca.jacobian(ll.g, ll.y), ca.jacobian(ll.h, ll.y)]
    )


def check_licq(
    ll: ConvexLowerLevel, y: np.ndarray, p: np.ndarray, active_tol: float = 1e-7
) -> LICQResult:
    """Rank of the gradients of the active inequalities and all equalities at (y, p).

    When they are dependent, names the groups of constraints involved (supports of a basis of the
    left null space of the gradient matrix).
    """
    y = np.asarray(y, dtype=float).ravel()
    p = np.asarray(p, dtype=float).ravel()
    gval, jg, jh = (np.array(v) for v in _licq_jacobians(ll)(y, p))
    gval = gval.ravel()
    active_idx = [i for i in range(ll.n_g) if abs(gval[i]) <= active_tol]
    names = [ll.inequality_names[i] for i in active_idx] + list(ll.equality_names)
    rows = np.vstack(
        [jg[active_idx, :].reshape(len(active_idx), ll.n_y), jh.reshape(ll.n_h, ll.n_y)]
    )
    if rows.shape[0] == 0:
        return LICQResult(True, [], 0, [])
    u, sv, vt = np.linalg.svd(rows)
    tol = max(rows.shape) * np.finfo(float).eps * max(1.0, sv.max() if sv.size else 1.0) * 1e3
    rank = int((sv > tol).sum())
    dependent: list[list[str]] = []
    if rank < rows.shape[0]:
        null = u[:, rank:]  # left null space: c' rows = 0
        for k in range(null.shape[1]):
            c = null[:, k]
            support = [names[i] for i in np.flatnonzero(np.abs(c) > 1e-8 * np.abs(c).max())]
            if support not in dependent:
                dependent.append(support)
    return LICQResult(rank == rows.shape[0], names, rank, dependent)


def check_lower_level(
    ll: ConvexLowerLevel,
    parameter_samples: np.ndarray | None = None,
    *,
    point: tuple[np.ndarray, np.ndarray] | None = None,
    seed: int = 0,
    warn: bool = True,
) -> QualificationReport:
    """Run every check; emit a QualificationWarning per failed qualification (if `warn`)."""
    conv = (
        check_convexity(ll, parameter_samples, seed)
        if parameter_samples is not None
        else ll.convexity
    )
    min_eig = conv.min_objective_eigenvalue
    strongly = bool(np.isfinite(min_eig) and min_eig > EIG_TOL)
    slater = check_slater(ll, parameter_samples, seed)
    licq = check_licq(ll, *point) if point is not None else None
    msgs = []
    if not conv.convex:
        msgs.append("not convex: KKT points need not be lower-level argmins")
    if not strongly:
        msgs.append(
            "strong convexity not shown: the lower-level argmin may not be unique; the bilevel "
            "problem is then read optimistically (the leader picks the best follower response)"
        )
    if not slater.holds:
        msgs.append(
            f"Slater fails at parameter samples {slater.failed_samples}: KKT conditions are "
            "sufficient but may not be necessary there (the argmin may have no multipliers), so "
            "the MPCC can miss bilevel-feasible points"
        )
    if licq is not None and not licq.holds:
        msgs.append(
            f"LICQ fails (dependent constraints {licq.dependent}): multipliers are not unique and "
            "may be unbounded; an MPCC local optimum need not be a bilevel local optimum"
        )
    report = QualificationReport(ll.name, conv, strongly, min_eig, slater, licq, msgs)
    if warn:
        for m in msgs:
            warnings.warn(f"lower level '{ll.name}': {m}", QualificationWarning, stacklevel=2)
    return report
