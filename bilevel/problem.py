"""A bilevel problem: an upper level with any number of attached convex lower levels.

    min_{x, y_k}  F(x, y, lam)  s.t.  lb <= c(x, y, lam; p) <= ub,  lbx <= x <= ubx,
                  y_k in argmin { f_k(y, q_k) : g_k(y, q_k) <= 0, h_k(y, q_k) = 0 },
                  q_k = Q_k(x, y)

Each lower level is attached with an expression of upper-level quantities as its parameters; its
variables y_k and multipliers (lam_k, nu_k) become symbols the upper level may use (as
BilevelJuMP's `DualOf`). `to_mpcc()` replaces every lower level by its KKT system, derived once per
distinct lower level and applied to each instance's arguments, which keeps building N x T
instances cheap.

MPC problems declare their stage structure: inside ``with prob.stage(t):`` (or with
``stage=t``) variables, constraints, kernels and lower-level instances belong to step t;
everything else is global. `to_mpcc()` writes it as the MPCC's `bilevel.stages.StageMap`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .errors import DeclarationError
from .kernels import KernelRows, check_kernel_function
from .kkt import KKTSystem, derive_kkt
from .lower_level import ConvexLowerLevel
from .mpcc import MPCC
from .stages import GLOBAL, StageMap, first_coupling_violation, stage_value
from .symbols import (
    ExprLike,
    SymbolIndex,
    as_bounds,
    as_expression_vector,
    as_symbol_vector,
    finite_vector,
)


@dataclass
class LowerLevelHandle:
    """One attached instance of a lower level: its symbols in the upper level."""

    name: str
    lower_level: ConvexLowerLevel
    parameters: ca.SX  # expression of upper-level quantities, size n_p
    y: ca.SX  # the instance's variables (upper-level decision variables)
    lam: ca.SX  # inequality multipliers (>= 0), one per row of g
    nu: ca.SX  # equality multipliers (free), one per row of h
    y_init: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stage: int | None = None  # its y, lam, nu, KKT rows and pairs belong to this stage

    def dual(self, constraint: str | int) -> ca.SX:
        """The multiplier of a named (or indexed) lower-level constraint, like `DualOf`."""
        ll = self.lower_level
        if isinstance(constraint, int):
            if not 0 <= constraint < ll.n_g:
                raise DeclarationError(f"{self.name}: no inequality with index {constraint}")
            return self.lam[constraint]
        if constraint in ll.inequality_names:
            return self.lam[ll.inequality_names.index(constraint)]
        if constraint in ll.equality_names:
            return self.nu[ll.equality_names.index(constraint)]
        raise DeclarationError(
            f"{self.name}: no constraint named {constraint!r}; known: "
            f"{ll.inequality_names + ll.equality_names}"
        )


@dataclass(frozen=True)
class Definition:
    """Upper-level variables defined explicitly, ``variables == expression`` (see
    `BilevelProblem.define`): their positions in x and the constraint block of the rows."""

    name: str
    variables: ca.SX
    expression: ca.SX
    positions: np.ndarray  # in the decision vector w (all < n_x)
    block: int  # index of the constraint block holding the rows variables - expression
    kernel: KernelRows | None = None  # the kernel whose outputs these are (`kernel`)


class BilevelProblem:
    """Upper level (variables, objective, constraints, parameters) plus lower levels.

    Build it incrementally (`variable`, `parameter`, `minimize`, `subject_to`,
    `add_lower_level`) or pass `upper_variables`, `objective` and `constraints` at once.
    """

    def __init__(
        self,
        upper_variables: ca.SX | None = None,
        objective: ExprLike | None = None,
        constraints: list[ExprLike] | None = None,
        *,
        parameters: ca.SX | None = None,
        lbx: object = None,
        ubx: object = None,
        x0: object = None,
        parameter_values: object = None,
        name: str = "bilevel",
    ) -> None:
        self.name = name
        self._x: list[ca.SX] = []
        self._lbx: list[np.ndarray] = []
        self._ubx: list[np.ndarray] = []
        self._x0: list[np.ndarray] = []
        self._p: list[ca.SX] = []
        self._p0: list[np.ndarray] = []
        self._objective: ca.SX = ca.SX(0.0)
        self._cons: list[ca.SX] = []
        self._lbc: list[np.ndarray] = []
        self._ubc: list[np.ndarray] = []
        self._con_names: list[str] = []
        self.lower_levels: list[LowerLevelHandle] = []
        self._kkt_cache: dict[int, KKTSystem] = {}
        self._named: dict[str, ca.SX] = {}  # variables declared with `variable(name, ...)`
        self._kernels: list[KernelRows] = []
        self._index: SymbolIndex | None = None  # of decision_vector(), rebuilt after additions
        self._x_stage: list[int | None] = []  # per block of _x
        self._con_stage: list[int | None] = []  # per block of _cons
        self._stage: int | None = None  # the stage of the enclosing `with stage(t)` block
        # explicit definitions (`define`, kernel outputs) and lower-level instances in
        # declaration order: the order in which the implicit strategy eliminates them
        self._definitions: list[Definition] = []
        self._eliminations: list[tuple[str, int]] = []  # ("define" | "lower_level", index)
        if upper_variables is not None:
            x = as_symbol_vector(upper_variables, f"{name}: upper_variables")
            self._add_variable_symbols(x, lbx, ubx, x0, "upper_variables")
        if parameters is not None:
            p = as_symbol_vector(parameters, f"{name}: parameters")
            self._p.append(p)
            what = f"{name}: parameter_values"
            self._p0.append(finite_vector(as_bounds(parameter_values, p.numel(), 0.0, what),
                                          p.numel(), what))
        if objective is not None:
            self.minimize(objective)
        for c in constraints or []:
            self.subject_to(c)

    # --- stages -------------------------------------------------------------------------------
    @contextmanager
    def stage(self, t: int) -> Iterator[int]:
        """Declarations inside ``with prob.stage(t):`` belong to stage t (an integer >= 0):
        variables, constraints, kernels and lower-level instances (with their multipliers, KKT
        rows and complementarity pairs). Outside any block they are global. Blocks of another
        stage do not nest."""
        t = stage_value(t, f"{self.name}: stage")
        if t is None:
            raise DeclarationError(f"{self.name}: stage(None) is not a stage; declare global "
                                   "entries outside any stage block")
        if self._stage is not None and self._stage != t:
            raise DeclarationError(f"{self.name}: stage({t}) inside stage({self._stage}); "
                                   "stage blocks do not nest")
        outer, self._stage = self._stage, t
        try:
            yield t
        finally:
            self._stage = outer

    def _declared_stage(self, stage: object, what: str) -> int | None:
        """The stage of a declaration: its `stage=` keyword, else the enclosing block's."""
        t = stage_value(stage, f"{self.name}: stage of {what}")
        if t is not None and self._stage is not None and t != self._stage:
            raise DeclarationError(f"{self.name}: {what} declared with stage={t} inside "
                                   f"stage({self._stage})")
        return self._stage if t is None else t

    # --- declaration --------------------------------------------------------------------------
    def _add_variable_symbols(
        self, x: ca.SX, lb: object, ub: object, init: object, label: str | None = None,
        stage: int | None = None,
    ) -> None:
        n = int(x.numel())
        self._index = None
        label = str(x) if label is None else label
        self._x.append(x)
        self._x_stage.append(stage)
        self._lbx.append(as_bounds(lb, n, -np.inf, f"{self.name}: lower bound of {label}"))
        self._ubx.append(as_bounds(ub, n, np.inf, f"{self.name}: upper bound of {label}"))
        what = f"{self.name}: initial value of {label}"
        self._x0.append(finite_vector(as_bounds(init, n, 0.0, what), n, what))
        bad = np.flatnonzero(self._lbx[-1] > self._ubx[-1])
        if bad.size:
            i = int(bad[0])
            raise DeclarationError(
                f"{self.name}: lower bound {self._lbx[-1][i]} exceeds upper bound "
                f"{self._ubx[-1][i]} for {label}[{i}]"
            )

    def variable(
        self, name: str, size: int = 1, lb: object = None, ub: object = None, init: object = None,
        *, stage: int | None = None,
    ) -> ca.SX:
        """A new upper-level decision variable (SX column of `size`), of `stage` (default: the
        enclosing `stage` block's, else global)."""
        t = self._declared_stage(stage, f"variable {name!r}")
        x = ca.SX.sym(str(name), _size(size, f"{self.name}: size of variable {name!r}"))
        self._add_variable_symbols(x, lb, ub, init, str(name), t)
        self._named[name] = x
        return x

    def parameter(self, name: str, size: int = 1, value: object = None) -> ca.SX:
        """A parameter that can change between solves (e.g. an MPC's initial state)."""
        n = _size(size, f"{self.name}: size of parameter {name!r}")
        p = ca.SX.sym(str(name), n)
        what = f"{self.name}: value of parameter {name}"
        self._p0.append(finite_vector(as_bounds(value, n, 0.0, what), n, what))
        self._p.append(p)
        return p

    def minimize(self, objective: ExprLike) -> None:
        f = as_expression_vector(objective, f"{self.name}: objective")
        if f.numel() != 1:
            raise DeclarationError(f"{self.name}: objective must be scalar, got shape {f.shape}")
        self._objective = f

    def subject_to(
        self, expr: ExprLike, lb: object = -np.inf, ub: object = 0.0, name: str | None = None,
        *, stage: int | None = None,
    ) -> None:
        """Upper-level constraint lb <= expr <= ub (by default expr <= 0), of `stage` (default:
        the enclosing `stage` block's, else global)."""
        c = as_expression_vector(expr, f"{self.name}: constraint")
        n = int(c.numel())
        label = name or f"c{len(self._cons)}"
        t = self._declared_stage(stage, f"constraint {label!r}")
        lo = as_bounds(lb, n, -np.inf, f"{self.name}: lower bound of constraint {label}")
        hi = as_bounds(ub, n, np.inf, f"{self.name}: upper bound of constraint {label}")
        if np.any(lo > hi):
            raise DeclarationError(f"{self.name}: constraint {label} has lb > ub")
        self._cons.append(c)
        self._con_stage.append(t)
        self._lbc.append(lo)
        self._ubc.append(hi)
        self._con_names.append(label)

    def equal(self, expr: ExprLike, value: object = 0.0, name: str | None = None, *,
              stage: int | None = None) -> None:
        """Upper-level equality expr == value (`stage` as in `subject_to`)."""
        self.subject_to(expr, value, value, name, stage=stage)

    def define(self, var: ca.SX, expr: ExprLike, name: str | None = None, *,
               stage: int | None = None) -> None:
        """Declare the upper-level variables ``var`` as explicitly defined by ``expr`` (lifted
        variables, e.g. the states of a multiple-shooting rollout): ``var == expr``.

        For every strategy this is exactly ``equal(var - expr, name=name, stage=stage)`` (the
        same rows in the same place), so nothing changes there. The implicit strategy
        (`bilevel.ImplicitSolver`) instead eliminates ``var`` by evaluating ``expr`` forward,
        in declaration order; ``expr`` may use parameters, free variables and whatever was
        defined or solved (lower levels) before this call, never ``var`` itself or a later
        definition (checked when an implicit solver is built). Each entry of ``var`` must be
        one upper-level variable (declared with `variable`, any slice) defined at most once.
        """
        label = name or f"c{len(self._cons)}"
        v = as_expression_vector(var, f"{self.name}: define {label!r} variable")
        e = as_expression_vector(expr, f"{self.name}: define {label!r} expression")
        if v.numel() == 0:
            raise DeclarationError(f"{self.name}: define {label!r} has no variables")
        if e.numel() != v.numel():
            raise DeclarationError(
                f"{self.name}: define {label!r}: {v.numel()} variables but the expression has "
                f"{e.numel()} entries")
        n_x = int(self.x.numel())
        try:
            pos = self.index_of(v)
        except DeclarationError as exc:
            raise DeclarationError(
                f"{self.name}: define {label!r}: every entry must be an upper-level variable "
                f"({exc})") from None
        if np.any(pos >= n_x):
            k = int(np.flatnonzero(pos >= n_x)[0])
            raise DeclarationError(
                f"{self.name}: define {label!r}: {v[k]} is a lower-level symbol; only "
                "upper-level variables can be defined")
        if len(set(pos.tolist())) != pos.size:
            raise DeclarationError(f"{self.name}: define {label!r} repeats a variable")
        taken = {int(i): d.name for d in self._definitions for i in d.positions}
        for k, i in enumerate(pos.tolist()):
            if i in taken:
                raise DeclarationError(
                    f"{self.name}: define {label!r}: {v[k]} is already defined by "
                    f"{taken[i]!r}")
        self.equal(v - e, name=name, stage=stage)
        self._add_definition(Definition(label, v, e, pos, len(self._cons) - 1))

    def _add_definition(self, d: Definition) -> None:
        self._eliminations.append(("define", len(self._definitions)))
        self._definitions.append(d)

    @property
    def definitions(self) -> list[Definition]:
        """The explicit definitions (`define`, and every kernel's outputs), in order."""
        return list(self._definitions)

    @property
    def eliminations(self) -> list[tuple[str, int]]:
        """Definitions and lower-level instances in declaration order: ``("define", i)``
        (index into `definitions`) or ``("lower_level", k)`` (into `lower_levels`)."""
        return list(self._eliminations)

    @property
    def constraint_blocks(self) -> list[tuple[str, ca.SX, np.ndarray, np.ndarray]]:
        """The upper-level constraint blocks in row order: (name, expression, lb, ub)."""
        return [(n, c, lo, hi) for n, c, lo, hi in zip(self._con_names, self._cons, self._lbc,
                                                       self._ubc, strict=True)]

    def variable_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lbx, ubx) of the upper-level variables x (the first entries of w)."""
        if not self._lbx:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(self._lbx), np.concatenate(self._ubx)

    def kernel(self, fun: ca.Function, arguments: Sequence[ExprLike], name: str, *,
               stage: int | None = None) -> list[ca.SX]:
        """Evaluate ``fun`` at each argument column as lifted variables (see
        `bilevel.kernels`): returns ``z_k`` (n_o-vectors) with rows ``z_k = fun(a_k)``.

        Each argument entry must be one decision variable (times a constant) or an expression
        of parameters only; lift anything else to a variable first. Solvers that know kernels
        differentiate ``fun`` once for all k instead of expanding every copy. The outputs and
        rows belong to `stage` (as in `variable`).
        """
        check_kernel_function(fun, name)
        t = self._declared_stage(stage, f"kernel {name!r}")
        n_a, n_o = int(fun.nnz_in(0)), int(fun.nnz_out(0))
        cols = [as_expression_vector(a, f"{self.name}: kernel {name!r} argument") for a in
                arguments]
        for k, a in enumerate(cols):
            if a.numel() != n_a:
                raise DeclarationError(
                    f"{self.name}: kernel {name!r} argument {k} has {a.numel()} entries, "
                    f"{fun.name()} takes {n_a}"
                )
        if not cols:
            raise DeclarationError(f"{self.name}: kernel {name!r} needs at least one argument")
        if name in self._named or any(k.name == name for k in self._kernels):
            raise DeclarationError(f"{self.name}: the name {name!r} is taken")
        z = self.variable(name, n_o * len(cols), stage=t)
        row = sum(int(c.numel()) for c in self._cons)
        out = int(self.x.numel()) - n_o * len(cols)
        rows = [z[k * n_o:(k + 1) * n_o] - fun(a) for k, a in enumerate(cols)]
        self.equal(ca.vertcat(*rows), name=name, stage=t)
        self._kernels.append(KernelRows(name, fun, ca.horzcat(*cols), out, row))
        # the outputs are explicit definitions z_k = fun(a_k) (same rows): the implicit
        # strategy evaluates them forward
        self._add_definition(Definition(name, z, ca.vertcat(*[fun(a) for a in cols]),
                                        np.arange(out, out + n_o * len(cols)),
                                        len(self._cons) - 1, self._kernels[-1]))
        return [z[k * n_o:(k + 1) * n_o] for k in range(len(cols))]

    def add_lower_level(
        self,
        lower_level: ConvexLowerLevel,
        parameters: ExprLike | None = None,
        *,
        name: str | None = None,
        y_init: object = None,
        stage: int | None = None,
    ) -> LowerLevelHandle:
        """Attach an instance of `lower_level` with `parameters` (expression, size n_p); its
        variables, multipliers, KKT rows and pairs belong to `stage` (as in `variable`)."""
        if not isinstance(lower_level, ConvexLowerLevel):
            raise DeclarationError(
                f"{self.name}: add_lower_level expects a ConvexLowerLevel, "
                f"got {type(lower_level).__name__}"
            )
        ll = lower_level
        label = name or f"{ll.name}_{len(self.lower_levels)}"
        t = self._declared_stage(stage, f"lower level {label!r}")
        if any(h.name == label for h in self.lower_levels):
            raise DeclarationError(f"{self.name}: a lower level named {label!r} exists already")
        q = as_expression_vector(parameters, f"{self.name}: parameters of {label}")
        if q.numel() != ll.n_p:
            raise DeclarationError(
                f"{self.name}: lower level {label!r} takes {ll.n_p} parameters, got {q.numel()}"
            )
        handle = LowerLevelHandle(
            name=label,
            lower_level=ll,
            parameters=q,
            y=ca.SX.sym(f"{label}.y", ll.n_y),
            lam=ca.SX.sym(f"{label}.lam", ll.n_g),
            nu=ca.SX.sym(f"{label}.nu", ll.n_h),
            y_init=as_bounds(y_init, ll.n_y, 0.0, f"{self.name}: y_init of {label}"),
            stage=t,
        )
        self._eliminations.append(("lower_level", len(self.lower_levels)))
        self.lower_levels.append(handle)
        self._index = None
        return handle

    def kkt(self, lower_level: ConvexLowerLevel) -> KKTSystem:
        """The KKT system of a lower level, derived once and cached."""
        key = id(lower_level)
        if key not in self._kkt_cache:
            self._kkt_cache[key] = derive_kkt(lower_level)
        return self._kkt_cache[key]

    # --- views --------------------------------------------------------------------------------
    @property
    def x(self) -> ca.SX:
        return ca.vertcat(*self._x) if self._x else ca.SX(0, 1)

    @property
    def p(self) -> ca.SX:
        return ca.vertcat(*self._p) if self._p else ca.SX(0, 1)

    @property
    def p0(self) -> np.ndarray:
        return np.concatenate(self._p0) if self._p0 else np.zeros(0)

    @property
    def kernels(self) -> list[KernelRows]:
        """The kernels declared with `kernel`, in order."""
        return list(self._kernels)

    def decision_vector(self) -> ca.SX:
        """w = [x; y_1; lam_1; nu_1; ...; y_K; lam_K; nu_K]."""
        parts = [self.x]
        for h in self.lower_levels:
            parts += [h.y, h.lam, h.nu]
        return ca.vertcat(*parts)

    def index_of(self, expr: ca.SX) -> np.ndarray:
        """Positions in the decision vector w (`decision_vector`, the layout of every result's
        ``w`` and of `initial_guess`) of the entries of ``expr``: upper-level variables,
        kernel outputs or a lower level's ``y`` / ``lam`` / ``nu`` (any slice of them).

        ``w[problem.index_of(h.y)]`` reads an instance's variables; assigning to it writes
        them. Raises DeclarationError for an entry that is not a decision variable.
        """
        if self._index is None:
            self._index = SymbolIndex(self.decision_vector(), f"{self.name}: decision vector")
        return self._index(expr)

    def initial_guess(
        self, values: dict | Sequence[tuple[ca.SX | str, object]] | None = None
    ) -> np.ndarray:
        """w0 from declared initial values, overridden by the given entries.

        `values` is a sequence of `(symbol, value)` pairs (vector symbols allowed, e.g.
        `[(x, [1, 2]), (h.y, y0)]`), or a dict keyed by scalar symbols or by symbol names
        (`{"x": [1, 2]}`; casadi vector symbols cannot be dict keys).
        """
        parts = [np.concatenate(self._x0) if self._x0 else np.zeros(0)]
        for h in self.lower_levels:
            parts += [h.y_init, np.zeros(h.lower_level.n_g), np.zeros(h.lower_level.n_h)]
        w0 = np.concatenate(parts)
        if not values:
            return w0
        by_name = self._symbols_by_name()
        items = values.items() if isinstance(values, dict) else values
        for key, val in items:
            if isinstance(key, str):
                if key not in by_name:
                    raise DeclarationError(
                        f"{self.name}: initial_guess names unknown variable {key!r}; "
                        f"known: {sorted(by_name)}"
                    )
                key = by_name[key]
            sym = as_expression_vector(key, "initial_guess key")
            val = np.broadcast_to(np.asarray(val, dtype=float).ravel(), (sym.numel(),))
            try:
                w0[self.index_of(sym)] = val
            except DeclarationError as exc:
                raise DeclarationError(
                    f"{self.name}: initial_guess key {sym} is not a decision variable ({exc})"
                ) from exc
        return w0

    def _symbols_by_name(self) -> dict[str, ca.SX]:
        out: dict[str, ca.SX] = {x[i].name(): x[i] for x in self._x for i in range(x.numel())}
        out.update(self._named)
        for h in self.lower_levels:
            out[f"{h.name}.y"], out[f"{h.name}.lam"], out[f"{h.name}.nu"] = h.y, h.lam, h.nu
        return out

    # --- reformulation ------------------------------------------------------------------------
    def to_mpcc(self) -> MPCC:
        """The KKT reformulation as an MPCC over w (see `decision_vector`)."""
        w = self.decision_vector()
        n_x = int(self.x.numel())
        g_parts = list(self._cons)
        lbg = list(self._lbc)
        ubg = list(self._ubc)
        G_parts, H_parts = [], []
        row_names = [n if c.numel() == 1 else f"{n}[{j}]"
                     for c, n in zip(self._cons, self._con_names, strict=True)
                     for j in range(int(c.numel()))]
        pair_names = []
        lbw = [np.concatenate(self._lbx) if self._lbx else np.zeros(0)]
        ubw = [np.concatenate(self._ubx) if self._ubx else np.zeros(0)]
        for h in self.lower_levels:
            ll = h.lower_level
            stat, g, eq = self.kkt(ll).instantiate(h.y, h.parameters, h.lam, h.nu)
            g_parts += [stat, eq]
            lbg += [np.zeros(ll.n_y), np.zeros(ll.n_h)]
            ubg += [np.zeros(ll.n_y), np.zeros(ll.n_h)]
            G_parts.append(-g)  # primal feasibility, hard: -g >= 0
            H_parts.append(h.lam)  # dual feasibility: lam >= 0
            row_names += [f"{h.name}: stationarity in {h.y[j].name()}" for j in range(ll.n_y)]
            row_names += [f"{h.name}: {e}" for e in ll.equality_names]
            pair_names += [f"{h.name}: {e}" for e in ll.inequality_names]
            lbw += [np.full(ll.n_y, -np.inf), np.full(ll.n_g, -np.inf), np.full(ll.n_h, -np.inf)]
            ubw += [np.full(ll.n_y, np.inf), np.full(ll.n_g, np.inf), np.full(ll.n_h, np.inf)]
        del n_x
        n_comp = sum(int(e.numel()) for e in G_parts)
        g = ca.vertcat(*g_parts) if g_parts else ca.SX(0, 1)
        G = ca.vertcat(*G_parts) if G_parts else ca.SX(0, 1)
        H = ca.vertcat(*H_parts) if H_parts else ca.SX(0, 1)
        stages = self._stage_map()
        bad = first_coupling_violation(stages, w, g, G, H)
        if bad is not None:
            label = (self._row_label(bad.index) if bad.kind == "row"
                     else self._pair_label(bad.index))
            raise DeclarationError(bad.message(self.name, label, repr(w[bad.variable].name())))
        return MPCC(
            w=w,
            f=self._objective,
            g=g,
            G=G,
            H=H,
            p=self.p,
            lbw=np.concatenate(lbw),
            ubw=np.concatenate(ubw),
            lbg=np.concatenate(lbg) if lbg else np.zeros(0),
            ubg=np.concatenate(ubg) if ubg else np.zeros(0),
            lbG=np.zeros(n_comp),
            lbH=np.zeros(n_comp),
            w0=self.initial_guess(),
            p0=self.p0,
            name=self.name,
            kernels=tuple(self._kernels),
            stages=stages,
            row_names=tuple(row_names),
            pair_names=tuple(pair_names),
        )

    def _stage_map(self) -> StageMap:
        """Stages of w (see `decision_vector`), of g and of the pairs, as `to_mpcc` writes them:
        declared blocks first, then per lower level its y, lam, nu, KKT rows and pairs."""
        def st(t: int | None) -> int:
            return GLOBAL if t is None else t

        var = [np.full(int(x.numel()), st(t)) for x, t in zip(self._x, self._x_stage,
                                                              strict=True)]
        rows = [np.full(int(c.numel()), st(t)) for c, t in zip(self._cons, self._con_stage,
                                                               strict=True)]
        pairs = []
        for h in self.lower_levels:
            ll, t = h.lower_level, st(h.stage)
            var.append(np.full(ll.n_y + ll.n_g + ll.n_h, t))
            rows.append(np.full(ll.n_y + ll.n_h, t))
            pairs.append(np.full(ll.n_g, t))
        cat = lambda parts: np.concatenate(parts) if parts else np.zeros(0, dtype=int)
        return StageMap(cat(var), cat(rows), cat(pairs))

    def _row_label(self, row: int) -> str:
        """What row `row` of the MPCC's g is, in declaration terms (for error messages)."""
        start = 0
        for c, name in zip(self._cons, self._con_names, strict=True):
            if row < start + int(c.numel()):
                return f"constraint {name!r} (entry {row - start})"
            start += int(c.numel())
        for h in self.lower_levels:
            ll = h.lower_level
            if row < start + ll.n_y:
                return f"stationarity row {row - start} of lower level {h.name!r}"
            start += ll.n_y
            if row < start + ll.n_h:
                return f"equality {ll.equality_names[row - start]!r} of lower level {h.name!r}"
            start += ll.n_h
        return f"row {row}"

    def _pair_label(self, pair: int) -> str:
        start = 0
        for h in self.lower_levels:
            ll = h.lower_level
            if pair < start + ll.n_g:
                return (f"complementarity pair of inequality "
                        f"{ll.inequality_names[pair - start]!r} of lower level {h.name!r}")
            start += ll.n_g
        return f"pair {pair}"

    def __repr__(self) -> str:
        return (
            f"BilevelProblem(name={self.name!r}, n_x={int(self.x.numel())}, "
            f"n_p={int(self.p.numel())}, lower_levels={len(self.lower_levels)})"
        )


def _size(size: object, what: str) -> int:
    """A symbol size: an integer >= 1."""
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise DeclarationError(f"{what} must be an integer >= 1, got {size!r}")
    return int(size)
