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

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import piqp
import scipy.sparse as sp

from .errors import DeclarationError, OptionError
from .fast_eval import BufferedFunction
from .kernels import _group_by_function, _kernel_derivatives, _selection, compile_functions
from .lower_level import ConvexLowerLevel
from .mpcc import MPCC
from .problem import BilevelProblem
from .reformulations.base import check_numbers, typed_option
from .symbols import casadi_name, finite_vector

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


@dataclass
class _Step:
    """One elimination step: a definition or a lower-level instance."""

    kind: str  # "define" | "lower_level"
    name: str
    index: int  # into problem.definitions / problem.lower_levels
    outputs: np.ndarray  # positions in w it sets
    expression: ca.SX  # the definition's expression, or the instance's parameters q
    round: int = 0


@dataclass
class _Group:
    """The instances of one lower level solved in one round (one batched numeric call)."""

    lower_level: ConvexLowerLevel
    steps: list[int]  # indices into ImplicitSolver.steps
    y_pos: np.ndarray  # (n, n_y) positions in w
    lam_pos: np.ndarray  # (n, n_g)
    nu_pos: np.ndarray  # (n, n_h)


class _QPLowerLevel:
    """The default numeric solver of a QP lower level: piqp's dense interior point per
    instance (min 1/2 y'Py + q'y s.t. J_h y = -h_0, J_g y <= -g_0), multipliers included."""

    def __init__(self, ll: ConvexLowerLevel):
        self.ll = ll
        self.data = ll.quadratic_data

    def __call__(self, Q: np.ndarray):
        ll, n = self.ll, Q.shape[0]
        Y, Lam, Nu = np.zeros((n, ll.n_y)), np.zeros((n, ll.n_g)), np.zeros((n, ll.n_h))
        ok = np.zeros(n, bool)
        for i in range(n):
            Pm, q, _, Jg, g0, _, Jh, h0 = (np.array(a, dtype=float) for a in self.data(Q[i]))
            qp = piqp.DenseSolver()
            qp.settings.verbose = False
            qp.settings.eps_abs = 1e-11
            qp.settings.eps_rel = 0.0
            qp.setup(0.5 * (Pm + Pm.T), q.ravel(),
                     Jh.reshape(ll.n_h, ll.n_y) if ll.n_h else None,
                     -h0.ravel() if ll.n_h else None,
                     Jg.reshape(ll.n_g, ll.n_y) if ll.n_g else None,
                     None, -g0.ravel() if ll.n_g else None)
            ok[i] = str(qp.solve()).endswith("SOLVED")
            r = qp.result
            Y[i] = r.x
            if ll.n_g:
                Lam[i] = np.maximum(r.z_u, 0.0)
            if ll.n_h:
                Nu[i] = r.y
        return Y, Lam, Nu, ok


class _IpoptLowerLevel:
    """The default numeric solver of a lower level: IPOPT on each instance (tight tolerances),
    returning the argmin and its multipliers in the batched `ConvexLowerLevel.numeric` form."""

    def __init__(self, ll: ConvexLowerLevel):
        self.ll = ll
        nlp = {"x": ll.y, "p": ll.p, "f": ll.f, "g": ca.vertcat(ll.g, ll.h)}
        self.solver = ca.nlpsol(casadi_name(ll.name, "implicit_ll"), "ipopt", nlp, {
            "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
            "ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-12, "ipopt.compl_inf_tol": 1e-12,
            "ipopt.acceptable_iter": 0, "ipopt.max_iter": 500})
        self.lbg = np.concatenate([np.full(ll.n_g, -np.inf), np.zeros(ll.n_h)])
        self.ubg = np.zeros(ll.n_g + ll.n_h)

    def __call__(self, Q: np.ndarray):
        ll, n = self.ll, Q.shape[0]
        Y, Lam, Nu = np.zeros((n, ll.n_y)), np.zeros((n, ll.n_g)), np.zeros((n, ll.n_h))
        ok = np.zeros(n, bool)
        for i in range(n):
            r = self.solver(x0=0.0, p=Q[i], lbg=self.lbg, ubg=self.ubg)
            ok[i] = bool(self.solver.stats()["success"])
            Y[i] = np.array(r["x"]).ravel()
            lam = np.array(r["lam_g"]).ravel()
            Lam[i] = np.maximum(lam[:ll.n_g], 0.0)
            Nu[i] = lam[ll.n_g:]
        return Y, Lam, Nu, ok


def _csc(s: ca.Sparsity) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    return (np.array(s.row(), dtype=np.int64), np.array(s.colind(), dtype=np.int64),
            (s.size1(), s.size2()))


