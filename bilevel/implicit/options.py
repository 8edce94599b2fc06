"""The options of the implicit strategy (`ImplicitOptions`) and their admissible values."""

from __future__ import annotations

from dataclasses import dataclass, fields

from ..errors import OptionError
from ..reformulations.base import check_numbers, typed_option

HESSIANS = ("gauss_newton", "second_order")
"""The reduced Hessians of `ImplicitOptions.hessian`."""


@dataclass(frozen=True)
class ImplicitOptions:
    """Options of `ImplicitSolver.solve` (defaults in the signature).

    max_iter: reduced SQP iterations per call at most (>= 1).
    tol: largest constraint violation of a converged answer (> 0).
    dual_tol: largest scaled reduced dual residual of a converged answer (> 0).
    regularization: added to the reduced Hessian's diagonal (>= 0): keeps the QP strictly
        convex in free variables the objective does not curve.
    line_search: backtrack on the l1 merit function (False: full steps, unchecked).
    max_backtracks: halvings of a step before the call stops ("line_search_failed", >= 0).
    armijo: sufficient-decrease fraction of the merit's directional derivative (in (0, 0.5)).
    active_tol: a lower-level inequality is active when its multiplier exceeds this times
        max(1, the instance's largest multiplier) (> 0).
    qp_tol: absolute tolerance of the dense QP solver (piqp, > 0).
    hessian: "gauss_newton" (the objective's curvature through the linearised map) or
        "second_order": the Hessian of the reduced Lagrangian F + lam^T c through the
        definitions, the lower levels' parameter expressions and the constraints (each
        expression's second derivatives weighted by its adjoint; the lower levels' solution
        maps stay linearised), with negative eigenvalues clipped to zero so that the QP stays
        convex. Pays where the definitions are strongly nonlinear and the residuals large
        (unicycle rollouts tracking a far carrot).
    """

    max_iter: int = 10
    tol: float = 1e-6
    dual_tol: float = 1e-6
    regularization: float = 1e-8
    line_search: bool = True
    max_backtracks: int = 10
    armijo: float = 1e-4
    active_tol: float = 1e-6
    qp_tol: float = 1e-9
    hessian: str = "gauss_newton"

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, typed_option(
                f"ImplicitOptions.{f.name}", getattr(self, f.name), f.type, OptionError))
        check_numbers("ImplicitOptions", self, error=OptionError,
                      counts={"max_iter": 1, "max_backtracks": 0},
                      positive=("tol", "dual_tol", "qp_tol", "active_tol"),
                      nonnegative=("regularization",))
        if self.hessian not in HESSIANS:
            raise OptionError(f"ImplicitOptions.hessian = {self.hessian!r}; available: "
                              f"{list(HESSIANS)}")
        if not 0.0 < self.armijo < 0.5:
            raise OptionError(f"ImplicitOptions.armijo = {self.armijo!r} (in (0, 0.5))")
