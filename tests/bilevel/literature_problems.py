"""Classic small bilevel problems with convex lower levels and known optima, as data.

Every problem is written once as plain Python callables F(x, y), f(x, y), g(x, y) (lower-level
inequalities, g <= 0), h(x, y) (lower-level equalities) and G(x, y) (upper-level inequalities,
G <= 0) that only use arithmetic, so the same callables build the CasADi model (`build`) and can be
evaluated on NumPy arrays by an independent brute-force check.

Sources. Most problems are taken as coded in BASBLib (Paulavicius, Kleniati, Adjiman: "BASBL:
Branch-And-Sandwich BiLevel solver. II. Implementation and computational study with the BASBLib
test set", 2017; https://github.com/basblsolver/BASBLib) or in BOLIB (Zhou, Zemkoho, Tin: "BOLIB:
Bilevel Optimization LIBrary of test problems", 2020, in Bilevel Optimization, Springer). Both
libraries add explicit bounds (e.g. 0 <= y <= 10) to make every level compact; those bounds are
kept here, so the problem solved is the library's, and the `source` field names the original
publication the library cites. Optimistic semantics throughout: when the lower level has several
solutions, the one best for the upper level counts.

Verification. Every `F_star` (and point) below was re-derived independently of `bilevel`, by a
script that (1) grids the upper-level variables, solves the lower level at each grid point with
SciPy's HiGHS LP solver (linear lower levels) or with cvxpy/Clarabel (quadratic ones), then
minimises F over the lower-level optimal set (the optimistic choice), and refines the grid around
the best point; and (2) for the linear-linear problems also enumerates all vertices of the
high-point polyhedron {(x, y): all constraints} and keeps the best bilevel-feasible one (an LP-LP
optimum is attained at such a vertex). The `check` field says what was done for each problem.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

import bilevel as bl

Fn = Callable[[Any, Any], Any]
VecFn = Callable[[Any, Any], Sequence[Any]]


def _none(x: Any, y: Any) -> list[Any]:
    return []


@dataclass(frozen=True)
class LiteratureProblem:
    """One bilevel problem: min_x F(x, y) s.t. G <= 0, x in [x_lb, x_ub], y in argmin LL(x)."""

    key: str
    source: str  # original publication (author, year, title, example number)
    library: str  # where the coded data was taken from
    n_x: int
    n_y: int
    F: Fn
    f: Fn
    g: VecFn
    x_lb: tuple[float, ...]
    x_ub: tuple[float, ...]
    F_star: float
    x_star: tuple[float, ...]  # one optimal point (upper variables)
    y_star: tuple[float, ...]  # ... and the lower-level response there
    check: str  # how F_star / the point were verified independently
    G: VecFn = _none
    h: VecFn = _none
    unique: bool = True  # is the optimal (x, y) unique? (else only the objective is compared)
    other_optima: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...] = ()
    kind: str = "LP-LP"  # upper-lower type
    note: str = ""  # known issues of the problem or of its KKT reformulation
    x_init: tuple[float, ...] | None = None
    y_init: tuple[float, ...] | None = None
    solve_kwargs: dict[str, Any] = field(default_factory=dict)  # e.g. multistart hints

    @property
    def n_g(self) -> int:
        return len(self.g(np.zeros(self.n_x), np.zeros(self.n_y)))


@dataclass
class Built:
    problem: bl.BilevelProblem
    x: ca.SX  # upper-level variables
    handle: bl.LowerLevelHandle  # .y is the follower's response


def build(lp: LiteratureProblem) -> Built:
    """The `bilevel` model of a literature problem."""
    y = ca.SX.sym("y", lp.n_y)
    q = ca.SX.sym("q", lp.n_x)
    qs = [q[i] for i in range(lp.n_x)]
    ys = [y[j] for j in range(lp.n_y)]
    g = list(lp.g(qs, ys))
    h = list(lp.h(qs, ys))
    follower = bl.ConvexLowerLevel(
        variables=y,
        parameters=q,
        objective=lp.f(qs, ys),
        inequalities=g or None,
        equalities=h or None,
        name=f"{lp.key}_ll",
    )
    prob = bl.BilevelProblem(name=lp.key)
    x = prob.variable("x", lp.n_x, lb=list(lp.x_lb), ub=list(lp.x_ub), init=lp.x_init)
    handle = prob.add_lower_level(follower, parameters=x, name="follower", y_init=lp.y_init)
    xs = [x[i] for i in range(lp.n_x)]
    yv = [handle.y[j] for j in range(lp.n_y)]
    prob.minimize(lp.F(xs, yv))
    for c in lp.G(xs, yv):
        prob.subject_to(c)
    return Built(prob, x, handle)


def _box(y: Sequence[Any], lo: float, hi: float) -> list[Any]:
    """lo <= y_j <= hi as g <= 0 rows."""
    return [lo - yj for yj in y] + [yj - hi for yj in y]


_VERTEX = (
    "verified: vertex enumeration of the high-point polyhedron (every choice of n+m active "
    "constraints), keeping vertices where y is a lower-level optimum (HiGHS), gives F_star at "
    "the stated point; a grid over x (3001 points in 1-D, 101 x 101 in 2-D, then refined) with "
    "the LL and the optimistic second stage solved by HiGHS agrees"
)


PROBLEMS: list[LiteratureProblem] = [
    LiteratureProblem(
        key="bard1988_ex1",
        source=(
            "Bard, J. F. (1988). Convex two-level optimization. Mathematical Programming 40, "
            "15-27, Example 1 (also MacMPEC 'bard1', BOLIB 'Bard1988Ex1')"
        ),
        library="examples/bard1988_ex1.py of this repository / MacMPEC bard1",
        kind="QP-QP",
        n_x=1,
        n_y=1,
        F=lambda x, y: (x[0] - 5) ** 2 + (2 * y[0] + 1) ** 2,
        f=lambda x, y: (y[0] - 1) ** 2 - 1.5 * x[0] * y[0],
        g=lambda x, y: [
            -3 * x[0] + y[0] + 3,
            x[0] - 0.5 * y[0] - 4,
            x[0] + y[0] - 7,
            -y[0],
        ],
        x_lb=(0.0,),
        x_ub=(np.inf,),
        F_star=17.0,
        x_star=(1.0,),
        y_star=(0.0,),
        check=(
            "verified: grid x in [0, 50] step 1/60 + refinement (the LL is infeasible outside "
            "[1, 7]) with the strongly convex LL solved by cvxpy/Clarabel; best F = 17 at x = 1"
        ),
    ),
    LiteratureProblem(
        key="clark_westerberg1988",
        source=(
            "Clark, P. A., Westerberg, A. W. (1988). A note on the optimality conditions for the "
            "bilevel programming problem. Naval Research Logistics 35(5), 413-418"
        ),
        library="BASBLib cw_1988_01",
        n_x=1,
        n_y=1,
        F=lambda x, y: x[0] - 4 * y[0],
        f=lambda x, y: y[0],
        g=lambda x, y: (
            [
                -2 * x[0] + y[0],
                2 * x[0] + 5 * y[0] - 108,
                2 * x[0] - 3 * y[0] + 4,
            ]
            + _box(y, 0.0, 30.0)
        ),
        x_lb=(0.0,),
        x_ub=(30.0,),
        F_star=-37.0,
        x_star=(19.0,),
        y_star=(14.0,),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="liu_hart1994",
        source=(
            "Liu, Y.-H., Hart, S. M. (1994). Characterizing an optimal solution to the linear "
            "bilevel programming problem. European Journal of Operational Research 73(1), "
            "164-166"
        ),
        library="BASBLib lh_1994_01",
        n_x=1,
        n_y=1,
        F=lambda x, y: -x[0] - 3 * y[0],
        f=lambda x, y: y[0],
        g=lambda x, y: (
            [
                -x[0] + y[0] - 3,
                x[0] + 2 * y[0] - 12,
                4 * x[0] - y[0] - 12,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0,),
        x_ub=(10.0,),
        F_star=-16.0,
        x_star=(4.0,),
        y_star=(4.0,),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="shimizu_ishizuka_bard1997_v",
        source=(
            "Shimizu, K., Ishizuka, Y., Bard, J. F. (1997). Nondifferentiable and Two-Level "
            "Mathematical Programming, Kluwer, Example 16.1.1; also Bard (1998), Practical "
            "Bilevel Optimization, Example 5.1.1 - in the corrected form BASBLib calls "
            "sib_1997_02v"
        ),
        library="BASBLib sib_1997_02v",
        note=(
            "BASBLib reports that the problem as printed (fourth LL constraint -3x + 2y + 4 <= "
            "0) has optimum F = -2 at (2, 1), and that the literature's (4, 4), F = -12 belongs "
            "to the version with 3x - 2y - 4 <= 0, which is the one coded here (our grid check "
            "confirms both statements)"
        ),
        n_x=1,
        n_y=1,
        F=lambda x, y: x[0] - 4 * y[0],
        f=lambda x, y: y[0],
        g=lambda x, y: (
            [
                -x[0] - y[0] + 3,
                -2 * x[0] + y[0],
                2 * x[0] + y[0] - 12,
                3 * x[0] - 2 * y[0] - 4,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0,),
        x_ub=(10.0,),
        F_star=-12.0,
        x_star=(4.0,),
        y_star=(4.0,),
        check=(
            _VERTEX + "; the same two checks on the printed version give F = -2 at (2, 1), and "
            "there the follower answers x = 4 with y = 0"
        ),
    ),
    LiteratureProblem(
        key="bard1984_ex1",
        source=(
            "Bard, J. F. (1984). Optimality conditions for the bilevel programming problem. "
            "Naval Research Logistics Quarterly 31, 13-26, Example 1"
        ),
        library="BASBLib b_1984_01",
        n_x=1,
        n_y=1,
        F=lambda x, y: x[0] + y[0],
        f=lambda x, y: -5 * x[0] - y[0],
        g=lambda x, y: (
            [
                -x[0] - 0.5 * y[0] + 2,
                -0.25 * x[0] + y[0] - 2,
                x[0] + 0.5 * y[0] - 8,
                x[0] - 2 * y[0] - 2,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0,),
        x_ub=(10.0,),
        F_star=28.0 / 9.0,  # 3.111 in BASBLib; exact: x = 8/9, y = 2 + x/4 = 20/9
        x_star=(8.0 / 9.0,),
        y_star=(20.0 / 9.0,),
        check=_VERTEX + "; exact values from the active set {LL con 1, LL con 2}",
    ),
    LiteratureProblem(
        key="anandalingam_white1990",
        source=(
            "Anandalingam, G., White, D. J. (1990). A solution method for the linear static "
            "Stackelberg problem using penalty functions. IEEE Transactions on Automatic "
            "Control 35(10), 1170-1173"
        ),
        library="BASBLib aw_1990_01",
        n_x=1,
        n_y=1,
        F=lambda x, y: -x[0] - 3 * y[0],
        f=lambda x, y: -x[0] + 3 * y[0],
        g=lambda x, y: (
            [
                -x[0] - 2 * y[0] + 10,
                x[0] - 2 * y[0] - 6,
                2 * x[0] - y[0] - 21,
                x[0] + 2 * y[0] - 38,
                -x[0] + 2 * y[0] - 18,
            ]
            + _box(y, 0.0, 50.0)
        ),
        x_lb=(0.0,),
        x_ub=(50.0,),
        F_star=-49.0,
        x_star=(16.0,),
        y_star=(11.0,),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="clark_westerberg1990",
        source=(
            "Clark, P. A., Westerberg, A. W. (1990). Bilevel programming for steady-state "
            "chemical process design - I. Fundamentals and algorithms. Computers & Chemical "
            "Engineering 14(1), 87-97, Sect. 3.1 (multiple inner problem optima)"
        ),
        library="BASBLib cw_1990_01 (y bounded by 4 as in its variable declarations)",
        note=(
            "y2 does not enter the follower's objective, so the follower's optimum is a "
            "segment; the optimistic choice y2 = 2 is what the KKT reformulation finds"
        ),
        n_x=1,
        n_y=2,
        F=lambda x, y: -x[0] - 3 * y[0] + 2 * y[1],
        f=lambda x, y: -y[0],
        g=lambda x, y: (
            [
                -2 * x[0] + y[0] + 4 * y[1] - 16,
                8 * x[0] + 3 * y[0] - 2 * y[1] - 48,
                -2 * x[0] + y[0] - 3 * y[1] + 12,
            ]
            + _box(y, 0.0, 4.0)
        ),
        x_lb=(0.0,),
        x_ub=(8.0,),
        F_star=-13.0,
        x_star=(5.0,),
        y_star=(4.0, 2.0),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="bard_falk1982_ex2",
        source=(
            "Bard, J. F., Falk, J. E. (1982). An explicit solution to the multi-level "
            "programming problem. Computers & Operations Research 9(1), 77-100, Example 2"
        ),
        library="BASBLib bf_1982_02",
        note=(
            "the lower level has a constraint x1 + x2 <= 2 on the leader's variables only "
            "(kept in the lower level, as in the source)"
        ),
        n_x=2,
        n_y=2,
        F=lambda x, y: -2 * x[0] + x[1] + 0.5 * y[0],
        f=lambda x, y: x[0] + x[1] - 4 * y[0] + y[1],
        g=lambda x, y: (
            [
                -2 * x[0] + y[0] - y[1] + 2.5,
                x[0] - 3 * x[1] + y[1] - 2,
                x[0] + x[1] - 2,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0, 0.0),
        x_ub=(10.0, 10.0),
        F_star=-3.25,
        x_star=(2.0, 0.0),
        y_star=(1.5, 0.0),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="bard_falk1982_ex1",
        source=(
            "Bard, J. F., Falk, J. E. (1982). An explicit solution to the multi-level "
            "programming problem. Computers & Operations Research 9(1), 77-100, Example 1"
        ),
        library="BASBLib bf_1982_01",
        n_x=2,
        n_y=3,
        F=lambda x, y: -8 * x[0] - 4 * x[1] + 4 * y[0] - 40 * y[1] + 4 * y[2],
        f=lambda x, y: x[0] + 2 * x[1] + y[0] + y[1] + 2 * y[2],
        g=lambda x, y: (
            [
                -y[0] + y[1] + y[2] - 1,
                2 * x[0] - y[0] + 2 * y[1] - 0.5 * y[2] - 1,
                2 * x[1] + 2 * y[0] - y[1] - 0.5 * y[2] - 1,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0, 0.0),
        x_ub=(10.0, 10.0),
        F_star=-26.0,
        x_star=(0.0, 0.9),
        y_star=(0.0, 0.6, 0.4),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="candler_townsley1982",
        source=(
            "Candler, W., Townsley, R. (1982). A linear two-level programming problem. "
            "Computers & Operations Research 9(1), 59-76, Sect. 6 (numerical example; slack "
            "form with equality constraints)"
        ),
        library="BASBLib ct_1982_01",
        note="lower level in equality (slack) form: exercises the equality multipliers nu",
        n_x=2,
        n_y=6,
        F=lambda x, y: -8 * x[0] - 4 * x[1] + 4 * y[0] - 40 * y[1] - 4 * y[2],
        f=lambda x, y: x[0] + 2 * x[1] + y[0] + y[1] + 2 * y[2],
        g=lambda x, y: _box(y, 0.0, 10.0),
        h=lambda x, y: [
            -y[0] + y[1] + y[2] + y[3] - 1,
            2 * x[0] - y[0] + 2 * y[1] - 0.5 * y[2] + y[4] - 1,
            2 * x[1] + 2 * y[0] - y[1] - 0.5 * y[2] + y[5] - 1,
        ],
        x_lb=(0.0, 0.0),
        x_ub=(10.0, 10.0),
        F_star=-29.2,
        x_star=(0.0, 0.9),
        y_star=(0.0, 0.6, 0.4, 0.0, 0.0, 0.0),
        check=_VERTEX + " (the 3 equalities always active)",
    ),
    LiteratureProblem(
        key="savard1989",
        source=(
            "Savard, G. (1989). Contribution a la programmation mathematique a deux niveaux. "
            "PhD thesis, Ecole Polytechnique de Montreal"
        ),
        library="BASBLib s_1989_01",
        note="has an upper-level constraint coupling x and y",
        n_x=2,
        n_y=3,
        F=lambda x, y: -8 * x[0] - 4 * x[1] + 4 * y[0] - 40 * y[1] + 4 * y[2],
        G=lambda x, y: [x[0] + 2 * x[1] - y[2] - 1.3],
        f=lambda x, y: 2 * y[0] + y[1] + 2 * y[2],
        g=lambda x, y: (
            [
                -y[0] + y[1] + y[2] - 1,
                4 * x[0] - 2 * y[0] + 4 * y[1] - y[2] - 2,
                4 * x[1] + 4 * y[0] - 2 * y[1] - y[2] - 2,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0, 0.0),
        x_ub=(10.0, 10.0),
        F_star=-14.6,
        x_star=(0.0, 0.65),
        y_star=(0.0, 0.3, 0.0),
        check=(
            _VERTEX + "; the grid needs x in [0, 1]^2 at step 0.005: at step 0.1 it misses the "
            "thin optimal region and finds only the local value -12 at x = (0.5, 0.8)"
        ),
    ),
    LiteratureProblem(
        key="bard1991_ex22",
        source=(
            "Bard, J. F. (1991). Some properties of the bilevel programming problem. Journal of "
            "Optimization Theory and Applications 68(2), 371-378, Example 2.2"
        ),
        library="BASBLib b_1991_01",
        note="two global optima: (x, y) = (1; 0, 0) and (0; 0, 1), both F = -1",
        unique=False,
        n_x=1,
        n_y=2,
        F=lambda x, y: -x[0] + 10 * y[0] - y[1],
        f=lambda x, y: -y[0] - y[1],
        g=lambda x, y: (
            [
                x[0] + y[0] - 1,
                x[0] + y[1] - 1,
                y[0] + y[1] - 1,
            ]
            + _box(y, 0.0, 10.0)
        ),
        x_lb=(0.0,),
        x_ub=(10.0,),
        F_star=-1.0,
        x_star=(1.0,),
        y_star=(0.0, 0.0),
        other_optima=(((0.0,), (0.0, 1.0)),),
        check=_VERTEX,
    ),
    LiteratureProblem(
        key="bard1991_ex21",
        source=(
            "Bard, J. F. (1991). Some properties of the bilevel programming problem. Journal of "
            "Optimization Theory and Applications 68(2), 371-378, Example 2.1; also Bard "
            "(1998), Practical Bilevel Optimization, Example 8.1.1"
        ),
        library="BASBLib b_1991_02",
        kind="LP-LP (bilinear in x, y)",
        note=(
            "at the optimum x = 2 the follower is indifferent between y1 and y2 (cost 2 each), "
            "so its optimal set is a segment and the optimistic choice y = (6, 0) is selected; "
            "for x > 2 the follower's answer is unique"
        ),
        n_x=1,
        n_y=2,
        F=lambda x, y: x[0] + y[1],
        f=lambda x, y: 2 * y[0] + x[0] * y[1],
        g=lambda x, y: [x[0] - y[0] - y[1] + 4] + _box(y, 0.0, 10.0),
        x_lb=(2.0,),
        x_ub=(4.0,),
        F_star=2.0,
        x_star=(2.0,),
        y_star=(6.0, 0.0),
        check=(
            "verified: grid x in [2, 4] step 2/3000 + refinement with the LP lower level solved "
            "by HiGHS and the optimistic second stage (min F over the LL optimal face) by HiGHS; "
            "best F = 2 at x = 2, y = (6, 0); by hand, F = x for x > 2"
        ),
    ),
    LiteratureProblem(
        key="aiyoshi_shimizu1984_ex2",
        source=(
            "Aiyoshi, E., Shimizu, K. (1984). A solution method for the static constrained "
            "Stackelberg problem via penalty method. IEEE Transactions on Automatic Control "
            "29(12), 1111-1114, Example 2"
        ),
        library="BASBLib as_1984_01",
        kind="LP-QP",
        note=(
            "two global optima with F = 0 (x = (0, 0) and x = (0, 30)); BOLIB's entry "
            "AiyoshiShimizu1984Ex2 lists F = 5 at x = (25, 30), y = (5, 10), which is feasible "
            "but not optimal for these data"
        ),
        unique=False,
        n_x=2,
        n_y=2,
        F=lambda x, y: 2 * x[0] + 2 * x[1] - 3 * y[0] - 3 * y[1] - 60,
        G=lambda x, y: [x[0] + x[1] + y[0] - 2 * y[1] - 40],
        f=lambda x, y: (y[0] - x[0] + 20) ** 2 + (y[1] - x[1] + 20) ** 2,
        g=lambda x, y: [-x[0] + 2 * y[0] + 10, -x[1] + 2 * y[1] + 10] + _box(y, -10.0, 20.0),
        x_lb=(0.0, 0.0),
        x_ub=(50.0, 50.0),
        F_star=0.0,
        x_star=(0.0, 0.0),
        y_star=(-10.0, -10.0),
        other_optima=(((0.0, 30.0), (-10.0, 10.0)),),
        check=(
            "verified: grid over [0, 50]^2 step 0.5 (+ refinement) with the strongly convex LL "
            "solved by cvxpy/Clarabel: best F = 0 at x = (0, 0); analytically the LL separates, "
            "y_i = clip(x_i - 20, -10, (x_i - 10)/2), F = c(x1) + c(x2) - 60 with c piecewise "
            "linear, minimal (= 30) exactly at x_i in {0, 30}; of those four points only (0, 0) "
            "and (0, 30) satisfy the upper constraint, so these are the two global optima, and "
            "(25, 30) with F = 5 is a local optimum where that constraint stops x1"
        ),
    ),
    LiteratureProblem(
        key="shimizu_aiyoshi1981_ex2",
        source=(
            "Shimizu, K., Aiyoshi, E. (1981). A new computational method for Stackelberg and "
            "min-max problems by use of a penalty method. IEEE Transactions on Automatic "
            "Control 26(2), 460-466, Example 2"
        ),
        library="BOLIB ShimizuAiyoshi1981Ex2",
        kind="QP-QP",
        n_x=2,
        n_y=2,
        F=lambda x, y: (x[0] - 30) ** 2 + (x[1] - 20) ** 2 - 20 * y[0] + 20 * y[1],
        G=lambda x, y: [30 - x[0] - 2 * x[1], x[0] + x[1] - 25, x[1] - 15],
        f=lambda x, y: (x[0] - y[0]) ** 2 + (x[1] - y[1]) ** 2,
        g=lambda x, y: _box(y, 0.0, 10.0),
        x_lb=(-np.inf, -np.inf),
        x_ub=(np.inf, np.inf),
        F_star=225.0,
        x_star=(20.0, 5.0),
        y_star=(10.0, 5.0),
        check=(
            "verified: grid x1 in [0, 25] step 0.25, x2 in [0, 15] step 0.25 (covers the "
            "upper-level feasible triangle) + refinement, LL (projection onto [0, 10]^2) by "
            "cvxpy/Clarabel; best F = 225 at x = (20, 5)"
        ),
    ),
    LiteratureProblem(
        key="bard_book1998",
        source=(
            "Bard, J. F. (1998). Practical Bilevel Optimization, Kluwer/Springer (the Aiyoshi-"
            "Shimizu problem with the levels' objectives exchanged)"
        ),
        library="BOLIB BardBook1998",
        kind="QP-LP",
        n_x=2,
        n_y=2,
        F=lambda x, y: (y[0] - x[0] + 20) ** 2 + (y[1] - x[1] + 20) ** 2,
        f=lambda x, y: 2 * x[0] + 2 * x[1] - 3 * y[0] - 3 * y[1] - 60,
        g=lambda x, y: (
            [
                x[0] + x[1] + y[0] - 2 * y[1] - 40,
                2 * y[0] - x[0] + 10,
                2 * y[1] - x[1] + 10,
            ]
            + _box(y, -10.0, 20.0)
        ),
        x_lb=(0.0, 0.0),
        x_ub=(50.0, 50.0),
        F_star=0.0,
        x_star=(25.0, 30.0),
        y_star=(5.0, 10.0),
        check=(
            "verified: grid over [0, 50]^2 step 0.5 + refinement, LP lower level by "
            "cvxpy/Clarabel with the optimistic second stage (min F over the LL optimal face); "
            "best F = 0 at x = (25, 30), y = (5, 10) (F >= 0 everywhere, as a sum of squares)"
        ),
    ),
    LiteratureProblem(
        key="bard1988_ex3",
        source=(
            "BOLIB 'Bard1988Ex3' (after Bard, J. F. (1988), Convex two-level optimization, "
            "Mathematical Programming 40, 15-27, Example 3); BOLIB lists F = -12.68 as optimal"
        ),
        library="BOLIB Bard1988Ex3",
        note=(
            "not to be confused with BASBLib a_1999_01 (Amouzegar 1999, Example 2), whose upper "
            "objective has -3 x2^2 instead of -3 x2 and whose optimum is -18.687; BASBLib notes "
            "that -12.68 is what Amouzegar reported. For the BOLIB data coded here -12.6787 is "
            "the global optimum (grid check)"
        ),
        kind="NLP-QP (non-convex upper level)",
        n_x=2,
        n_y=2,
        F=lambda x, y: -(x[0] ** 2) - 3 * x[1] - 4 * y[0] + y[1] ** 2,
        G=lambda x, y: [x[0] ** 2 + 2 * x[1] - 4],
        f=lambda x, y: 2 * x[0] ** 2 + y[0] ** 2 - 5 * y[1],
        g=lambda x, y: [
            -(x[0] ** 2) + 2 * x[0] - x[1] ** 2 + 2 * y[0] - y[1] - 3,
            -x[1] - 3 * y[0] + 4 * y[1] + 4,
            -y[0],
            -y[1],
        ],
        x_lb=(0.0, 0.0),
        x_ub=(np.inf, np.inf),
        # exact: x = (0, 2), y1 = 15/8, y2 = (3 y1 - 2)/4 = 29/32; F = (29/32)^2 - 7.5 - 6
        F_star=(29.0 / 32.0) ** 2 - 13.5,
        x_star=(0.0, 2.0),
        y_star=(15.0 / 8.0, 29.0 / 32.0),
        check=(
            "verified: grid over [0, 2]^2 step 0.02 (+ refinement; points violating "
            "x1^2 + 2 x2 <= 4 skipped), LL by cvxpy/Clarabel; best F = -12.678711 at x = (0, 2). "
            "The LL has a unique solution (y2 sits on its upper bound (3 y1 + x2 - 4)/4 and y1 "
            "minimises a strictly convex function on that edge); an optimistic second stage with "
            "a 1e-8 tolerance on the LL value must not be used here: it drifts y by 1e-4 and F by "
            "-3e-4"
        ),
    ),
]


# Not one of the counted problems: the textbook example where the KKT reformulation is *not*
# equivalent to the bilevel problem because the convex lower level violates Slater's condition.
DEMPE_DUTTA_2012 = LiteratureProblem(
    key="dempe_dutta2012_ex24",
    source=(
        "Dempe, S., Dutta, J. (2012). Is bilevel programming a special case of a mathematical "
        "program with complementarity constraints? Mathematical Programming 131, 37-48, "
        "Example 2.4"
    ),
    library="BOLIB DempeDutta2012Ex24",
    kind="QP-QCQP (Slater fails)",
    note=(
        "the only lower-level feasible point is y = 0 (y^2 <= 0), so every x is bilevel feasible "
        "and the optimum is x = 1, y = 0, F = 0; but the KKT stationarity x^2 + 2 lam y = 0 at "
        "y = 0 forces x = 0, so the MPCC's only feasible points have x = 0 and F = 1"
    ),
    n_x=1,
    n_y=1,
    F=lambda x, y: (x[0] - 1) ** 2 + y[0] ** 2,
    f=lambda x, y: x[0] ** 2 * y[0],
    g=lambda x, y: [y[0] ** 2],
    x_lb=(-np.inf,),
    x_ub=(np.inf,),
    F_star=0.0,
    x_star=(1.0,),
    y_star=(0.0,),
    check="analytic (see note)",
)

BY_KEY: dict[str, LiteratureProblem] = {p.key: p for p in PROBLEMS}
