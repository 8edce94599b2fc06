"""Reductions and the strategy protocol.

A reduction maps a problem to another: ``apply(problem) -> (new problem, inverse data)``,
``lift(x, p, inverse data)`` maps a primal point forward (warm starts), ``invert(solution,
inverse data)`` maps a primal-dual solution back. `Chain` composes reductions and inverts in
reverse. Every reduction here keeps the source's variables and rows as a prefix of the new
problem's (new variables and rows are appended), so kernel positions survive and the inverse
is a truncation; `Solution.truncate` is that inverse. Each also extends the problem's stage map
(`bilevel.stages.StageMap`) by the stages of what it appends.

Every strategy is the last reduction: it sees a `CanonicalMPCC` (only standard pairs
0 <= G _|_ H >= 0) and returns a `RelaxedNLP` whose last parameter is the homotopy parameter
sigma; `bilevel.homotopy` walks its `schedule()`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Protocol

import casadi as ca
import numpy as np

from ..errors import DeclarationError
from ..mpcc import CanonicalMPCC
from ..stages import GLOBAL, StageMap
from ..symbols import single_variable_terms

_TRUE, _FALSE = ("true", "yes", "1", "on"), ("false", "no", "0", "off")


def _type_name(annotation: object) -> str:
    return annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")


def typed_option(name: str, value: object, annotation: object,
                 error: type[Exception] = DeclarationError) -> object:
    """`value` checked against a field type (float, int, bool, str), else `error` naming the
    option and the value; ints pass as floats, integral floats as ints."""
    kind = _type_name(annotation)
    if kind == "bool":
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise error(f"invalid option {name} = {value!r} (must be true or false)")
    if kind in ("int", "float") and (isinstance(value, (bool, np.bool_))
                                     or not isinstance(value, (int, float, np.number))):
        raise error(f"invalid option {name} = {value!r} (must be a number)")
    if kind == "int":
        if not float(value).is_integer():
            raise error(f"invalid option {name} = {value!r} (must be an integer)")
        return int(value)
    if kind == "float":
        return float(value)
    if kind == "str" and not isinstance(value, str):
        raise error(f"invalid option {name} = {value!r} (must be a string)")
    return value


def check_numbers(owner: str, options: object, *, counts: dict[str, int] | None = None,
                  positive: tuple[str, ...] = (), nonnegative: tuple[str, ...] = (),
                  error: type[Exception] = DeclarationError) -> None:
    """Range checks of an options object's fields, `error` naming ``owner.field`` and the value:
    `counts` are integers >= their bound, `positive` finite numbers > 0, `nonnegative`
    finite numbers >= 0."""
    for name, low in (counts or {}).items():
        v = getattr(options, name)
        if int(v) != v or v < low:
            raise error(f"{owner}.{name} = {v!r} (an integer >= {low})")
    for name in positive:
        v = getattr(options, name)
        if not (np.isfinite(v) and v > 0):
            raise error(f"{owner}.{name} = {v!r} (a finite number > 0)")
    for name in nonnegative:
        v = getattr(options, name)
        if not (np.isfinite(v) and v >= 0):
            raise error(f"{owner}.{name} = {v!r} (a number >= 0)")


def _from_text(name: str, text: str, annotation: object) -> object:
    kind = _type_name(annotation)
    value: object = text
    if kind == "bool":
        low = text.strip().lower()
        if low not in _TRUE + _FALSE:
            raise DeclarationError(f"invalid option {name} = {text!r} (must be true or false)")
        value = low in _TRUE
    elif kind in ("int", "float"):
        try:
            value = int(text) if kind == "int" else float(text)
        except ValueError:
            what = "an integer" if kind == "int" else "a number"
            raise DeclarationError(f"invalid option {name} = {text!r} (must be {what})") from None
    return value


@dataclass
class StrategyOptions:
    """Base of every strategy's options: fields typed (float, int, bool, str) and checked at
    construction; `from_strings` reads them from text (the command line)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            setattr(self, f.name, typed_option(f.name, getattr(self, f.name), f.type))

    @classmethod
    def from_strings(cls, items: dict[str, str]) -> StrategyOptions:
        """Options from text values (the command line), each converted to its field's type."""
        types = {f.name: f.type for f in fields(cls)}
        unknown = sorted(set(items) - set(types))
        if unknown:
            raise DeclarationError(f"unknown option(s) {unknown}; known: {sorted(types)}")
        return cls(**{k: _from_text(k, v, types[k]) for k, v in items.items()})

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]


