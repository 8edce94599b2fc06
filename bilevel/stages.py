"""Stage structure of an MPC-shaped problem: which variables, rows and pairs belong to step t.

A `StageMap` gives every variable, every row of g and every complementarity pair a stage
t = 0, 1, ..., T-1, or `GLOBAL` (-1: no particular step, e.g. a terminal slack or a variable
shared by all steps). `BilevelProblem.stage(t)` declares it, `BilevelProblem.to_mpcc()` writes
it into `MPCC.stages`, and every reduction extends it for what it appends (lifted box variables
and side slacks take their pair's stage, a strategy's extra variables are global), so the map
of the NLP a solver sees is known too.

What it is for: `StageMap.shift` moves a previous solution one stage forward as the next control
step's warm start (the values of stage t+1 go to stage t, matched by position within the stage;
the last stage is repeated or filled by a callback; global entries stay), and structure-exploiting
solvers can order variables by stage.

Coupling rule, checked at construction (`first_coupling_violation`): a row or pair of stage t
uses only global variables and variables of stages t-1, t and t+1. Both usual conventions fit:
stage t holding (x_t, u_t) with the row x_{t+1} = f(x_t, u_t), or holding (u_t, x_{t+1}) with
x_0 a parameter.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import DeclarationError

GLOBAL = -1
KINDS = ("variables", "rows", "pairs")


def stage_value(stage: object, what: str) -> int | None:
    """A declared stage: None (global) or an integer >= 0."""
    if stage is None:
        return None
    if isinstance(stage, (bool, np.bool_)) or not isinstance(stage, (int, np.integer)) \
            or stage < 0:
        raise DeclarationError(f"{what}: a stage must be an integer >= 0 (None for global), "
                               f"got {stage!r}")
    return int(stage)


def _stage_array(values: object, what: str) -> np.ndarray:
    try:
        raw = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise DeclarationError(f"{what}: stages must be integers >= -1, got {values!r}") from exc
    bad = np.flatnonzero(~np.isfinite(raw) | (raw != np.round(raw)) | (raw < GLOBAL))
    if bad.size:
        i = int(bad[0])
        raise DeclarationError(f"{what}[{i}] = {float(raw[i])}: stages must be integers >= -1 "
                               "(-1: global)")
    arr = raw.astype(int)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class StageMap:
    """Per variable, row and pair: its stage (0..T-1) or -1 (global).

    `variables` follows the problem's variable vector (an MPCC's w, a canonical z, an NLP's x),
    `rows` its constraint rows g, `pairs` its complementarity pairs.
    """

    variables: np.ndarray
    rows: np.ndarray
    pairs: np.ndarray

    def __post_init__(self) -> None:
        for kind in KINDS:
            object.__setattr__(self, kind, _stage_array(getattr(self, kind), f"stages.{kind}"))
        object.__setattr__(self, "_positions", {})  # per kind, for repeated shifts

    @classmethod
    def unstaged(cls, n_variables: int, n_rows: int, n_pairs: int) -> StageMap:
        """Everything global (a problem without declared stages)."""
        return cls(np.full(n_variables, GLOBAL), np.full(n_rows, GLOBAL), np.full(n_pairs, GLOBAL))

    # --- reading ------------------------------------------------------------------------------
    @property
    def n_stages(self) -> int:
        """T: one more than the largest stage of any entry (0 when nothing is staged)."""
        top = max((int(getattr(self, k).max(initial=GLOBAL)) for k in KINDS), default=GLOBAL)
        return top + 1

    @property
    def staged(self) -> bool:
        return self.n_stages > 0

    def _kind(self, over: str) -> np.ndarray:
        if over not in KINDS:
            raise DeclarationError(f"stages: unknown kind {over!r}; known: {list(KINDS)}")
        return getattr(self, over)

    def indices(self, stage: int, over: str = "variables") -> np.ndarray:
        """Positions of the entries of `stage` (-1: the global ones), in increasing order."""
        return np.flatnonzero(self._kind(over) == int(stage))

    def sizes(self, over: str = "variables") -> np.ndarray:
        """Number of entries per stage 0..T-1."""
        arr = self._kind(over)
        return np.bincount(arr[arr >= 0], minlength=self.n_stages)[: self.n_stages]

    def sized(self, n_variables: int, n_rows: int, n_pairs: int, what: str) -> StageMap:
        """This map, after checking that it covers exactly the given numbers of entries."""
        for kind, n in zip(KINDS, (n_variables, n_rows, n_pairs), strict=True):
            if getattr(self, kind).size != n:
                raise DeclarationError(f"{what}: the stage map has {getattr(self, kind).size} "
                                       f"{kind}, the problem {n}")
        return self

    # --- reductions ---------------------------------------------------------------------------
    def extend(self, variables: object = (), rows: object = (), pairs: object | None = None
               ) -> StageMap:
        """The map of a problem with entries appended: the stages of the new variables and rows
        after the old ones; `pairs` (if given) replaces the pairs' stages (a reduction may
        rewrite the pairs, e.g. split a box pair in two)."""
        return StageMap(np.concatenate([self.variables, np.asarray(variables, dtype=int)]),
                        np.concatenate([self.rows, np.asarray(rows, dtype=int)]),
                        self.pairs if pairs is None else np.asarray(pairs, dtype=int))

    # --- shifting -----------------------------------------------------------------------------
    def _stage_positions(self, over: str) -> np.ndarray:
        """(T, n) positions of each stage's entries; raises unless all stages have n."""
        if over in self._positions:
            return self._positions[over]
        T = self.n_stages
        if T == 0:
            raise DeclarationError("stages: nothing is staged, so there is nothing to shift; "
                                   "declare stages with BilevelProblem.stage(t)")
        sizes = self.sizes(over)
        if np.any(sizes != sizes[0]):
            t = int(np.flatnonzero(sizes != sizes[0])[0])
            raise DeclarationError(
                f"stages: stage {t} has {sizes[t]} {over}, stage 0 has {sizes[0]}; shifting "
                f"matches entries by position within their stage, so every stage 0..{T - 1} "
                f"needs the same number of {over} (sizes per stage: {sizes.tolist()}; declare "
                "what only one stage has, e.g. a terminal constraint, as global)")
        self._positions[over] = np.stack([self.indices(t, over) for t in range(T)])
        return self._positions[over]

    def check_shiftable(self, over: str = "variables") -> None:
        """Raise DeclarationError unless `shift(..., over)` can work (see `shift`)."""
        self._stage_positions(over)

    def shift(self, values: object, over: str = "variables",
              fill: Callable[[np.ndarray], np.ndarray | None] | None = None) -> np.ndarray:
        """`values` (one per entry of `over`) moved one stage forward, as the next control
        step's warm start: stage t gets the values of stage t+1 (matched by position within the
        stage), the last stage keeps its values (repeated), global entries are unchanged.

        `fill(shifted)`, if given, then sees the shifted vector (last stage repeated) and may
        overwrite entries of the last stage (in place, returning None, or by returning a new
        vector of the same size); typically one step of a model beyond the horizon. Raises
        DeclarationError when stages differ in size or `values` has the wrong length.
        """
        arr = np.asarray(values)
        n = self._kind(over).size
        if arr.ndim != 1 or arr.size != n:
            raise DeclarationError(f"stages: shift of {over} expects a vector of {n} entries, "
                                   f"got shape {arr.shape}")
        pos = self._stage_positions(over)
        out = arr.copy()
        out[pos[:-1].ravel()] = arr[pos[1:].ravel()]
        if fill is None:
            return out
        got = fill(out)
        if got is not None:
            got = np.asarray(got)
            if got.shape != out.shape:
                raise DeclarationError(f"stages: the fill callback returned shape {got.shape}, "
                                       f"expected {out.shape}")
            out = got
        if np.issubdtype(out.dtype, np.floating) and not np.all(np.isfinite(out)):
            i = int(np.flatnonzero(~np.isfinite(out))[0])
            raise DeclarationError(f"stages: the fill callback left entry {i} = {out[i]} "
                                   "(must be finite)")
        return out

    # --- files --------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, list[int]]:
        return {k: [int(v) for v in getattr(self, k)] for k in KINDS}

    @classmethod
    def from_dict(cls, data: object, what: str = "stages") -> StageMap:
        if not isinstance(data, dict) or sorted(data) != sorted(KINDS):
            raise DeclarationError(f"{what}: expected an object with keys {list(KINDS)}, got "
                                   f"{sorted(data) if isinstance(data, dict) else data!r}")
        return cls(*(_stage_array(data[k], f"{what}.{k}") for k in KINDS))


