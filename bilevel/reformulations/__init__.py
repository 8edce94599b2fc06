"""Reductions of an MPCC (canonical form, side slacks) and the strategies, one module each,
all behind the protocols in `base`.

`STRATEGIES` is the one registry of strategy names: the local ones (a relaxed NLP walked by a
homotopy, `bilevel.mpcc_solver`) and the mixed-integer ones (a MIP with a global optimality
certificate, `bilevel.mixed_integer_solver`); `LOCAL_STRATEGIES` and `GLOBAL_STRATEGIES` split
it by the strategy class's `global_optimal` flag."""

from __future__ import annotations

from typing import Any

from ..errors import UnknownStrategyError
from .base import (
    Chain,
    HomotopyOptions,
    InverseData,
    Reduction,
    RelaxedNLP,
    Solution,
    Strategy,
    StrategyOptions,
)
from .canonical import Canonicalize
from .direct import Direct, DirectOptions
from .fischer_burmeister import FischerBurmeister
from .mixed_integer import SOS1, BigM, MixedInteger, MixedIntegerOptions, MixedIntegerProgram
from .penalty import Penalty, PenaltyOptions
from .scholtes import Scholtes
from .side_slacks import SideSlacks

STRATEGIES: dict[str, tuple[type, type]] = {
    "direct": (Direct, DirectOptions),
    "scholtes": (Scholtes, HomotopyOptions),
    "penalty": (Penalty, PenaltyOptions),
    "fischer_burmeister": (FischerBurmeister, HomotopyOptions),
    "global": (MixedInteger, MixedIntegerOptions),
    "big_m": (BigM, MixedIntegerOptions),
    "sos1": (SOS1, MixedIntegerOptions),
}

#: Strategy names by kind, in registry order (from the classes' `global_optimal` flag).
GLOBAL_STRATEGIES: tuple[str, ...] = tuple(
    n for n, (cls, _) in STRATEGIES.items() if getattr(cls, "global_optimal", False))
LOCAL_STRATEGIES: tuple[str, ...] = tuple(n for n in STRATEGIES if n not in GLOBAL_STRATEGIES)


def options_class(name: str) -> type[StrategyOptions]:
    """The options dataclass of a strategy."""
    if name not in STRATEGIES:
        raise UnknownStrategyError(
            f"unknown MPCC strategy {name!r}; available: {sorted(STRATEGIES)}"
        )
    return STRATEGIES[name][1]


def options_from_strings(name: str, items: dict[str, str]) -> StrategyOptions:
    """Strategy options from text values (the command line), typed and range-checked by the
    strategy's options dataclass."""
    opt_cls = options_class(name)
    unknown = sorted(set(items) - set(opt_cls.field_names()))
    if unknown:
        raise UnknownStrategyError(
            f"unknown option(s) {unknown} for strategy {name!r}; known: "
            f"{sorted(opt_cls.field_names())}"
        )
    return opt_cls.from_strings(items)


def make_strategy(name: str, options: dict[str, Any] | StrategyOptions | None = None) -> Any:
    """Build a strategy by name; options as a dict (validated) or an options dataclass (a
    `Strategy` for the local names, a `MixedInteger` reduction for the global ones)."""
    opt_cls = options_class(name)
    cls = STRATEGIES[name][0]
    if options is None:
        opts = opt_cls()
    elif isinstance(options, opt_cls):
        opts = options
    elif isinstance(options, StrategyOptions):
        # another strategy's options (e.g. plain HomotopyOptions for "penalty"): carry the
        # shared fields over, keep this strategy's defaults for its own
        known = set(opt_cls.field_names())
        given = {f: getattr(options, f) for f in options.field_names()}
        unknown = sorted(set(given) - known)
        if unknown:
            raise UnknownStrategyError(
                f"options {type(options).__name__} have field(s) {unknown} that strategy "
                f"{name!r} does not know; known: {sorted(known)}"
            )
        opts = opt_cls(**given)
    else:
        known = set(opt_cls.field_names())
        unknown = sorted(set(options) - known)
        if unknown:
            raise UnknownStrategyError(
                f"unknown option(s) {unknown} for strategy {name!r}; known: {sorted(known)}"
            )
        opts = opt_cls(**options)
    return cls(options=opts)


__all__ = [
    "GLOBAL_STRATEGIES",
    "LOCAL_STRATEGIES",
    "STRATEGIES",
    "Canonicalize",
    "Chain",
    "HomotopyOptions",
    "InverseData",
    "MixedInteger",
    "MixedIntegerOptions",
    "MixedIntegerProgram",
    "Reduction",
    "RelaxedNLP",
    "SideSlacks",
    "Solution",
    "Strategy",
    "StrategyOptions",
    "make_strategy",
    "options_class",
    "options_from_strings",
]
