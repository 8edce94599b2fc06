"""Classic bilevel problems from the literature, solved to their known optima.

The problems, their sources and how each known optimum was re-verified independently live in
`literature_problems.py`. Here we check that

(a) at least one strategy (the recipe below) reaches the known optimum: upper objective within
    1e-4 (relative, absolute near zero) and, where the optimum is unique, the point (x, y) within
    1e-3; where there are several global optima, the point must be within 1e-3 of one of them;
(b) the certificate of that solve re-solves the lower level independently and finds a value gap
    <= 1e-6 (and the follower's point feasible);
(c) the default strategy ("scholtes", default start) reaches the known optimum on most of them;
    the count asserted is the one measured, and the misses are named with their cause;
(d) no strategy ever beats a known global optimum while claiming a certified solution (a
    soundness check of both the library and the reference values);
and we document the classic case where the KKT reformulation is not equivalent (Dempe-Dutta).

Recipes. An MPCC obtained from a linear bilevel problem is non-convex and has local minima that
are genuine local optima of the bilevel problem; an NLP solver started at the default point
(all zeros) may end in one. Where that happens we say so and give the start or multistart that
was measured to work: a start at the centre of the upper-level box is used as the principled
alternative, and a seeded multistart where even that fails.
"""

from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np
import pytest

import bilevel as bl

from .literature_problems import DEMPE_DUTTA_2012, PROBLEMS, LiteratureProblem, build

OBJ_RTOL = 1e-4
POINT_TOL = 1e-3
GAP_TOL = 1e-6

BOX_CENTRE = "box_centre"

# key -> (strategy, solve kwargs, why). Problems not listed use ("scholtes", {}).
RECIPES: dict[str, tuple[str, dict[str, Any], str]] = {
    "shimizu_ishizuka_bard1997_v": (
        "scholtes",
        {BOX_CENTRE: True},
        "from x = 0 every strategy but fischer_burmeister stops at (x, y) = (1, 2), F = -7: a "
        "genuine local optimum of the bilevel problem (the LL is infeasible for x < 1 and F "
        "increases along the inducible region for x in [1, 2]); started at x = 5 all four "
        "strategies reach (4, 4)",
    ),
    "anandalingam_white1990": (
        "scholtes",
        {BOX_CENTRE: True},
        "from x = 0 direct, scholtes and penalty stop at the local optimum (0, 5), F = -15; "
        "from x = 25 all four strategies reach (16, 11), F = -49",
    ),
    "savard1989": (
        "scholtes",
        {BOX_CENTRE: True},
        "from x = 0 the strategies stop at F = -12 (scholtes, fischer_burmeister: x = (0.5, "
        "0.8)) or worse; from x = (5, 5) direct, scholtes and penalty reach F = -14.6",
    ),
    "aiyoshi_shimizu1984_ex2": (
        "scholtes",
        {"multistart": 5, "seed": 0},
        "from x = 0 and from the box centre, direct/scholtes/fischer_burmeister stop at x = (25, "
        "30), F = 5 (the value the literature/BOLIB reports): a local optimum where the upper "
        "constraint x1 + x2 + y1 - 2 y2 <= 40 blocks x1. penalty finds F = 0 from x = 0; "
        "scholtes with multistart=5 finds it for seeds 0, 3, 4, 6, 8, 9 of 0..9 (the multistart "
        "perturbation has scale 1, small against the box [0, 50]^2)",
    ),
}

# Measured with the default strategy from the default start (see RECIPES for the misses).
DEFAULT_MISSES = set(RECIPES)
DEFAULT_SOLVED_AT_LEAST = len(PROBLEMS) - len(DEFAULT_MISSES)  # 13 of 17


def _start(lp: LiteratureProblem, built) -> dict:
    lb, ub = np.array(lp.x_lb), np.array(lp.x_ub)
    centre = np.where(np.isfinite(lb) & np.isfinite(ub), 0.5 * (lb + ub), 0.0)
    # one key per scalar: a non-scalar casadi SX is not hashable as a dict key
    return {built.x[i]: centre[i] for i in range(lp.n_x)}


@functools.cache
def _solve(key: str, strategy: str, recipe: bool) -> tuple[LiteratureProblem, Any, Any]:
    """Solve once per (problem, strategy, recipe?) and share the result between tests."""
    lp = _BY_KEY[key]
    built = build(lp)
    kwargs: dict[str, Any] = {}
    if recipe and key in RECIPES:
        kwargs = dict(RECIPES[key][1])
    w0 = _start(lp, built) if kwargs.pop(BOX_CENTRE, False) else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bl.QualificationWarning)
        result = bl.solve(built.problem, strategy, warm_start=w0, **kwargs)
    return lp, built, result


_BY_KEY = {p.key: p for p in PROBLEMS}
_IDS = [p.key for p in PROBLEMS]


def _recipe_strategy(key: str) -> str:
    return RECIPES.get(key, ("scholtes", {}, ""))[0]


def _objective_ok(lp: LiteratureProblem, value: float) -> bool:
    return abs(value - lp.F_star) <= OBJ_RTOL * max(1.0, abs(lp.F_star))


