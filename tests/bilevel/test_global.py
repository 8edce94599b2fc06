"""The global (mixed-integer) strategies: literature optima with a proof, a property test against
local answers and vertex enumeration, warm starts both ways, time limits, refusals.

Every literature problem whose upper level is linear or convex quadratic with linear constraints
and whose lower level is an LP or convex QP with linear constraints (16 of the 17: all but the
non-convex Bard 1988 Ex. 3) must reach its independently verified optimum with a proven zero gap
(up to `GAP_TOL`, the rounding of the solvers' bounds) under "global" and "sos1". "big_m" finds
no LP bound for the multipliers of these lower levels (each is boxed, so a multiplier pair can
grow without limit on the relaxation); the test checks that claim with SciPy's LP solver and then
solves with a declared multiplier bound.
"""

from __future__ import annotations

import itertools
import warnings

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import bilevel as bl

from .literature_problems import PROBLEMS, LiteratureProblem, build
from .test_literature import GAP_TOL as LL_GAP_TOL
from .test_literature import POINT_TOL, _objective_ok, _point_error

GAP_TOL = 1e-9  # MIP gap counted as zero (rounding of primal and dual bounds)
IN_CLASS = [p for p in PROBLEMS if not p.kind.startswith("NLP")]
OUT_OF_CLASS = [p for p in PROBLEMS if p.kind.startswith("NLP")]
DECLARED_MULTIPLIER_BOUND = 1e3


def _solve(lp: LiteratureProblem, strategy: str, **kwargs):
    built = build(lp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bl.QualificationWarning)
        return built, bl.solve(built.problem, strategy, **kwargs)


def _assert_proven_optimum(lp: LiteratureProblem, built, res) -> None:
    opt = res.certificate.optimality
    assert res.status == "solved", f"{lp.key}: {res.status} ({opt})"
    assert opt.proven and opt.status == "optimal", f"{lp.key}: {opt}"
    assert 0.0 <= opt.gap <= GAP_TOL, f"{lp.key}: gap {opt.gap}"
    assert opt.bound <= res.objective + GAP_TOL * max(1.0, abs(res.objective))
    assert _objective_ok(lp, res.objective), f"{lp.key}: F = {res.objective}, F* = {lp.F_star}"
    assert _point_error(lp, built, res) <= POINT_TOL, lp.key
    (ll,) = res.certificate.lower_levels  # the usual argmin check, independently re-solved
    assert ll.solver_ok and abs(ll.value_gap) <= LL_GAP_TOL and ll.infeasibility <= LL_GAP_TOL
    assert res.certificate.ok(LL_GAP_TOL), str(res.certificate)


# --- literature ---------------------------------------------------------------------------------
@pytest.mark.parametrize("strategy", ["global", "sos1"])
@pytest.mark.parametrize("lp", IN_CLASS, ids=[p.key for p in IN_CLASS])
def test_literature_problem_reaches_its_optimum_with_a_proof(lp, strategy):
    built, res = _solve(lp, strategy)
    _assert_proven_optimum(lp, built, res)
    opt = res.certificate.optimality
    assert len(opt.pairs) == built.handle.lower_level.n_g  # one bound record per pair
    assert opt.solver == ("scip" if any(pb.form == "sos1" for pb in opt.pairs) else "highs")
    assert opt.problem_class.endswith("QP" if "QP-" in lp.kind else "LP")


def _relaxation_max_is_unbounded(solver: bl.MixedIntegerSolver, pair: int, side: str) -> bool:
    """Independent check with SciPy (HiGHS via linprog): is max side_i over the LP relaxation
    with the other side at 0 unbounded?"""
    d = solver.program.numbers(solver.mpcc.p0)
    JG, JH = d.JG.toarray(), d.JH.toarray()
    J, other, off_o = (JG, JH, d.h0) if side == "G" else (JH, JG, d.g0)
    A = d.A.toarray()
    fin_u, fin_l = np.isfinite(d.ubg), np.isfinite(d.lbg)
    A_ub = np.vstack([A[fin_u], -A[fin_l], -JG, -JH])
    b_ub = np.concatenate([(d.ubg - d.a)[fin_u], -(d.lbg - d.a)[fin_l], d.g0, d.h0])
    res = linprog(-J[pair], A_ub=A_ub, b_ub=b_ub, A_eq=other[pair][None, :],
                  b_eq=[-off_o[pair]], bounds=list(zip(d.lbz, d.ubz, strict=True)),
                  method="highs")
    return res.status == 3