def check_ranges(options: StrategyOptions, checks: dict[str, tuple[bool, str]]) -> None:
    """Raise DeclarationError for the first field whose check fails or that is not finite."""
    for name, (ok, rule) in checks.items():
        value = getattr(options, name)
        if not ok or not np.isfinite(float(value)):
            raise DeclarationError(f"invalid option {name} = {value!r} (must be finite, {rule})")


@dataclass
class HomotopyOptions(StrategyOptions):
    """NOSNOC-like homotopy options, validated at construction.

    sigma_0: first relaxation (or 1/penalty) value; sigma_N: last; kappa: factor per step
    (sigma_{k+1} = kappa * sigma_k); max_homotopy_iter: cap on steps; comp_tol: stop as soon as the
    natural complementarity residual is below this; polish: after the homotopy, fix the identified
    active set (G_i = 0 or H_i = 0) and solve that tightened NLP to get exact complementarity
    (`bilevel.active_set`); schedule_values: an explicit list of sigma values, tried in order,
    that replaces sigma_0 / kappa / sigma_N when given.
    """

    sigma_0: float = 1.0
    sigma_N: float = 1e-10
    kappa: float = 0.1
    max_homotopy_iter: int = 30
    comp_tol: float = 1e-9
    polish: bool = True
    schedule_values: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.schedule_values is not None:
            raw = self.schedule_values
            try:
                items = raw.split(",") if isinstance(raw, str) else list(raw)
                vals = tuple(float(v) for v in items)
            except (TypeError, ValueError):
                vals = ()
            if not vals or any(not np.isfinite(v) or v < 0 for v in vals):
                raise DeclarationError(
                    f"invalid option schedule_values = {raw!r} (a non-empty list of finite "
                    "numbers >= 0, tried in order)")
            self.schedule_values = vals
        check_ranges(self, {
            "sigma_0": (self.sigma_0 > 0, "> 0"),
            "sigma_N": (0 <= self.sigma_N <= self.sigma_0, "in [0, sigma_0]"),
            "kappa": (0 < self.kappa < 1, "in (0, 1)"),
            "max_homotopy_iter": (self.max_homotopy_iter >= 1, ">= 1"),
            "comp_tol": (self.comp_tol > 0, "> 0"),
        })

    def schedule(self) -> list[float]:
        if self.schedule_values is not None:
            return list(self.schedule_values)
        out, s = [], float(self.sigma_0)
        while len(out) < self.max_homotopy_iter:
            value = max(s, self.sigma_N)
            if out and value >= out[-1]:  # rounding (1e-10 * (1 + eps)) would repeat sigma_N
                break
            out.append(value)
            if s <= self.sigma_N * (1.0 + 1e-9):
                break
            s *= self.kappa
        return out


@dataclass
class Solution:
    """A primal-dual point of a problem: variables x, bound multipliers lam_x, row
    multipliers lam_g (CasADi's sign convention; None when unknown)."""

    x: np.ndarray
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None

    def truncate(self, n_x: int, n_g: int) -> Solution:
        """The first n_x variables and n_g rows: the inverse of a prefix-keeping reduction."""
        return Solution(
            np.asarray(self.x, dtype=float).ravel()[:n_x],
            None if self.lam_x is None else np.asarray(self.lam_x, dtype=float).ravel()[:n_x],
            None if self.lam_g is None else np.asarray(self.lam_g, dtype=float).ravel()[:n_g],
        )


