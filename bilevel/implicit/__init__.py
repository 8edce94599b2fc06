"""The implicit (reduced-space) strategy: lower levels and explicit definitions eliminated.

Instead of replacing every lower level by its KKT system (the MPCC of the other strategies), the
implicit strategy keeps only the upper level's *free* variables u: those not defined explicitly
(`BilevelProblem.define`, kernel outputs) and not belonging to a lower level. Every iterate is
completed by a forward pass in declaration order:

- a definition ``v = e(w, p)`` is evaluated (definitions between two lower-level rounds are
  composed symbolically into one CasADi function);
- a lower-level instance is solved numerically at its parameters ``q(w, p)``, batched over the
  instances of one lower level that need the same round (`ConvexLowerLevel.numeric`, default:
  piqp's dense QP solver for QP lower levels, IPOPT otherwise, per instance), giving ``y``,
  ``lam``, ``nu``.

Derivatives of the completed point w(u) come from the chain rule: each step's output z_k
depends on u and on the earlier outputs through the partial Jacobians of its expression (CasADi)
and, for a lower level, through the implicit function theorem on its active set (multipliers
above `ImplicitOptions.active_tol`),

    [ H   A_a^T  J_h^T ] [dy    ]     [ d(grad_y L)/dq ]
    [ A_a   0      0   ] [dlam_a] = - [ d g_a / dq     ] dq,    dlam_i = 0 off the active set,
    [ J_h   0      0   ] [dnu   ]     [ d h / dq       ]

so that dz = E dz + B du with E strictly lower triangular in declaration order, and
dw/du = [I; (I - E)^-1 B]. Each iteration then solves a dense QP over u,

    min_d 1/2 d^T (W^T H_F W + reg I) d + (W^T grad F)^T d
    s.t.  lbc - c <= (J_c W) d <= ubc - c,   lbx - u <= d <= ubx - u,

(Gauss-Newton: the objective's own Hessian in w, which must be positive semidefinite, through
the linearised map; the curvature of the definitions, of the lower levels' solution maps and of
the constraints is dropped; ``hessian="second_order"`` adds the curvature of the definitions,
parameter expressions and constraints weighted by their adjoints from one reverse sweep, and
clips negative eigenvalues) and takes a step accepted by backtracking on an l1 merit function
``F + mu * sum(violation of c)``. The reduced problem is smooth except where a lower level's
active set switches; there the model is one-sided (weakly active rows count as inactive). It
is discontinuous where a lower level's parameters are (SICNav's ORCA half-planes switch legs):
the line search then stalls and the call reports it.

Known limits: lower levels must have unique solutions for the map u -> y to exist (LP lower
levels generally do not); every free variable is a QP variable (dense, tens to a few hundred).

Converged: largest constraint violation <= ``tol`` and reduced dual residual
``|grad F~ + J~^T lam + lam_x|_inf`` (scaled as IPOPT scales it) <= ``dual_tol``. Every
returned point is completed by the forward pass, so its predictions are argmins of their lower
levels (to the numeric solver's precision) whether or not the iteration converged; the result
still reports the full MPCC's residuals and, with ``certify=True``, the independent certificate.
"""

from .options import HESSIANS, ImplicitOptions
from .solver import ImplicitSolver

__all__ = ["HESSIANS", "ImplicitOptions", "ImplicitSolver"]