@pytest.mark.parametrize("lp", IN_CLASS, ids=[p.key for p in IN_CLASS])
def test_big_m_names_an_unbounded_pair_and_solves_with_a_declared_bound(lp):
    built = build(lp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bl.QualificationWarning)
        solver = bl.MixedIntegerSolver(built.problem.to_mpcc(), "big_m")
    names = solver.program.pair_names
    try:
        solver.solve()
    except bl.BigMError as exc:
        text = str(exc)
        hit = [i for i, n in enumerate(names) if f"pair '{n}'" in text]
        assert len(hit) == 1, text
        side = "H" if "side H" in text else "G"
        assert _relaxation_max_is_unbounded(solver, hit[0], side), text
        assert "declare a bound" in text and "'sos1'" in text
    built.problem.subject_to(built.handle.lam, ub=DECLARED_MULTIPLIER_BOUND)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bl.QualificationWarning)
        res = bl.solve(built.problem, "big_m")
    _assert_proven_optimum(lp, built, res)
    opt = res.certificate.optimality
    assert {pb.form for pb in opt.pairs} <= {"big_m", "fixed"}
    for pb in opt.pairs:
        if pb.form == "big_m":  # the big-M used is the LP bound with its margin
            assert np.isfinite(pb.M_G) and pb.M_G >= pb.G_max and pb.M_H >= pb.H_max
            assert pb.H_max <= DECLARED_MULTIPLIER_BOUND * (1 + 1e-9)
    assert opt.solver == ("scip" if "QP-" in lp.kind else "highs")


@pytest.mark.parametrize("lp", OUT_OF_CLASS, ids=[p.key for p in OUT_OF_CLASS])
def test_out_of_class_literature_problem_is_refused_by_name(lp):
    built = build(lp)
    with pytest.raises(bl.ProblemClassError) as info:
        bl.MixedIntegerSolver(built.problem.to_mpcc(), "global")
    text = str(info.value)
    assert text.startswith(f"{lp.key}: outside the class")
    # Bard 1988 Ex. 3: x1^2 in the upper constraint and in the follower's first row
    assert "constraint 'c0' is not linear" in text and "sq(x_0)" in text
    assert "pair 'follower: g[0]'" in text