@dataclass
class InverseData:
    """What a reduction keeps to map back: the source's sizes and a forward lift of points."""

    n_x: int
    n_g: int
    source: Any = None
    target: Any = None


class Reduction(Protocol):
    """A problem transformation with its inverse (see the module docstring)."""

    name: ClassVar[str]

    def apply(self, problem: Any) -> tuple[Any, InverseData]: ...

    def lift(self, x: np.ndarray, p: np.ndarray, inverse: InverseData) -> np.ndarray: ...

    def invert(self, solution: Solution, inverse: InverseData) -> Solution: ...


class PrefixReduction:
    """Shared inverse of the reductions here: truncate to the source's variables and rows."""

    def invert(self, solution: Solution, inverse: InverseData) -> Solution:
        return solution.truncate(inverse.n_x, inverse.n_g)


@dataclass
class Chain:
    """Reductions applied in order; `invert` runs them backwards, `lift` forwards."""

    reductions: Sequence[Any]
    inverses: list[InverseData] = field(default_factory=list)

    def apply(self, problem: Any) -> tuple[Any, list[InverseData]]:
        inverses = []
        for r in self.reductions:
            problem, inv = r.apply(problem)
            inverses.append(inv)
        self.inverses = inverses
        return problem, inverses

    def lift(self, x: np.ndarray, p: np.ndarray, inverses: list[InverseData] | None = None
             ) -> np.ndarray:
        for r, inv in zip(self.reductions, self.inverses if inverses is None else inverses,
                          strict=True):
            x = r.lift(x, p, inv)
        return x

    def invert(self, solution: Solution, inverses: list[InverseData] | None = None
               ) -> Solution:
        invs = self.inverses if inverses is None else inverses
        for r, inv in zip(reversed(self.reductions), reversed(invs), strict=True):
            solution = r.invert(solution, inv)
        return solution


@dataclass
class RelaxedNLP:
    """min f(x, p, sigma) s.t. lbg <= g <= ubg, lbx <= x <= ubx; x[:n_z] are the MPCC variables.

    `kernels` (`bilevel.kernels.KernelRows`) are the source's, at unchanged positions.
    `stages` maps x and g to stages (the source's map extended: sign and complementarity rows
    take their pair's stage, extra variables are global); its pairs are the source's pairs."""

    x: ca.SX
    p: ca.SX  # [mpcc parameters; sigma]
    f: ca.SX
    g: ca.SX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    n_z: int
    extra_x0: np.ndarray  # initial values of the variables after z
    kernels: tuple = ()
    n_g_source: int = -1  # rows of the canonical MPCC (a prefix of g); -1: all of g
    stages: StageMap | None = None  # None: everything global (no pairs)

    def __post_init__(self) -> None:
        n_x, n_g = int(self.x.numel()), int(self.g.numel())
        self.stages = (StageMap.unstaged(n_x, n_g, 0) if self.stages is None else
                       self.stages.sized(n_x, n_g, self.stages.pairs.size, "relaxed NLP"))

    def x0(self, z0: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(z0, dtype=float).ravel(), self.extra_x0])


class Strategy(Protocol):
    """What a reformulation provides (a reduction CanonicalMPCC -> RelaxedNLP)."""

    name: ClassVar[str]
    description: ClassVar[str]
    options: HomotopyOptions

    def relax(self, cm: CanonicalMPCC) -> RelaxedNLP: ...

    def schedule(self) -> list[float]: ...

    def apply(self, cm: CanonicalMPCC) -> tuple[RelaxedNLP, InverseData]: ...

    def lift(self, z: np.ndarray, p: np.ndarray, inverse: InverseData) -> np.ndarray: ...

    def invert(self, solution: Solution, inverse: InverseData) -> Solution: ...


class RelaxationReduction(PrefixReduction):
    """apply / lift / invert of a strategy from its `relax` (mixed into every strategy)."""

    def apply(self, cm: CanonicalMPCC) -> tuple[RelaxedNLP, InverseData]:
        nlp = self.relax(cm)  # type: ignore[attr-defined]
        return nlp, InverseData(int(cm.z.numel()), int(cm.g.numel()), cm, nlp)

    def lift(self, z: np.ndarray, p: np.ndarray, inverse: InverseData) -> np.ndarray:
        return inverse.target.x0(z)

    def schedule(self) -> list[float]:
        return self.options.schedule()  # type: ignore[attr-defined]