class ImplicitSolver:
    """Build once, solve many: the implicit strategy on a `BilevelProblem` (module docstring).

    Args:
        problem: the declared problem. Its explicit definitions (`BilevelProblem.define`,
            kernels) and lower levels are eliminated; the other upper-level variables are the
            reduced variables. The objective must be convex in the decision vector w.
        options: default `ImplicitOptions` of each solve.
        certify: re-solve every lower level after each solve (`bilevel.verify`), as
            `BilevelSolver` does.
        mpcc: the problem's MPCC (`problem.to_mpcc()`), if already built: the results report
            its residuals at the completed point.
        compile_kernels: compile each kernel's Jacobian to C with gcc, as `build_nlp_solver`
            does; without, CasADi's virtual machine evaluates it.
        kernel_cache: where compiled kernels are cached on disk (default: the user cache).

    Raises DeclarationError when a definition or lower level uses something declared after it
    (or itself), since the forward pass runs in declaration order.
    """

    def __init__(self, problem: BilevelProblem, options: ImplicitOptions | None = None, *,
                 certify: bool = True, mpcc: MPCC | None = None, compile_kernels: bool = False,
                 kernel_cache: str | Path | None = None) -> None:
        t0 = time.perf_counter()
        if not isinstance(problem, BilevelProblem):
            raise DeclarationError(f"ImplicitSolver expects a BilevelProblem, got "
                                   f"{type(problem).__name__}")
        self.problem = prob = problem
        self.options = options or ImplicitOptions()
        if not isinstance(self.options, ImplicitOptions):
            raise OptionError(f"{prob.name}: options must be ImplicitOptions, got "
                              f"{type(self.options).__name__}")
        self.certify = certify
        self._compile = bool(compile_kernels)
        self._kernel_cache = None if kernel_cache is None else Path(kernel_cache)
        self.mpcc = mpcc if mpcc is not None else prob.to_mpcc()
        w, P = prob.decision_vector(), prob.p
        self.n_w, n_x = int(w.numel()), int(prob.x.numel())
        self.n_p = int(P.numel())
        self.steps = self._steps()
        producer = np.full(self.n_w, -1)
        for k, s in enumerate(self.steps):
            producer[s.outputs] = k
        self.u_pos = np.flatnonzero(producer[:n_x] < 0)
        self.n_u = int(self.u_pos.size)
        if self.n_u == 0:
            raise DeclarationError(f"{prob.name}: the implicit strategy needs at least one free "
                                   "upper-level variable (every one is defined)")
        self._check_order(w, producer)
        self._rounds(w, producer)
        lbx, ubx = prob.variable_bounds()
        self.lbu, self.ubu = lbx[self.u_pos], ubx[self.u_pos]
        self._build_forward(w, P)
        self._build_derivatives(w, P, lbx, ubx)
        self._numeric: dict[int, Callable] = {}
        self._kkt_residual = self._build_kkt_residual(w, P)
        self._ll_args: ca.Function | None = None
        self.build_time_s = time.perf_counter() - t0

    # --- structure ----------------------------------------------------------------------------
    def _steps(self) -> list[_Step]:
        prob = self.problem
        defs, handles = prob.definitions, prob.lower_levels
        out = []
        for kind, i in prob.eliminations:
            if kind == "define":
                d = defs[i]
                out.append(_Step(kind, d.name, i, np.asarray(d.positions, int), d.expression))
            else:
                h = handles[i]
                pos = prob.index_of(ca.vertcat(h.y, h.lam, h.nu))
                out.append(_Step(kind, h.name, i, pos, h.parameters))
        return out

    def _depends(self, expr: ca.SX, w: ca.SX) -> np.ndarray:
        """Positions of w that `expr` depends on (structurally)."""
        if expr.numel() == 0:
            return np.zeros(0, int)
        s = ca.jacobian_sparsity(expr, w)
        return np.unique(np.array(s.get_col(), dtype=int))

    def _check_order(self, w: ca.SX, producer: np.ndarray) -> None:
        prob = self.problem
        self._deps = []
        for k, s in enumerate(self.steps):
            deps = self._depends(s.expression, w)
            late = deps[producer[deps] >= k]
            if late.size:
                i = int(late[0])
                later = self.steps[int(producer[i])]
                what = ("its own variable" if later is s else
                        f"{'definition' if later.kind == 'define' else 'lower level'} "
                        f"{later.name!r}, declared after it")
                own = "definition" if s.kind == "define" else "lower level (parameters)"
                raise DeclarationError(
                    f"{prob.name}: {own} {s.name!r} uses {w[i].name()}, which is set by {what}; "
                    "the implicit strategy evaluates definitions and lower levels in "
                    "declaration order, so declare what an expression uses before it")
            self._deps.append(deps)

    def _rounds(self, w: ca.SX, producer: np.ndarray) -> None:
        """Round of each step: lower levels of round r are solved once everything of rounds
        < r is known; a definition takes the latest round of what it uses."""
        for k, s in enumerate(self.steps):
            prev = [self.steps[int(j)].round for j in producer[self._deps[k]] if j >= 0]
            r = max(prev, default=0)
            s.round = r + 1 if s.kind == "lower_level" else r
        self.n_rounds = max((s.round for s in self.steps), default=0)

    # --- forward pass -------------------------------------------------------------------------
    def _build_forward(self, w: ca.SX, P: ca.SX) -> None:
        """Per round r: one function (w, p) -> (the definitions of round r, composed; the
        parameters of each lower-level group of round r + 1), and the groups themselves."""
        prob = self.problem
        self._groups: list[list[_Group]] = []  # per round r >= 1 (index r - 1)
        for r in range(1, self.n_rounds + 1):
            by_ll: dict[int, list[int]] = {}
            for k, s in enumerate(self.steps):
                if s.kind == "lower_level" and s.round == r:
                    ll = prob.lower_levels[s.index].lower_level
                    by_ll.setdefault(id(ll), []).append(k)
            groups = []
            for ks in by_ll.values():
                ll = prob.lower_levels[self.steps[ks[0]].index].lower_level
                pos = np.array([self.steps[k].outputs for k in ks])
                groups.append(_Group(ll, ks, pos[:, :ll.n_y], pos[:, ll.n_y:ll.n_y + ll.n_g],
                                     pos[:, ll.n_y + ll.n_g:]))
            self._groups.append(groups)
        self._forward: list[tuple[BufferedFunction, np.ndarray, list[tuple[int, int]]]] = []
        for r in range(self.n_rounds + 1):
            syms, vals, pos = [], [], []
            for s in self.steps:
                if s.kind != "define" or s.round != r:
                    continue
                e = s.expression
                if syms:  # compose with this round's earlier definitions
                    e = ca.substitute(e, ca.vertcat(*syms), ca.vertcat(*vals))
                syms.append(w[s.outputs.tolist()])
                vals.append(e)
                pos.append(s.outputs)
            outs = [ca.densify(ca.vertcat(*vals)) if vals else ca.SX(0, 1)]
            shapes = []
            for g in (self._groups[r] if r < self.n_rounds else []):
                q = ca.horzcat(*[self.steps[k].expression for k in g.steps])
                if syms:
                    q = ca.substitute(q, ca.vertcat(*syms), ca.vertcat(*vals))
                outs.append(ca.densify(q))
                shapes.append((int(q.size1()), int(q.size2())))
            fun = ca.Function(casadi_name(prob.name, "implicit_forward", r), [w, P], outs)
            self._forward.append((BufferedFunction(fun),
                                  np.concatenate(pos) if pos else np.zeros(0, int), shapes))

    def _solver_of(self, ll: ConvexLowerLevel) -> Callable:
        key = id(ll)
        if key not in self._numeric:
            if ll.numeric is not None:
                self._numeric[key] = ll.numeric
            else:
                self._numeric[key] = _QPLowerLevel(ll) if ll.is_qp else _IpoptLowerLevel(ll)
        return self._numeric[key]

    def forward(self, u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """The completed decision vector w(u) at parameters p, and how the lower levels went
        (``converged``: all instances solved; ``lower_level_s``: time in numeric solves)."""
        w = np.zeros(self.n_w)
        w[self.u_pos] = u
        t_ll, ok = 0.0, True
        for r in range(self.n_rounds + 1):
            if r >= 1:
                for g, Q in zip(self._groups[r - 1], self._pending, strict=True):
                    t = time.perf_counter()
                    out = self._solver_of(g.lower_level)(Q)
                    t_ll += time.perf_counter() - t
                    ok = self._store(g, Q, out, w) and ok
            fun, pos, shapes = self._forward[r]
            res = fun(w, p)
            if pos.size:
                w[pos] = res[0]
            self._pending = [res[1 + i].reshape(shape, order="F").T.copy()
                             for i, shape in enumerate(shapes)]
        return w, {"converged": ok, "lower_level_s": t_ll}

    def _store(self, g: _Group, Q: np.ndarray, out: tuple, w: np.ndarray) -> bool:
        ll, n = g.lower_level, Q.shape[0]
        if not isinstance(out, tuple) or len(out) not in (3, 4):
            raise DeclarationError(
                f"{ll.name}: numeric solver must return (Y, Lam, Nu) or (Y, Lam, Nu, converged), "
                f"got {type(out).__name__}")
        parts = []
        for label, arr, m in (("Y", out[0], ll.n_y), ("Lam", out[1], ll.n_g),
                              ("Nu", out[2], ll.n_h)):
            a = np.asarray(arr, dtype=float)
            if a.size != n * m:
                raise DeclarationError(f"{ll.name}: numeric solver returned {label} of shape "
                                       f"{a.shape}, expected ({n}, {m})")
            parts.append(a.reshape(n, m))
        w[g.y_pos], w[g.lam_pos], w[g.nu_pos] = parts
        ok = bool(np.all(out[3])) if len(out) == 4 else True
        return ok and all(np.all(np.isfinite(a)) for a in parts)

    # --- derivatives --------------------------------------------------------------------------
    def _build_derivatives(self, w: ca.SX, P: ca.SX, lbx: np.ndarray, ubx: np.ndarray) -> None:
        """The chain rule as a graph, built once. Nodes: the free variables u, then per step
        (declaration order) a definition's entries, or a lower level's parameters q followed
        by its outputs (y, lam, nu), then the reduced constraints c and the objective f. An
        edge j -> i carries d node_i / d node_j: a partial Jacobian entry of a definition, of
        q or of c (CasADi, structural nonzeros), of f (its gradient), or an entry of the IFT
        sensitivity dY/dq. Nodes are topologically ordered, so the total derivatives d node /
        du follow by one sweep over levels (nodes whose sources all lie in earlier levels),
        vectorised per level. Nodes that reach neither c, f nor the objective's curvature
        are dropped (e.g. multipliers nobody uses)."""
        prob = self.problem
        defs = [s for s in self.steps if s.kind == "define"]
        lls = [s for s in self.steps if s.kind == "lower_level"]
        # kernel outputs are differentiated per kernel (one Jacobian function mapped over its
        # argument columns, compiled to C with compile_kernels), the other definitions by
        # CasADi's flat Jacobian
        kernels = [prob.definitions[s.index].kernel for s in defs
                   if prob.definitions[s.index].kernel is not None]
        plain = [s for s in defs if prob.definitions[s.index].kernel is None]
        e_def = ca.vertcat(*[s.expression for s in plain]) if plain else ca.SX(0, 1)
        e_q = ca.vertcat(*[s.expression for s in lls]) if lls else ca.SX(0, 1)
        # the constraints of the reduced problem: every block that is not a definition, and
        # the bounds of defined variables as rows
        def_blocks = {d.block for d in prob.definitions}
        rows, lbc, ubc = [], [], []
        for b, (_, c, lo, hi) in enumerate(prob.constraint_blocks):
            if b not in def_blocks:
                rows.append(c)
                lbc.append(lo)
                ubc.append(hi)
        d_pos = np.concatenate([s.outputs for s in defs]) if defs else np.zeros(0, int)
        bounded = d_pos[np.isfinite(lbx[d_pos]) | np.isfinite(ubx[d_pos])]
        if bounded.size:
            rows.append(w[bounded.tolist()])
            lbc.append(lbx[bounded])
            ubc.append(ubx[bounded])
        c = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        self.lbc = np.concatenate(lbc) if lbc else np.zeros(0)
        self.ubc = np.concatenate(ubc) if ubc else np.zeros(0)
        self.n_c = int(c.numel())
        self.eq = np.flatnonzero(self.lbc == self.ubc)
        self.ineq = np.flatnonzero(self.lbc != self.ubc)
        f = prob._objective
        H_f = ca.hessian(f, w)[0]
        J_f = ca.jacobian(f, w)
        mats = {"J_def": ca.jacobian(e_def, w), "J_q": ca.jacobian(e_q, w),
                "J_c": ca.jacobian(c, w), "J_f": J_f, "H_f": H_f}
        shapes = {k: _csc(M.sparsity()) for k, M in mats.items()}
        self._sym = {"w": w, "p": P, "f": f, "e_def": e_def, "e_q": e_q, "c": c}
        self._second: dict | None = None  # built by the first second-order call
        nz = [ca.sparsity_cast(M, ca.Sparsity.dense(M.nnz(), 1)) for M in mats.values()]
        self._derivs = BufferedFunction(ca.Function(
            casadi_name(prob.name, "implicit_derivatives"), [w, P],
            [f, ca.densify(c), ca.densify(e_q), *nz]))
        self._values = BufferedFunction(ca.Function(
            casadi_name(prob.name, "implicit_merit"), [w, P], [f, ca.densify(c)]))
        # the objective's curvature, on the entries of w it touches (Gauss-Newton needs it
        # positive semidefinite there)
        self._hess_vars = np.unique(np.array(H_f.sparsity().row(), dtype=int))
        r_h, ci_h, _ = shapes["H_f"]
        local = np.full(self.n_w, -1)
        local[self._hess_vars] = np.arange(self._hess_vars.size)
        self._hess_rc = (local[r_h], local[np.repeat(np.arange(self.n_w), np.diff(ci_h))])
        self._hess_const = (not bool(ca.depends_on(ca.vec(H_f), ca.vertcat(w, P)))
                            if H_f.nnz() else True)
        self._hess_ok: bool | None = None
        # --- nodes
        n_u = self.n_u
        node_of_w = np.full(self.n_w, -1)
        node_of_w[self.u_pos] = np.arange(n_u)
        n_nodes = n_u
        def_nodes = np.zeros(int(e_def.numel()), int)
        q_nodes = np.zeros(int(e_q.numel()), int)
        r_def = r_q = 0
        q_start = {}
        for s in self.steps:
            m = s.outputs.size
            if s.kind == "define":
                node_of_w[s.outputs] = np.arange(n_nodes, n_nodes + m)
                if prob.definitions[s.index].kernel is None:
                    def_nodes[r_def:r_def + m] = node_of_w[s.outputs]
                    r_def += m
                n_nodes += m
            else:
                n_p = int(s.expression.numel())
                q_start[id(s)] = r_q
                q_nodes[r_q:r_q + n_p] = np.arange(n_nodes, n_nodes + n_p)
                r_q += n_p
                n_nodes += n_p
                node_of_w[s.outputs] = np.arange(n_nodes, n_nodes + m)
                n_nodes += m
        c_nodes = np.arange(n_nodes, n_nodes + self.n_c)
        f_node = n_nodes + self.n_c
        n_nodes = f_node + 1
        # --- edges: (target, source, index into the value vector)
        tgt, src, val = [], [], []
        offset = 0

        def add_matrix(key, row_nodes):
            nonlocal offset
            r, ci, _ = shapes[key]
            col = np.repeat(np.arange(self.n_w), np.diff(ci))
            tgt.append(row_nodes[r])
            src.append(node_of_w[col])
            val.append(offset + np.arange(r.size))
            offset += r.size

        add_matrix("J_def", def_nodes)
        add_matrix("J_q", q_nodes)
        add_matrix("J_c", c_nodes)
        add_matrix("J_f", np.array([f_node]))
        # kernels: d z_k / d w = d fun / d a (a_k) * coef on the argument's variable
        self._kernel_groups = []
        for group in _group_by_function(kernels):
            fun = group[0].fun
            n_a, n_o = group[0].n_a, group[0].n_o
            outs = np.concatenate([kb.outputs for kb in group])
            args = ca.vec(ca.horzcat(*[kb.arguments for kb in group]))
            m = int(args.numel()) // n_a
            var, coef, const = _selection(args, w, P, group[0].name)
            tag = (f"implicit_{fun.name()}_"
                   f"{hashlib.sha256(fun.serialize().encode()).hexdigest()[:10]}")
            kd = _kernel_derivatives(fun, tag)
            jac, hess = kd.jac, kd.hess
            if self._compile:
                jac, hess = compile_functions([jac, hess], tag, self._kernel_cache)
            k_e = np.arange(n_a * m)  # entry e of instance k at k n_a + e
            k_of = k_e // n_a
            pairs = np.flatnonzero(var >= 0)
            o = np.arange(n_o)
            # value index (k n_a + e) n_o + o of the mapped Jacobian's flat output
            vi = (pairs[:, None] * n_o + o[None, :]).ravel()
            tgt.append(node_of_w[outs[(k_of[pairs][:, None] * n_o + o[None, :]).ravel()]])
            src.append(np.repeat(node_of_w[var[pairs]], n_o))
            val.append(offset + vi)
            self._kernel_groups.append({
                "jac": BufferedFunction(jac.map(m)), "var": var, "coef": coef,
                "const": BufferedFunction(const), "scale": np.repeat(coef, n_o),
                "used": var >= 0, "hess": hess, "hess_sp": kd.hess.sparsity_out(0), "m": m,
                "n_a": n_a, "n_o": n_o, "outs": outs})
            offset += n_a * m * n_o
        # per lower-level group (all its instances, over all rounds): the IFT function
        self._sens = []
        by_ll: dict[int, list[_Step]] = {}
        for s in lls:
            by_ll.setdefault(id(prob.lower_levels[s.index].lower_level), []).append(s)
        for ss in by_ll.values():
            ll = prob.lower_levels[ss[0].index].lower_level
            grp = self._sensitivity_group(ll, ss, q_start)
            n, K, n_p = grp["n"], grp["K"], ll.n_p
            out_nodes = node_of_w[grp["out"]]  # (n, K)
            qn = q_nodes[grp["q"]]  # (n, n_p)
            tgt.append(np.broadcast_to(out_nodes[:, :, None], (n, K, n_p)).ravel())
            src.append(np.broadcast_to(qn[:, None, :], (n, K, n_p)).ravel())
            val.append(offset + np.arange(n * K * n_p))
            offset += n * K * n_p
            self._sens.append(grp)
        tgt, src, val = (np.concatenate(a) if a else np.zeros(0, int) for a in (tgt, src, val))
        # keep what reaches c, f or the curvature (backwards from those nodes)
        needed = np.zeros(n_nodes, bool)
        needed[c_nodes] = True
        needed[f_node] = True
        needed[node_of_w[self._hess_vars]] = True
        order = np.argsort(-tgt, kind="stable")  # targets from the last node down
        t_s, s_s = tgt[order], src[order]
        for i in range(t_s.size):  # nodes are topologically ordered: one backward pass
            if needed[t_s[i]]:
                needed[s_s[i]] = True
        keep = needed[tgt] & (src >= 0)
        tgt, src, val = tgt[keep], src[keep], val[keep]
        # levels (u: 0), and the edges sorted by (level, target)
        level = np.zeros(n_nodes, int)
        order = np.argsort(tgt, kind="stable")
        for i in order:
            level[tgt[i]] = max(level[tgt[i]], level[src[i]] + 1)
        # the final nodes (c, f) are read, never propagated into: handle them in the last
        # sweep with the direct u-terms, so that the sweep runs over the chain only
        final = tgt >= c_nodes[0] if self.n_c else tgt == f_node
        chain = ~final
        self._n_nodes, self._n_values = n_nodes, offset
        self._node_of_w, self._c_nodes, self._f_node = node_of_w, c_nodes, f_node
        key = np.lexsort((tgt[chain], level[tgt[chain]]))
        ct, cs, cv = tgt[chain][key], src[chain][key], val[chain][key]
        self._levels = []
        lv = level[ct]
        for L in np.unique(lv):
            sel = np.flatnonzero(lv == L)
            t_L = ct[sel]
            starts = np.flatnonzero(np.r_[True, t_L[1:] != t_L[:-1]])
            self._levels.append((cs[sel], cv[sel], t_L[starts], starts, t_L))
        # only the free variables that feed the chain get a column in the sweep (SICNav: the
        # controls, not the clearance slacks, which enter c and f directly)
        self._chain_u = np.unique(cs[cs < n_u]) if cs.size else np.zeros(0, int)
        col = np.full(n_u, -1)
        col[self._chain_u] = np.arange(self._chain_u.size)
        self._chain_col = col
        # the final rows: J~ = sum over sources of partial * d source / du; a source that is a
        # free variable contributes its partial directly
        ft, fs, fv = tgt[final], src[final], val[final]
        base = c_nodes[0] if self.n_c else f_node
        direct = fs < n_u
        self._final_direct = (ft[direct] - base, fs[direct], fv[direct])
        self._final_chain = (ft[~direct] - base, fs[~direct], fv[~direct])
        self._final_edges = (ft, fs, fv)
        self._def_nodes, self._q_nodes = def_nodes, q_nodes
        # rows of dw/du for the entries of w the objective curves
        hn = node_of_w[self._hess_vars]
        self._hess_u = (np.flatnonzero(hn < n_u), hn[hn < n_u])
        self._hess_chain = np.flatnonzero(hn >= n_u)
        self._hess_nodes = hn
        self._chain_nodes = int(np.count_nonzero(needed))

    def _sensitivity_group(self, ll: ConvexLowerLevel, ss: list[_Step], q_start: dict) -> dict:
        """The IFT data of the instances `ss` of `ll`: one mapped CasADi function for the KKT
        blocks at every instance, their positions in w and their rows of the stacked q."""
        y, q = ll.y, ll.p
        lam, nu = ca.SX.sym("lam", ll.n_g), ca.SX.sym("nu", ll.n_h)
        L = ll.f + (ca.dot(lam, ll.g) if ll.n_g else 0) + (ca.dot(nu, ll.h) if ll.n_h else 0)
        gy = ca.gradient(L, y)
        outs = [ca.jacobian(gy, y), ca.jacobian(ll.g, y), ca.jacobian(ll.h, y),
                ca.jacobian(gy, q), ca.jacobian(ll.g, q), ca.jacobian(ll.h, q)]
        fun = ca.Function(casadi_name(ll.name, "ift"), [y, q, lam, nu],
                          [ca.densify(o) for o in outs])
        n = len(ss)
        n_y, n_g = ll.n_y, ll.n_g
        out_pos = np.array([s.outputs for s in ss])  # (n, n_y + n_g + n_h)
        q_rows = np.array([q_start[id(s)] for s in ss])
        return {"ll": ll, "fun": BufferedFunction(fun.map(n)), "n": n, "out": out_pos,
                "y": out_pos[:, :n_y], "lam": out_pos[:, n_y:n_y + n_g],
                "nu": out_pos[:, n_y + n_g:], "q": q_rows[:, None] + np.arange(ll.n_p)[None, :],
                "K": int(out_pos.shape[1])}

    def _ift(self, grp: dict, w: np.ndarray, qvec: np.ndarray, opts: ImplicitOptions
             ) -> np.ndarray:
        """dY/dq per instance of a group, (n, K, n_p), by the IFT on the active sets."""
        ll, n = grp["ll"], grp["n"]
        n_y, n_g, n_h, n_p = ll.n_y, ll.n_g, ll.n_h, ll.n_p
        Y, Lam, Nu = w[grp["y"]], w[grp["lam"]], w[grp["nu"]]
        Q = qvec[grp["q"]]
        # the mapped function takes the instances as columns (CCS: column-major flat)
        H, Jg, Jh, Lq, gq, hq = grp["fun"](Y.ravel(), Q.ravel(), Lam.ravel(), Nu.ravel())
        H = H.reshape(n, n_y, n_y).transpose(0, 2, 1)
        Jg = Jg.reshape(n, n_y, n_g).transpose(0, 2, 1)
        Jh = Jh.reshape(n, n_y, n_h).transpose(0, 2, 1)
        Lq = Lq.reshape(n, n_p, n_y).transpose(0, 2, 1)
        gq = gq.reshape(n, n_p, n_g).transpose(0, 2, 1)
        hq = hq.reshape(n, n_p, n_h).transpose(0, 2, 1)
        scale = np.maximum(1.0, np.max(np.abs(Lam), axis=1, initial=0.0))
        act = (Lam > opts.active_tol * scale[:, None]).astype(float)  # (n, n_g)
        K = grp["K"]
        M = np.zeros((n, K, K))
        M[:, :n_y, :n_y] = H
        M[:, :n_y, n_y:n_y + n_g] = np.swapaxes(Jg, 1, 2) * act[:, None, :]
        M[:, :n_y, n_y + n_g:] = np.swapaxes(Jh, 1, 2)
        M[:, n_y:n_y + n_g, :n_y] = Jg * act[:, :, None]
        idx = np.arange(n_g)
        M[:, n_y + idx, n_y + idx] = 1.0 - act
        M[:, n_y + n_g:, :n_y] = Jh
        rhs = -np.concatenate([Lq, gq * act[:, :, None], hq], axis=1)
        try:
            return np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:
            # a degenerate active set (dependent rows): the least-squares solution per instance
            return np.stack([np.linalg.lstsq(M[i], rhs[i], rcond=None)[0] for i in range(n)])

    def derivatives(self, w: np.ndarray, p: np.ndarray, opts: ImplicitOptions,
                    lam: np.ndarray | None = None, *, hessian: bool = True) -> dict:
        """Objective, constraints and their reduced derivatives at a completed point w:
        ``grad`` (n_u), ``J`` (n_c, n_u), the Gauss-Newton Hessian ``H`` = W_h^T H_f W_h with
        W_h the total derivatives of the entries of w the objective curves (``Hw``: H_f
        there)."""
        f, c, qvec, jdef, jq, jc, jf, hf = self._derivs(w, p)
        parts = [jdef, jq, jc, jf]
        for kg in self._kernel_groups:
            a = kg["const"](p)[0] + np.where(kg["used"], kg["coef"] * w[np.maximum(kg["var"],
                                                                                   0)], 0.0)
            parts.append(kg["jac"](a)[0] * kg["scale"])
        for grp in self._sens:
            parts.append(self._ift(grp, w, qvec, opts).ravel())
        values = np.concatenate(parts)
        n_u, cu = self.n_u, self._chain_u
        Z = np.zeros((self._n_nodes, cu.size))
        Z[cu, np.arange(cu.size)] = 1.0
        for src, vi, targets, starts, _ in self._levels:
            Z[targets] = np.add.reduceat(values[vi, None] * Z[src], starts, axis=0)
        F = np.zeros((self.n_c + 1, n_u))
        r, sc, vi = self._final_direct
        np.add.at(F, (r, sc), values[vi])
        r, sc, vi = self._final_chain
        if r.size and cu.size:
            G = np.zeros((self.n_c + 1, cu.size))
            np.add.at(G, r, values[vi, None] * Z[sc])
            F[:, cu] += G
        hv = self._hess_vars
        Wh = np.zeros((hv.size, n_u))
        rows_u, u_of = self._hess_u
        Wh[rows_u, u_of] = 1.0
        if cu.size:
            Wh[np.ix_(self._hess_chain, cu)] = Z[self._hess_nodes[self._hess_chain]]
        Hs = np.zeros((hv.size, hv.size))
        Hs[self._hess_rc] = hf
        out = {"f": float(f[0]), "c": c.copy(), "grad": F[-1].copy(), "H": Wh.T @ Hs @ Wh,
               "Hw": Hs, "J": F[:-1].copy()}
        if opts.hessian == "second_order":
            lam = np.zeros(self.n_c) if lam is None else lam
            out["H_gn"] = out["H"]
            if hessian:
                out["H"] = self._second_order(w, p, values, Z, lam)
            else:  # computed when a QP needs it (not for the convergence test)
                out["H"] = None
                out["pending"] = (w.copy(), p, values, Z, lam.copy())
        return out

    def _second_order(self, w, p, values, Z, lam) -> np.ndarray:
        """W^T (sum_i abar_i hess phi_i) W, eigenvalues clipped at 0 (see `ImplicitOptions`)."""
        if self._second is None:
            self._build_second_order()
        so, n_u, cu = self._second, self.n_u, self._chain_u
        # adjoints: abar_i = d(F + lam^T c) / d node_i, one reverse sweep over the graph
        abar = np.zeros(self._n_nodes)
        if self.n_c:
            abar[self._c_nodes] = lam
        abar[self._f_node] = 1.0
        ft, fs, fv = self._final_edges
        np.add.at(abar, fs, values[fv] * abar[ft])
        for src, vi, _, _, t_edges in reversed(self._levels):
            np.add.at(abar, src, values[vi] * abar[t_edges])
        hnz = so["fun"](w, p, abar[self._def_nodes], abar[self._q_nodes],
                        lam if self.n_c else np.zeros(0))[0]
        rows, cols, vals = [so["rows"]], [so["cols"]], [hnz]
        for kg in self._kernel_groups:
            a = kg["const"](p)[0] + np.where(kg["used"], kg["coef"] * w[np.maximum(kg["var"],
                                                                                   0)], 0.0)
            lk = abar[self._node_of_w[kg["outs"]]]
            h = kg["hess_map"](a, lk)[0]
            r, c_, scale = kg["h_idx"]
            rows.append(r)
            cols.append(c_)
            vals.append(h[kg["h_take"]] * scale)
        r, c_, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        # dw/du on the rows the Hessian touches
        sup = so["support"]
        W = np.zeros((sup.size, n_u))
        nodes = self._node_of_w[sup]
        is_u = nodes < n_u
        W[np.flatnonzero(is_u), nodes[is_u]] = 1.0
        if cu.size:
            W[np.ix_(np.flatnonzero(~is_u), cu)] = Z[nodes[~is_u]]
        # sparse (the support is large at long horizons): duplicates are summed by scipy
        Hm = sp.csr_matrix((v, (so["local"][r], so["local"][c_])), shape=(sup.size, sup.size))
        Hr = W.T @ (Hm @ W)
        Hr = 0.5 * (Hr + Hr.T)
        ev, V = np.linalg.eigh(Hr)
        return (V * np.maximum(ev, 0.0)) @ V.T

    def _build_second_order(self) -> None:
        sym = self._sym
        w, P = sym["w"], sym["p"]
        a_def = ca.SX.sym("a_def", sym["e_def"].numel())
        a_q = ca.SX.sym("a_q", sym["e_q"].numel())
        a_c = ca.SX.sym("a_c", sym["c"].numel())
        ell = sym["f"]
        for a, e in ((a_def, sym["e_def"]), (a_q, sym["e_q"]), (a_c, sym["c"])):
            if e.numel():
                ell = ell + ca.dot(a, e)
        H = ca.hessian(ell, w)[0]
        r, ci, _ = _csc(H.sparsity())
        rows, cols = [r], [np.repeat(np.arange(self.n_w), np.diff(ci))]
        fun = ca.Function(casadi_name(self.problem.name, "implicit_hessian"),
                          [w, P, a_def, a_q, a_c],
                          [ca.sparsity_cast(H, ca.Sparsity.dense(H.nnz(), 1))])
        for kg in self._kernel_groups:
            m, n_a = kg["m"], kg["n_a"]
            sp_ = kg["hess_sp"]
            hr, hci = np.array(sp_.row()), np.array(sp_.colind())
            hc = np.repeat(np.arange(n_a), np.diff(hci))
            nnz = hr.size
            # instance k's triu entry (hr, hc) at k nnz + j of the mapped output; both
            # arguments must be variables; off-diagonal entries count twice (symmetric)
            k = np.repeat(np.arange(m), nnz)
            e1, e2 = np.tile(hr, m) + k * n_a, np.tile(hc, m) + k * n_a
            ok = (kg["var"][e1] >= 0) & (kg["var"][e2] >= 0)
            take = np.flatnonzero(ok)
            v1, v2 = kg["var"][e1[take]], kg["var"][e2[take]]
            sc = kg["coef"][e1[take]] * kg["coef"][e2[take]]
            off = e1[take] != e2[take]
            kg["h_take"] = np.concatenate([take, take[off]])
            kg["h_idx"] = (np.concatenate([v1, v2[off]]), np.concatenate([v2, v1[off]]),
                           np.concatenate([sc, sc[off]]))
            kg["hess_map"] = BufferedFunction(kg["hess"].map(m))
            rows.append(kg["h_idx"][0])
            cols.append(kg["h_idx"][1])
        support = np.unique(np.concatenate(rows + cols))
        local = np.full(self.n_w, -1)
        local[support] = np.arange(support.size)
        self._second = {"fun": BufferedFunction(fun), "rows": rows[0], "cols": cols[0],
                        "support": support, "local": local}

    def _build_kkt_residual(self, w: ca.SX, P: ca.SX) -> BufferedFunction:
        """max over instances of the lower levels' KKT residual at w."""
        parts = []
        for h in self.problem.lower_levels:
            parts.append(self.problem.kkt(h.lower_level).residual(h.y, h.parameters, h.lam,
                                                                  h.nu))
        e = ca.mmax(ca.vertcat(*parts)) if parts else ca.SX(0.0)
        return BufferedFunction(ca.Function(casadi_name(self.problem.name, "implicit_kkt"),
                                            [w, P], [e]))

    # --- solve --------------------------------------------------------------------------------
    def _violation(self, c: np.ndarray) -> np.ndarray:
        return np.maximum(self.lbc - c, 0.0) + np.maximum(c - self.ubc, 0.0)

    def _convex(self, Hs: np.ndarray) -> bool:
        if self._hess_const and self._hess_ok is not None:
            return self._hess_ok
        if not Hs.size:
            ok = True
        else:
            B = 0.5 * (Hs + Hs.T)
            ev = np.linalg.eigvalsh(B)
            ok = bool(ev[0] >= -1e-9 * max(1.0, float(np.max(np.abs(ev)))))
        if self._hess_const:
            self._hess_ok = ok
        return ok

    def _qp(self, d: dict, H: np.ndarray, u: np.ndarray, opts: ImplicitOptions):
        n = self.n_u
        H = H + opts.regularization * np.eye(n)
        H = 0.5 * (H + H.T)
        J, c = d["J"], d["c"]
        qp = piqp.DenseSolver()
        qp.settings.verbose = False
        qp.settings.eps_abs = opts.qp_tol
        qp.settings.eps_rel = 0.0
        Aeq = J[self.eq] if self.eq.size else None
        beq = (self.lbc[self.eq] - c[self.eq]) if self.eq.size else None
        G = J[self.ineq] if self.ineq.size else None
        hl = (self.lbc[self.ineq] - c[self.ineq]) if self.ineq.size else None
        hu = (self.ubc[self.ineq] - c[self.ineq]) if self.ineq.size else None
        # the objective scaled to a unit gradient: piqp's tolerance is absolute, and near a
        # flat optimum (merging, gradient 5e-5) its unscaled answer was worse than d = 0;
        # the step is unchanged, the multipliers scale back
        scale = 1.0 / min(max(float(np.max(np.abs(d["grad"]), initial=0.0)), 1e-8), 1e8)
        qp.setup(H * scale, d["grad"] * scale, Aeq, beq, G, hl, hu, self.lbu - u,
                 self.ubu - u)
        status = qp.solve()
        r = qp.result
        lam = np.zeros(self.n_c)
        if self.eq.size:
            lam[self.eq] = r.y
        if self.ineq.size:
            lam[self.ineq] = r.z_u - r.z_l
        return (str(status).endswith("SOLVED"), np.array(r.x), lam / scale,
                np.array(r.z_bu - r.z_bl) / scale, int(r.info.iter))

    def _stationary(self, d: dict, H: np.ndarray, step: np.ndarray, lam: np.ndarray,
                    lam_x: np.ndarray, r_p: float, opts: ImplicitOptions) -> bool:
        """Is the current point a KKT point with the QP's multipliers? The QP's stationarity
        gives grad + J^T lam + lam_x = -(H + reg I) step there, and its complementarity holds
        at the linearised constraints, off by J step at the current point: both (scaled as
        the dual residual) within dual_tol, and the primal residual within tol."""
        if r_p > opts.tol:
            return False
        Hd = H @ step + opts.regularization * step
        n = lam.size + lam_x.size
        s_d = max(1.0, (float(np.sum(np.abs(lam))) + float(np.sum(np.abs(lam_x))))
                  / max(n, 1) / 100.0)
        comp = float(np.max(np.abs(lam) * np.abs(d["J"] @ step), initial=0.0)) if lam.size \
            else 0.0
        comp = max(comp, float(np.max(np.abs(lam_x) * np.abs(step), initial=0.0)))
        return max(float(np.max(np.abs(Hd), initial=0.0)), comp) / s_d <= opts.dual_tol

    def _dual_residual(self, d: dict, lam: np.ndarray, lam_x: np.ndarray) -> float:
        r = d["grad"] + (d["J"].T @ lam if self.n_c else 0.0) + lam_x
        n = lam.size + lam_x.size
        s_d = max(1.0, (float(np.sum(np.abs(lam))) + float(np.sum(np.abs(lam_x))))
                  / max(n, 1) / 100.0)
        return float(np.max(np.abs(r), initial=0.0)) / s_d

    def solve(self, parameter_values: object = None, w0: np.ndarray | dict | None = None, *,
              warm: Any = None, options: ImplicitOptions | None = None,
              deadline: float | None = None):
        """Reduced SQP iterations at `parameter_values` (default: the declared values) from the
        free variables of `w0` (a decision vector, or a dict for `initial_guess`), of `warm`'s
        answer (a `BilevelResult`), or of the declared initial guess; everything else of w0 is
        recomputed by the forward pass. Returns a `BilevelResult` (read it by expression);
        ``mpcc_result.stats`` holds the iterations, residuals and the time split."""
        from .bilevel_solver import BilevelResult, certify_point, lower_level_arguments
        from .mpcc_solver import MPCCResult

        prob = self.problem
        opts = options or self.options
        if not isinstance(opts, ImplicitOptions):
            raise OptionError(f"{prob.name}: options must be ImplicitOptions, got "
                              f"{type(opts).__name__}")
        t0 = time.perf_counter()
        p = prob.p0 if parameter_values is None else finite_vector(
            parameter_values, self.n_p, f"{prob.name}: parameter_values")
        p = np.asarray(p, dtype=float).ravel()
        if warm is not None and w0 is not None:
            raise OptionError(f"{prob.name}: give w0 or warm, not both")
        if warm is not None:
            w0 = np.asarray(warm.w, dtype=float)
        if isinstance(w0, dict):
            w0 = prob.initial_guess(w0)
        w0 = prob.initial_guess() if w0 is None else finite_vector(w0, self.n_w,
                                                                   f"{prob.name}: w0")
        u = np.clip(np.asarray(w0, dtype=float)[self.u_pos], self.lbu, self.ubu)
        times = {"forward_s": 0.0, "lower_level_s": 0.0, "derivatives_s": 0.0, "qp_s": 0.0}

        def complete(u):
            t = time.perf_counter()
            w, info = self.forward(u, p)
            times["forward_s"] += time.perf_counter() - t
            times["lower_level_s"] += info["lower_level_s"]
            return w, info["converged"]

        def derivs(w, lam=None):
            t = time.perf_counter()
            d = self.derivatives(w, p, opts, lam, hessian=False)
            times["derivatives_s"] += time.perf_counter() - t
            return d

        w, ll_ok = complete(u)
        d = derivs(w)
        lam, lam_x = np.zeros(self.n_c), np.zeros(self.n_u)
        r_p = max(float(np.max(self._violation(d["c"]), initial=0.0)), 0.0)
        r_d = self._dual_residual(d, lam, lam_x)
        status, it, backtracks, qp_it, mu = "max_iter", 0, 0, 0, 0.0
        converged = False
        history: list[dict[str, float]] = []
        while it < opts.max_iter:
            if deadline is not None and it and time.perf_counter() > deadline:
                status = "deadline"
                break
            if not ll_ok:
                status = "lower_level_failed"
                break
            if not self._convex(d["Hw"]):
                status = "nonconvex"
                break
            it += 1
            if d["H"] is None:
                t = time.perf_counter()
                d["H"] = self._second_order(*d.pop("pending"))
                times["derivatives_s"] += time.perf_counter() - t
            # the QP step with the configured Hessian; if its line search fails, once more
            # with the Gauss-Newton Hessian (the second-order model can be wrong where a lower
            # level's active set switches along the step)
            hessians = [d["H"]] + ([d["H_gn"]] if "H_gn" in d else [])
            ok = accepted = False
            for H in hessians:
                t = time.perf_counter()
                ok, step, lam_qp, lam_x_qp, n_qp = self._qp(d, H, u, opts)
                times["qp_s"] += time.perf_counter() - t
                qp_it += n_qp
                if not ok or not np.all(np.isfinite(step)):
                    status = "qp_failed"
                    continue
                if ll_ok and self._stationary(d, H, step, lam_qp, lam_x_qp, r_p, opts):
                    # the current point is a KKT point with the QP's multipliers (up to the
                    # step's size): converged without stepping; this also ends calls whose
                    # remaining decrease is below the forward pass's rounding
                    lam, lam_x = lam_qp, lam_x_qp
                    r_d = self._dual_residual(d, lam, lam_x)
                    converged, status = True, "converged"
                    break
                alpha, accepted = 1.0, True
                viol = float(np.sum(self._violation(d["c"])))
                if opts.line_search:
                    mu = max(mu, 1.1 * float(np.max(np.abs(lam_qp), initial=0.0)))
                    phi = d["f"] + mu * viol
                    slope = float(d["grad"] @ step) - mu * viol
                    accepted = False
                    for _ in range(int(opts.max_backtracks) + 1):
                        u_t = np.clip(u + alpha * step, self.lbu, self.ubu)
                        w_t, ok_t = complete(u_t)
                        f_t, c_t = (a.copy() for a in self._values(w_t, p))
                        phi_t = float(f_t[0]) + mu * float(np.sum(self._violation(c_t)))
                        if ok_t and np.isfinite(phi_t) and (
                                phi_t <= phi + opts.armijo * alpha * min(slope, 0.0)):
                            accepted = True
                            break
                        alpha *= 0.5
                        backtracks += 1
                    if not accepted:
                        status = "line_search_failed"
                        continue
                    u, w, ll_ok = u_t, w_t, ok_t
                else:
                    u = np.clip(u + step, self.lbu, self.ubu)
                    w, ll_ok = complete(u)
                break
            if converged or not accepted or not ok:
                break
            status = "max_iter"
            lam = (1 - alpha) * lam + alpha * lam_qp
            lam_x = (1 - alpha) * lam_x + alpha * lam_x_qp
            d = derivs(w, lam)
            r_p = float(np.max(self._violation(d["c"]), initial=0.0))
            r_d = self._dual_residual(d, lam, lam_x)
            history.append({"alpha": alpha, "primal_residual": r_p, "dual_residual": r_d,
                            "objective": d["f"]})
            if ll_ok and r_p <= opts.tol and r_d <= opts.dual_tol:
                converged, status = True, "converged"
                break
        a = self.mpcc.assess(w, p)
        total = time.perf_counter() - t0
        stats = {"iterations": it, "converged": converged, "status": status,
                 "primal_residual": r_p, "dual_residual": r_d, "backtracks": backtracks,
                 "qp_iterations": qp_it, "lower_levels_solved": bool(ll_ok),
                 "lower_level_kkt": float(self._kkt_residual(w, p)[0][0]), **times,
                 "total_s": total, "history": history}
        stats["overhead_s"] = max(0.0, total - times["forward_s"] - times["derivatives_s"]
                                  - times["qp_s"])
        res = MPCCResult(w=w, objective=a.objective, status="solved" if converged else
                         "not_converged", success=converged, iterations=it, wall_time_s=total,
                         complementarity_residual=a.complementarity,
                         constraint_violation=a.violation, strategy="implicit", nlp="implicit",
                         x=u.copy(), lam_x=lam_x, lam_g=lam, nlp_status=status, stats=stats)
        if self.certify and self._ll_args is None:
            self._ll_args = lower_level_arguments(prob)
        cert = certify_point(prob, w, p, res, ll_args=self._ll_args) if self.certify else None
        return BilevelResult(prob, res, p, cert)