# --- random bilevel LPs: global <= every certified local answer, = vertex enumeration ----------
@st.composite
def small_bilevel_lps(draw):
    """min c'x + e'y s.t. x in [0, 5]^n_x, y in argmin {d'y : A y <= b + B x, 0 <= y <= 5},
    integer data (clean vertices)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    n_x, n_y, m = draw(st.integers(1, 2)), draw(st.integers(1, 2)), draw(st.integers(1, 3))
    return {
        "A": rng.integers(-3, 4, (m, n_y)).astype(float),
        "B": rng.integers(-3, 4, (m, n_x)).astype(float),
        "b": rng.integers(1, 8, m).astype(float),
        "d": rng.integers(-3, 4, n_y).astype(float),
        "c": rng.integers(-3, 4, n_x).astype(float),
        "e": rng.integers(-3, 4, n_y).astype(float),
    }


BOX = 5.0


def _model(data):
    A, B, b, d = data["A"], data["B"], data["b"], data["d"]
    n_y, n_x = A.shape[1], B.shape[1]
    y, q = ca.SX.sym("y", n_y), ca.SX.sym("q", n_x)
    rows = ca.mtimes(ca.DM(A), y) - ca.DM(b) - ca.mtimes(ca.DM(B), q)
    ll = bl.ConvexLowerLevel(y, q, ca.dot(ca.DM(d), y), ca.vertcat(rows, -y, y - BOX), name="ll")
    prob = bl.BilevelProblem(name="random_blp")
    x = prob.variable("x", n_x, lb=0, ub=BOX)
    h = prob.add_lower_level(ll, parameters=x, name="follower")
    prob.minimize(ca.dot(ca.DM(data["c"]), x) + ca.dot(ca.DM(data["e"]), h.y))
    return prob, x, h


def _enumerate_vertices(data) -> float:
    """Best upper objective over the vertices (x, y) of the high-point polyhedron where y is a
    lower-level optimum (an optimistic LP-LP optimum is attained at one); inf if none."""
    A, B, b, d = data["A"], data["B"], data["b"], data["d"]
    m, n_y = A.shape
    n_x = B.shape[1]
    n = n_x + n_y
    rows = np.vstack([np.hstack([-B, A]), -np.eye(n), np.eye(n)])
    rhs = np.concatenate([b, np.zeros(n), np.full(n, BOX)])
    best = np.inf
    for active in itertools.combinations(range(rows.shape[0]), n):
        M = rows[list(active)]
        if abs(np.linalg.det(M)) < 1e-9:
            continue
        v = np.linalg.solve(M, rhs[list(active)])
        if np.any(rows @ v > rhs + 1e-9):
            continue
        x, y = v[:n_x], v[n_x:]
        ll = linprog(d, A_ub=A, b_ub=b + B @ x, bounds=[(0, BOX)] * n_y, method="highs")
        if ll.status == 0 and d @ y <= ll.fun + 1e-9:
            best = min(best, float(data["c"] @ x + data["e"] @ y))
    return best


def _check_against_local_and_vertices(data) -> None:
    prob, _, _ = _model(data)
    res = bl.solve(prob, "global")
    best = _enumerate_vertices(data)
    opt = res.certificate.optimality
    assert opt.proven, str(opt)
    if not np.isfinite(best):  # no bilevel-feasible point at all
        assert res.status == "infeasible" and opt.status == "infeasible"
        return
    assert res.status == "solved" and res.certificate.ok(1e-6), str(res.certificate)
    assert res.objective == pytest.approx(best, abs=1e-6 * max(1.0, abs(best)))
    for strategy in bl.LOCAL_STRATEGIES:
        local = bl.solve(prob, strategy)
        if local.success and local.certificate.ok(1e-6):
            assert res.objective <= local.objective + 1e-6 * max(1.0, abs(local.objective)), (
                strategy, local.objective, res.objective)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_bilevel_lps())
def test_global_beats_every_certified_local_answer_and_matches_vertex_enumeration(data):
    _check_against_local_and_vertices(data)


@pytest.mark.slow
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_bilevel_lps())
def test_global_against_local_answers_and_vertices_many_examples(data):
    _check_against_local_and_vertices(data)


def test_parameters_change_the_numbers_between_solves():
    """Build once, solve at several parameter values: the objective's Hessian depends on the
    parameter, so its convexity is checked per solve and refused (with the value) when lost."""
    y, q = ca.SX.sym("y"), ca.SX.sym("q")
    ll = bl.ConvexLowerLevel(y, q, -y, [y - q, -y], name="ll")  # y = q for q >= 0
    prob = bl.BilevelProblem(name="param")
    weight = prob.parameter("weight", value=1.0)
    x = prob.variable("x", lb=0, ub=3)
    h = prob.add_lower_level(ll, parameters=x)
    prob.minimize(weight * (x - 1) ** 2 - h.y)  # min over x of weight (x - 1)^2 - x
    solver = bl.BilevelSolver(prob, "global")
    for w in (1.0, 2.0, 0.5):
        res = solver.solve([w])
        x_star = min(3.0, 1 + 1 / (2 * w))
        assert res.certificate.optimality.proven
        assert res.objective == pytest.approx(w * (x_star - 1) ** 2 - x_star, abs=1e-9)
    with pytest.raises(bl.ProblemClassError, match=r"param: the objective is not convex at "
                       r"parameters p = \[-1.0\]: its Hessian has eigenvalue -2"):
        solver.solve([-1.0])


def test_infeasible_problems_are_proven_infeasible():
    y, q = ca.SX.sym("y"), ca.SX.sym("q")
    empty = bl.ConvexLowerLevel(y, q, y, [q + 1 - y, y - q], name="empty")  # y >= q + 1, y <= q
    boxed = bl.ConvexLowerLevel(y, q, y, [-y, y - 5], name="boxed")  # argmin y = 0
    for ll, upper in ((empty, None), (boxed, lambda h: 1 - h.y)):  # upper: y >= 1 clashes
        prob = bl.BilevelProblem(name="infeasible")
        x = prob.variable("x", lb=0, ub=1)
        h = prob.add_lower_level(ll, parameters=x)
        prob.minimize(x + h.y)
        if upper is not None:
            prob.subject_to(upper(h))
        for strategy in bl.GLOBAL_STRATEGIES:
            res = bl.solve(prob, strategy)
            opt = res.certificate.optimality
            assert res.status == "infeasible" and not res.success, (ll.name, strategy)
            assert opt.status == "infeasible" and opt.proven and opt.bound == np.inf


def test_a_problem_without_lower_levels_is_a_plain_qp():
    prob = bl.BilevelProblem(name="plain")
    x = prob.variable("x", 2, lb=-1, ub=3)
    prob.subject_to(x[0] + x[1] - 1)  # x0 + x1 <= 1
    prob.minimize(ca.sumsqr(x - 1) + x[0])
    res = bl.solve(prob, "global")
    opt = res.certificate.optimality
    assert opt.solver == "highs" and opt.problem_class == "QP" and opt.formulation == "none"
    assert opt.proven and res.objective == pytest.approx(0.875, abs=1e-9)  # x = (0.25, 0.75)
    np.testing.assert_allclose(res.value(x), [0.25, 0.75], atol=1e-6)


# --- warm starts, time limit, determinism -------------------------------------------------------
def _trap():
    """Anandalingam-White 1990: from x = 0 the local strategies stop at F = -15 (x = 0, y = 5);
    the global optimum is F = -49."""
    lp = next(p for p in PROBLEMS if p.key == "anandalingam_white1990")
    return lp, build(lp)


def test_global_starts_from_a_local_answer_and_local_from_the_global_incumbent():
    lp, built = _trap()
    local = bl.solve(built.problem, "scholtes")
    assert local.success and local.objective == pytest.approx(-15.0, abs=1e-6)
    res = bl.solve(built.problem, "global", warm=local)
    opt = res.certificate.optimality
    assert opt.start == "accepted" and opt.start_objective == pytest.approx(-15.0, abs=1e-9)
    _assert_proven_optimum(lp, built, res)
    # the other way: a local strategy started from the global incumbent stays there
    for again in (bl.solve(built.problem, "scholtes", warm_start=res.w),
                  bl.BilevelSolver(built.problem, "scholtes").solve(warm=res)):
        assert again.success and again.objective == pytest.approx(lp.F_star, abs=1e-6)
        assert again.certificate.optimality is None


def test_time_limit_returns_the_incumbent_and_its_gap_not_proven():
    """A random bilevel LP too large to close in a millisecond: the warm incumbent (the local
    answer, polished on its branch) comes back with its gap, flagged not proven."""
    rng = np.random.default_rng(5)
    m, n_y, n_x = 20, 15, 5
    data = {"A": rng.uniform(-1, 1, (m, n_y)), "B": rng.uniform(-1, 1, (m, n_x)),
            "b": rng.uniform(1, 5, m), "d": rng.uniform(-1, 1, n_y),
            "c": rng.uniform(-1, 1, n_x), "e": rng.uniform(-1, 1, n_y)}
    prob, _, _ = _model(data)
    local = bl.solve(prob, "scholtes")
    assert local.success
    solver = bl.BilevelSolver(prob, "global")
    res = solver.solve(warm=local, time_limit=1e-3)
    opt = res.certificate.optimality
    assert opt.status == "time_limit" and not opt.proven
    assert res.status == "solved" and res.objective <= local.objective + 1e-6
    assert opt.start == "accepted" and opt.gap > 0 and opt.bound < res.objective
    full = solver.solve()
    assert full.certificate.optimality.proven and full.objective <= res.objective + 1e-9


def test_repeated_solves_give_the_same_answer():
    lp, built = _trap()
    solver = bl.BilevelSolver(built.problem, "global")
    a, b = solver.solve(), solver.solve()
    np.testing.assert_array_equal(a.w, b.w)
    assert a.certificate.optimality.nodes == b.certificate.optimality.nodes


# --- the reduction ----------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from(sorted(bl.GLOBAL_STRATEGIES)))
def test_mixed_integer_reduction_reproduces_the_mpcc_numbers(seed, strategy):
    """The MIP data at p equal the MPCC's objective, rows and sides at random points (any pair
    kind after canonicalisation), and lift / invert are the identity on w."""
    rng = np.random.default_rng(seed)
    n_w, n_c, n_g = rng.integers(1, 5), rng.integers(1, 4), rng.integers(0, 3)
    w, p = ca.SX.sym("w", int(n_w)), ca.SX.sym("p")
    lin = lambda: ca.dot(ca.DM(rng.normal(size=int(n_w))), w) + rng.normal() * p + rng.normal()
    L = rng.normal(size=(int(n_w), int(n_w)))
    f = ca.bilin(ca.DM(L @ L.T), w, w) + (1 + p**2) * lin()
    lbG = rng.choice([0.0, -np.inf], int(n_c))
    lbH = rng.choice([0.0, -1.0, -np.inf], int(n_c))
    ubH = np.where(rng.random(int(n_c)) < 0.5, np.inf, 2.0)
    m = bl.MPCC(w=w, f=f, G=ca.vertcat(*[lin() for _ in range(n_c)]),
                H=ca.vertcat(*[lin() for _ in range(n_c)]),
                g=ca.vertcat(*[lin() for _ in range(n_g)]) if n_g else None, p=p, lbG=lbG,
                lbH=lbH, ubH=ubH, lbg=-np.ones(int(n_g)), ubg=np.ones(int(n_g)), p0=[0.3])
    chain = bl.Chain([bl.Canonicalize(), bl.make_strategy(strategy)])
    prog, _ = chain.apply(m)
    assert isinstance(prog, bl.MixedIntegerProgram)
    cm = prog.source
    pv = rng.normal(size=1)
    data = prog.numbers(pv)
    fun = ca.Function("cm", [cm.z, cm.p], [cm.f, cm.g, cm.G, cm.H])
    for _ in range(3):
        z = rng.normal(size=prog.n_z)
        fv, gv, Gv, Hv = (np.array(v).ravel() for v in fun(z, pv))
        assert 0.5 * z @ data.Q @ z + data.c @ z + data.c0 == pytest.approx(fv[0], abs=1e-9)
        np.testing.assert_allclose(data.A @ z + data.a, gv, atol=1e-9)
        G, H = data.sides(z)
        np.testing.assert_allclose(G, Gv, atol=1e-9)
        np.testing.assert_allclose(H, Hv, atol=1e-9)
    w0 = rng.normal(size=int(n_w))
    x = chain.lift(w0, pv)
    np.testing.assert_array_equal(chain.invert(bl.Solution(x)).x, w0)


# --- bad input ----------------------------------------------------------------------------------
def _problem(inequalities, objective=None, name="bad", upper=None):
    y, q = ca.SX.sym("y", 2), ca.SX.sym("q")
    ll = bl.ConvexLowerLevel(y, q, -y[0] - y[1] if objective is None else objective(y, q),
                             inequalities(y, q),
                             inequality_names=[f"r{i}" for i in range(len(inequalities(y, q)))],
                             name="ll")
    prob = bl.BilevelProblem(name=name)
    x = prob.variable("x", lb=0, ub=4)
    h = prob.add_lower_level(ll, parameters=x, name="follower")
    prob.minimize((x - 1) ** 2 + h.y[0] if upper is None else upper(x, h))
    return prob, x, h


def test_a_nonlinear_lower_level_constraint_is_refused_by_name():
    prob, _, _ = _problem(lambda y, q: [y[0] ** 2 + y[1] ** 2 - 1, -y[0], -y[1]])
    for strategy in bl.GLOBAL_STRATEGIES:
        with pytest.raises(bl.ProblemClassError,
                           match=r"bad: outside the class .*pair 'follower: r0' has a side G "
                                 r"that is not linear in the variables: .*sq\(follower.y_0\)"):
            bl.solve(prob, strategy)


def test_a_bilinear_lower_level_row_and_a_nonconvex_objective_are_refused_by_name():
    prob, _, _ = _problem(lambda y, q: [q * y[0] + y[1] - 2, -y[0], -y[1], y[0] - 3])
    with pytest.raises(bl.ProblemClassError, match=r"pair 'follower: r0' has a side G"):
        bl.solve(prob, "global")
    prob, _, _ = _problem(lambda y, q: [y[0] + y[1] - q, -y[0], -y[1]],
                          upper=lambda x, h: -(x - 1) ** 2 + h.y[0])
    with pytest.raises(bl.ProblemClassError,
                       match=r"bad: the objective is not convex: its Hessian has eigenvalue -2 "
                             r"along 1 x"):
        bl.solve(prob, "global")
    prob, _, _ = _problem(lambda y, q: [y[0] + y[1] - q, -y[0], -y[1]],
                          upper=lambda x, h: ca.exp(x) + h.y[0])
    with pytest.raises(bl.ProblemClassError, match=r"the objective is not quadratic .*exp\(x\)"):
        bl.solve(prob, "global")


def test_an_unbounded_multiplier_gives_the_big_m_error_and_sos1_still_works():
    # max y0 + y1 s.t. y0 + y1 <= q (r0), y >= 0 (r1, r2): stationarity -1 + lam0 - lam1 = 0
    # makes lam0 >= 1, so r0 is active on every feasible point (its pair is fixed), and
    # lam1 = lam0 - 1 grows with lam0 without limit on the LP relaxation
    prob, x, h = _problem(lambda y, q: [y[0] + y[1] - q, -y[0], -y[1]])
    with pytest.raises(bl.BigMError,
                       match=r"bad: no big-M bound for complementarity pair 'follower: r1': its "
                             r"side H = follower.lam_1 is unbounded on the LP relaxation; "
                             r"declare a bound"):
        bl.solve(prob, "big_m")
    res = bl.solve(prob, "sos1")  # F = (x - 1)^2 + y0 with y0 = 0 available: F = 0 at x = 1
    assert res.success and res.certificate.optimality.proven
    assert [pb.form for pb in res.certificate.optimality.pairs] == ["fixed", "sos1", "sos1"]
    assert res.objective == pytest.approx(0.0, abs=1e-9) and res.value(x) == pytest.approx(1.0)
    prob.subject_to(h.lam, ub=100.0, name="declared")
    res = bl.solve(prob, "big_m")
    assert res.success and res.certificate.optimality.proven
    assert res.objective == pytest.approx(0.0, abs=1e-9)


def test_bad_options_and_arguments_name_the_value():
    prob, _, _ = _problem(lambda y, q: [y[0] + y[1] - q, -y[0], -y[1]])
    with pytest.raises(bl.DeclarationError, match=r"invalid option backend = 'cplex' \(must be "
                       r"one of \['auto', 'highs', 'scip'\]\)"):
        bl.solve(prob, "global", strategy_options={"backend": "cplex"})
    with pytest.raises(bl.DeclarationError, match=r"invalid option mip_gap = -0.1"):
        bl.solve(prob, "global", strategy_options={"mip_gap": -0.1})
    with pytest.raises(bl.DeclarationError, match=r"invalid option threads = 0"):
        bl.MixedIntegerOptions(threads=0)
    with pytest.raises(bl.UnknownStrategyError, match=r"unknown option\(s\) \['sigma_0'\] for "
                       "strategy 'sos1'"):
        bl.solve(prob, "sos1", strategy_options={"sigma_0": 1.0})
    with pytest.raises(bl.UnknownStrategyError, match="field.*sigma_0.*'global' does not know"):
        bl.make_strategy("global", bl.HomotopyOptions())
    with pytest.raises(bl.OptionError, match="backend 'highs' cannot solve SOS1 constraints"):
        bl.solve(prob, "sos1", strategy_options={"backend": "highs"})
    with pytest.raises(bl.OptionError, match=r"bad: option\(s\) \['multistart'\] do not apply to "
                       "the mixed-integer strategy 'global'"):
        bl.solve(prob, "global", multistart=3)
    with pytest.raises(bl.OptionError, match=r"option\(s\) \['side_slacks'\] do not apply"):
        bl.BilevelSolver(prob, "global", side_slacks=True)
    with pytest.raises(bl.OptionError, match=r"\['nlp_options'\] do not apply"):
        bl.BilevelSolver(prob, "global", nlp_options={"ipopt.max_iter": 5})
    with pytest.raises(bl.DeclarationError, match="time_limit must be a positive number of "
                       "seconds, got -1"):
        bl.solve(prob, "global", time_limit=-1)
    with pytest.raises(bl.UnknownStrategyError, match="'global' is a mixed-integer strategy"):
        bl.MPCCSolver(prob.to_mpcc(), "global")
    with pytest.raises(bl.UnknownStrategyError, match="'scholtes' is not a mixed-integer"):
        bl.MixedIntegerSolver(prob.to_mpcc(), "scholtes")