@dataclass
class SignSplit:
    """The sign conditions G >= 0, H >= 0 split into simple bounds on z and general rows."""

    lbz: np.ndarray
    ubz: np.ndarray
    rows: ca.SX  # expressions that must be >= 0
    sides: np.ndarray  # per row its side in [G; H] (index i < n_comp: G_i, else H_{i-n_comp})


def split_sign_conditions(cm: CanonicalMPCC) -> SignSplit:
    """Turn every side of the form +-z_j + c (c constant) into a bound; keep the rest as rows.

    IPOPT treats bounds far better than general inequalities, and in MPECLib and in KKT
    reformulations one side of each pair is usually a single variable (H_i = w_j + c, lambda_i).
    """
    lbz, ubz = cm.lbz.copy(), cm.ubz.copy()
    sides = ca.vertcat(cm.G, cm.H)
    n = int(sides.numel())
    if n == 0:
        return SignSplit(lbz, ubz, ca.SX(0, 1), np.zeros(0, dtype=int))
    var, coef, _, rest = single_variable_terms(sides, cm.z)
    keep = []
    for i in range(n):
        if var[i] < 0 or coef[i] == 0.0 or not rest[i].is_constant():
            keep.append(i)
            continue
        a, cval, j = coef[i], float(rest[i]), int(var[i])
        if a > 0:
            lbz[j] = max(lbz[j], -cval / a)
        else:
            ubz[j] = min(ubz[j], -cval / a)
    rows = sides[keep] if keep else ca.SX(0, 1)
    return SignSplit(lbz, ubz, rows, np.asarray(keep, dtype=int))


def relaxed_nlp(
    cm: CanonicalMPCC,
    signs: SignSplit,
    sigma: ca.SX,
    *,
    objective: ca.SX,
    comp_rows: ca.SX,
    comp_lb: np.ndarray,
    comp_ub: np.ndarray,
    extra_x: ca.SX | None = None,
    extra_lb: np.ndarray | None = None,
    extra_ub: np.ndarray | None = None,
    extra_x0: np.ndarray | None = None,
) -> RelaxedNLP:
    """Assemble the NLP common to all strategies: MPCC rows, sign rows, complementarity rows."""
    extra_x = ca.SX(0, 1) if extra_x is None else extra_x
    n_e = int(extra_x.numel())
    n_sign = int(signs.rows.numel())
    g = ca.vertcat(cm.g, signs.rows, comp_rows)
    pair_stages = cm.stages.pairs
    n_comp_rows = int(comp_rows.numel())
    comp_stages = (pair_stages if n_comp_rows == pair_stages.size
                   else np.full(n_comp_rows, GLOBAL))  # one row per pair, else global
    stages = cm.stages.extend(np.full(n_e, GLOBAL), np.concatenate(
        [pair_stages[signs.sides % max(cm.n_comp, 1)], comp_stages]))
    return RelaxedNLP(
        x=ca.vertcat(cm.z, extra_x),
        p=ca.vertcat(cm.p, sigma),
        f=objective,
        g=g,
        lbx=np.concatenate([signs.lbz, np.zeros(0) if extra_lb is None else extra_lb]),
        ubx=np.concatenate([signs.ubz, np.zeros(0) if extra_ub is None else extra_ub]),
        lbg=np.concatenate([cm.lbg, np.zeros(n_sign), comp_lb]),
        ubg=np.concatenate([cm.ubg, np.full(n_sign, np.inf), comp_ub]),
        n_z=int(cm.z.numel()),
        extra_x0=np.zeros(n_e) if extra_x0 is None else extra_x0,
        kernels=tuple(cm.kernels),
        n_g_source=int(cm.g.numel()),
        stages=stages,
    )