def _point_error(lp: LiteratureProblem, built, result) -> float:
    """Distance (inf-norm over (x, y)) to the nearest listed global optimum."""
    found = np.concatenate(
        [np.atleast_1d(result.value(built.x)), np.atleast_1d(result.value(built.handle.y))]
    )
    optima = [(lp.x_star, lp.y_star), *lp.other_optima]
    return min(float(np.max(np.abs(found - np.array([*xs, *ys])))) for xs, ys in optima)


# --- (a) known optimum --------------------------------------------------------------------------
@pytest.mark.parametrize("key", _IDS, ids=_IDS)
def test_reaches_known_optimum(key: str) -> None:
    lp, built, res = _solve(key, _recipe_strategy(key), True)
    assert res.status == "solved", f"{key}: {res.status}"
    assert _objective_ok(lp, res.objective), (
        f"{key}: F = {res.objective!r}, known optimum {lp.F_star!r} ({lp.source})"
    )
    err = _point_error(lp, built, res)
    assert err <= POINT_TOL, (
        f"{key}: (x, y) = {res.value(built.x)}, {res.value(built.handle.y)} is {err:.2e} from "
        f"the known optimum/optima"
    )


# --- (b) certificate ----------------------------------------------------------------------------
@pytest.mark.parametrize("key", _IDS, ids=_IDS)
def test_certificate_lower_level_gap(key: str) -> None:
    _, _, res = _solve(key, _recipe_strategy(key), True)
    cert = res.certificate
    assert cert is not None and len(cert.lower_levels) == 1
    ll = cert.lower_levels[0]
    assert ll.solver_ok, f"{key}: independent lower-level solve failed ({ll.method})"
    assert ll.value_gap <= GAP_TOL, f"{key}: {cert}"
    assert ll.infeasibility <= GAP_TOL, f"{key}: {cert}"
    # a negative gap larger than the tolerance would mean y is infeasible yet "better"
    assert ll.value_gap >= -GAP_TOL, f"{key}: {cert}"


# --- (c) default strategy summary ---------------------------------------------------------------
def test_default_strategy_solves_most() -> None:
    solved, missed = [], []
    for key in _IDS:
        lp, _, res = _solve(key, "scholtes", False)
        ok = res.status == "solved" and _objective_ok(lp, res.objective)
        (solved if ok else missed).append(key)
    assert len(solved) >= DEFAULT_SOLVED_AT_LEAST, (
        f"scholtes (default start) reached {len(solved)}/{len(_IDS)}; missed {missed}"
    )
    # The misses are the known local-optimum traps documented in RECIPES, nothing else.
    unexpected = sorted(set(missed) - DEFAULT_MISSES)
    assert not unexpected, f"unexpected misses: {unexpected}"


# --- (d) soundness: no certified result beats a global optimum -----------------------------------
@pytest.mark.parametrize("strategy", sorted(bl.LOCAL_STRATEGIES))
def test_no_strategy_beats_known_optimum(strategy: str) -> None:
    offenders = []
    for key in _IDS:
        lp, _, res = _solve(key, strategy, False)
        if res.status != "solved" or res.certificate is None:
            continue
        if not res.certificate.ok(GAP_TOL):
            continue
        if res.objective < lp.F_star - OBJ_RTOL * max(1.0, abs(lp.F_star)):
            offenders.append((key, res.objective, lp.F_star))
    assert not offenders, f"{strategy}: certified objectives below the global optimum {offenders}"


# --- the KKT reformulation is not always equivalent ---------------------------------------------
def test_dempe_dutta_slater_failure_is_only_approached() -> None:
    """Dempe & Dutta (2012), Example 2.4: Slater fails, so the argmin y = 0 has no multiplier
    unless x = 0. The exact MPCC's feasible points all have x = 0 (F = 1), while the bilevel
    optimum is x = 1 (F = 0). The relaxed solve gets to F ~ 0 only by letting the multiplier
    diverge and leaving y^2 <= 0 violated within the 1e-6 feasibility tolerance: the optimum is
    approached, not attained. The qualification check says so beforehand."""
    lp = DEMPE_DUTTA_2012
    built = build(lp)
    ll = built.handle.lower_level
    with pytest.warns(bl.QualificationWarning, match="Slater"):
        report = ll.check(np.array([[1.0], [0.5]]))
    assert report is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bl.solve(built.problem, "scholtes")
    assert abs(res.objective - lp.F_star) <= 1e-6
    assert abs(res.value(built.x) - 1.0) <= 1e-3
    lam = float(res.value(built.handle.lam))
    y = float(res.value(built.handle.y))
    assert lam > 1e3, f"multiplier {lam} should be diverging"
    assert y != 0.0 and y**2 <= 1e-6, "y sits inside the feasibility tolerance, not at 0"
    # the exact KKT system at y = 0 forces x = 0
    assert abs(res.value(built.x) ** 2 + 2 * lam * y) <= 1e-6
    # the certificate flags it: y_found beats the true argmin y* = 0 thanks to its infeasibility
    (ll_cert,) = res.certificate.lower_levels
    assert ll_cert.value_gap < -1e-6
    assert any("beats the independent argmin" in w for w in ll_cert.warnings), str(res.certificate)