@dataclass
class CouplingViolation:
    """A row or pair of stage `stage` that uses variable `variable` of stage `variable_stage`."""

    kind: str  # "row" or "pair"
    index: int
    stage: int
    variable: int
    variable_stage: int

    def message(self, what: str, label: str, variable_name: str) -> str:
        return (f"{what}: {label} (stage {self.stage}) uses {variable_name} of stage "
                f"{self.variable_stage}; a row or pair of stage t may use only global variables "
                "and those of stages t-1, t and t+1 (declare it in another stage, or global)")


def first_coupling_violation(stages: StageMap, w: ca.SX, g: ca.SX, G: ca.SX, H: ca.SX
                             ) -> CouplingViolation | None:
    """The first row (then pair) that breaks the coupling rule of the module docstring."""
    sv = stages.variables
    for kind, exprs, own in (("row", [g], stages.rows), ("pair", [G, H], stages.pairs)):
        if not np.any(own >= 0):
            continue
        for e in exprs:
            if not e.numel():
                continue
            sp = ca.jacobian_sparsity(e, w)
            r = np.array(sp.row(), dtype=int)
            c = np.array(sp.get_col(), dtype=int)
            bad = (own[r] >= 0) & (sv[c] >= 0) & (np.abs(own[r] - sv[c]) > 1)
            if bad.any():
                k = int(np.flatnonzero(bad)[np.argmin(r[bad])])
                return CouplingViolation(kind, int(r[k]), int(own[r[k]]), int(c[k]),
                                         int(sv[c[k]]))
    return None


def check_stage_map(stages: StageMap | None, w: ca.SX, g: ca.SX, G: ca.SX, H: ca.SX,
                    what: str) -> StageMap:
    """`stages` (None: all global) checked against a problem: sizes and the coupling rule."""
    n_w, n_g, n_c = int(w.numel()), int(g.numel()), int(G.numel())
    if stages is None:
        return StageMap.unstaged(n_w, n_g, n_c)
    if not isinstance(stages, StageMap):
        raise DeclarationError(f"{what}: stages must be a StageMap, got {type(stages).__name__}")
    stages.sized(n_w, n_g, n_c, what)
    bad = first_coupling_violation(stages, w, g, G, H)
    if bad is not None:
        label = f"row {bad.index} of g" if bad.kind == "row" else f"pair {bad.index}"
        raise DeclarationError(bad.message(what, label, f"w[{bad.variable}] "
                                                        f"({w[bad.variable].name()})"))
    return stages
