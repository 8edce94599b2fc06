"""A declared parametric convex lower level: min_y f(y, p) s.t. g(y, p) <= 0, h(y, p) = 0."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from functools import cached_property

import casadi as ca
import numpy as np

from .errors import DeclarationError, QualificationWarning
from .symbols import (
    ExprLike,
    as_expression_vector,
    as_symbol_vector,
    casadi_name,
    check_depends_only_on,
)


class ConvexLowerLevel:
    """A parametric lower level that is convex in its variables for every fixed parameter.

    f and every row of g must be convex in y, every row of h affine in y (any dependence on p is
    allowed), for every parameter in the declared domain `parameter_bounds` (default: all reals).
    Convexity is checked at construction: exactly where the Hessian in y is constant or affine in
    p, by interval bounds where they suffice, otherwise by dense samples of the domain (then a
    `QualificationWarning` says "not proven"). A non-convex declaration raises `NonConvexError`
    unless `allow_nonconvex=True`.

    Args:
        variables: SX symbols y (n_y).
        parameters: SX symbols p (n_p), set by the upper level when the lower level is attached.
        objective: scalar SX f(y, p).
        inequalities: g(y, p) <= 0, an SX vector or a list of scalar SX.
        equalities: h(y, p) = 0, affine in y.
        name: the lower level's name, used in reports and error messages.
        inequality_names: names of the inequalities, used in reports and for `DualOf`-style
            lookup.
        equality_names: names of the equalities, likewise.
        parameter_bounds: (lb, ub), scalars or (n_p,) arrays, infinite entries allowed: the
            parameter domain on which convexity is checked (default: unbounded).
        parameter_samples: (k, n_p) parameter values checked in addition (inside the domain).
        allow_nonconvex: skip the refusal of a non-convex declaration (the KKT system is then
            only necessary, not sufficient, and certificates will say so).
        seed: seed of the random parameter samples the convexity check draws.
        numeric: an optional fast numeric solver for the implicit strategy
            (`bilevel.ImplicitSolver`), batched over instances: ``numeric(Q)`` with Q an
            (n, n_p) array of parameter rows returns ``(Y (n, n_y), Lam (n, n_g), Nu (n, n_h))``
            or those plus ``converged`` (n,) bool: the argmin and its multipliers (lam >= 0 for
            g <= 0) per row. Without it the implicit strategy solves each instance with IPOPT.
            Other strategies ignore it.
    """

    def __init__(
        self,
        variables: ca.SX,
        parameters: ca.SX | None = None,
        objective: ExprLike = 0.0,
        inequalities: ExprLike | None = None,
        equalities: ExprLike | None = None,
        *,
        name: str = "lower_level",
        inequality_names: Sequence[str] | None = None,
        equality_names: Sequence[str] | None = None,
        parameter_bounds: tuple[object, object] | None = None,
        parameter_samples: np.ndarray | None = None,
        allow_nonconvex: bool = False,
        seed: int = 0,
        numeric: Callable[[np.ndarray], tuple] | None = None,
    ) -> None:
        self.name = str(name)
        if numeric is not None and not callable(numeric):
            raise DeclarationError(f"{name}: numeric must be a callable Q -> (Y, Lam, Nu), got "
                                   f"{type(numeric).__name__}")
        self.numeric = numeric
        self.y = as_symbol_vector(variables, f"{name}: variables")
        if self.y.numel() == 0:
            raise DeclarationError(f"{name}: a lower level needs at least one variable")
        self.p = as_symbol_vector(parameters, f"{name}: parameters")
        ynames = {self.y[i].name() for i in range(self.n_y)}
        pnames = {self.p[i].name() for i in range(self.n_p)}
        if ynames & pnames:
            raise DeclarationError(
                f"{name}: symbols {sorted(ynames & pnames)} are both variables and parameters"
            )
        self.f = as_expression_vector(objective, f"{name}: objective")
        if self.f.numel() != 1:
            raise DeclarationError(f"{name}: objective must be a scalar, got shape {self.f.shape}")
        self.g = as_expression_vector(inequalities, f"{name}: inequalities")
        self.h = as_expression_vector(equalities, f"{name}: equalities")
        self.inequality_names = _names(inequality_names, self.n_g, "g", name)
        self.equality_names = _names(equality_names, self.n_h, "h", name)
        for label, expr in (
            ("objective", self.f),
            ("inequalities", self.g),
            ("equalities", self.h),
        ):
            check_depends_only_on(expr, [self.y, self.p], f"{name}: {label}")
        for i in range(self.n_h):
            if not ca.is_linear(self.h[i], self.y):
                raise DeclarationError(
                    f"{name}: equality '{self.equality_names[i]}' must be affine in the variables, "
                    f"got {self.h[i]}"
                )
        self.parameter_names = [self.p[i].name() for i in range(self.n_p)]
        self.parameter_bounds = _bounds(parameter_bounds, self.n_p, name)
        from .qualification import check_convexity  # local import: qualification uses this class

        self.convexity = check_convexity(self, parameter_samples=parameter_samples, seed=seed)
        if not self.convexity.convex and not allow_nonconvex:
            self.convexity.raise_error()
        if self.convexity.convex and not self.convexity.proven:
            warnings.warn(self.convexity.warning_text(), QualificationWarning, stacklevel=2)

    def domain_text(self) -> str:
        """The parameter domain, e.g. 'q in [0, 1]' or 'unbounded'."""
        lb, ub = self.parameter_bounds
        if not self.n_p:
            return "no parameters"
        if np.all(np.isinf(lb)) and np.all(np.isinf(ub)):
            return "unbounded"
        names = self.parameter_names
        return ", ".join(f"{n} in [{a:g}, {b:g}]" for n, a, b in zip(names, lb, ub, strict=True))

    # --- sizes --------------------------------------------------------------------------------
    @property
    def n_y(self) -> int:
        return int(self.y.numel())

    @property
    def n_p(self) -> int:
        return int(self.p.numel())

    @property
    def n_g(self) -> int:
        return int(self.g.numel())

    @property
    def n_h(self) -> int:
        return int(self.h.numel())

    # --- numeric functions, built once -------------------------------------------------------
    @cached_property
    def functions(self) -> ca.Function:
        """(y, p) -> (f, g, h)."""
        return ca.Function(
            casadi_name(self.name, "fgh"),
            [self.y, self.p],
            [self.f, self.g, self.h],
            ["y", "p"],
            ["f", "g", "h"],
        )

    @cached_property
    def is_qp(self) -> bool:
        """Quadratic objective with affine constraints (for every fixed p)."""
        return bool(ca.is_quadratic(self.f, self.y)) and all(
            ca.is_linear(self.g[i], self.y) for i in range(self.n_g)
        )

    @cached_property
    def is_qcqp(self) -> bool:
        """Quadratic objective and quadratic (or affine) inequalities."""
        return bool(ca.is_quadratic(self.f, self.y)) and all(
            ca.is_quadratic(self.g[i], self.y) for i in range(self.n_g)
        )

    @cached_property
    def quadratic_data(self) -> ca.Function:
        """p -> (P, q, c, Jg, g0, Hg_stack, Jh, h0) for quadratic lower levels.

        f = 0.5 y'Py + q'y + c; g_i = 0.5 y'Hg_i y + Jg_i y + g0_i; h = Jh y + h0. Hessians of g are
        stacked vertically (n_g*n_y, n_y).
        """
        if not self.is_qcqp:
            raise DeclarationError(
                f"{self.name}: quadratic data requested for a non-quadratic level"
            )
        zero = ca.DM.zeros(self.n_y)
        hess_f = ca.hessian(self.f, self.y)[0]
        grad_f = ca.gradient(self.f, self.y)
        jac_g = ca.jacobian(self.g, self.y)
        hess_g = (
            ca.vertcat(*[ca.hessian(self.g[i], self.y)[0] for i in range(self.n_g)])
            if self.n_g
            else ca.SX(0, self.n_y)
        )
        jac_h = ca.jacobian(self.h, self.y)
        outs = [hess_f, grad_f, self.f, jac_g, self.g, hess_g, jac_h, self.h]
        f0 = ca.Function("at_y", [self.y, self.p], outs)
        p = ca.SX.sym("p", self.n_p)
        evaluated = f0(zero, p)
        return ca.Function(casadi_name(self.name, "quadratic_data"), [p], list(evaluated))

    def __repr__(self) -> str:
        return (
            f"ConvexLowerLevel(name={self.name!r}, n_y={self.n_y}, n_p={self.n_p}, "
            f"n_g={self.n_g}, n_h={self.n_h})"
        )


def _bounds(bounds: object, n_p: int, owner: str) -> tuple[np.ndarray, np.ndarray]:
    """(lb, ub) as float (n_p,) arrays with lb <= ub, no NaN."""
    if bounds is None:
        return np.full(n_p, -np.inf), np.full(n_p, np.inf)
    try:
        lo, hi = bounds  # type: ignore[misc]
        lb = np.broadcast_to(np.asarray(lo, dtype=float).ravel(), (n_p,)).copy()
        ub = np.broadcast_to(np.asarray(hi, dtype=float).ravel(), (n_p,)).copy()
    except (TypeError, ValueError):
        raise DeclarationError(
            f"{owner}: parameter_bounds must be (lb, ub) with scalars or {n_p} values each, "
            f"got {bounds!r}"
        ) from None
    for label, arr in (("lb", lb), ("ub", ub)):
        if np.isnan(arr).any():
            i = int(np.flatnonzero(np.isnan(arr))[0])
            raise DeclarationError(f"{owner}: parameter_bounds {label}[{i}] is nan")
    bad = np.flatnonzero(lb > ub)
    if bad.size:
        i = int(bad[0])
        raise DeclarationError(
            f"{owner}: parameter_bounds lb[{i}] = {lb[i]} > ub[{i}] = {ub[i]}"
        )
    return lb, ub


def _names(names: Sequence[str] | None, n: int, prefix: str, owner: str) -> list[str]:
    if names is None:
        return [f"{prefix}[{i}]" for i in range(n)]
    names = [str(s) for s in names]
    if len(names) != n:
        raise DeclarationError(f"{owner}: expected {n} {prefix}-names, got {len(names)}")
    if len(set(names)) != n:
        raise DeclarationError(f"{owner}: {prefix}-names must be unique, got {names}")
    return names


def _check(self: ConvexLowerLevel, parameter_samples=None, *, point=None, seed: int = 0, warn=True):
    """Convexity / strong convexity / Slater / LICQ report (see `bilevel.qualification`)."""
    from .qualification import check_lower_level

    return check_lower_level(self, parameter_samples, point=point, seed=seed, warn=warn)


ConvexLowerLevel.check = _check  # type: ignore[attr-defined]
