"""The real-time iteration (`MPCCSolver.solve_realtime`): answers, failures and bad input."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import bilevel as bl

from .literature_problems import PROBLEMS, build

# problems whose upper objective is convex (the Gauss-Newton QP needs that)
CONVEX_UPPER = [p for p in PROBLEMS if p.kind in ("LP-LP", "QP-QP", "QP-LP", "LP-QP")]


def _solvers(lp):
    mpcc = build(lp).problem.to_mpcc()
    return mpcc, bl.MPCCSolver(mpcc, "scholtes", side_slacks=True)


def _primal(lp) -> np.ndarray:
    """Positions of x and y in w (multipliers may be non-unique at degenerate answers)."""
    b = build(lp)
    return b.problem.index_of(ca.vertcat(b.x, b.handle.y))


@pytest.mark.parametrize("lp", CONVEX_UPPER[:8], ids=lambda p: p.key)
def test_realtime_reaches_the_branch_solution(lp):
    """From a perturbed start on the branch of the active-set answer, the iterations reach
    that answer (the same branch NLP, solved by IPOPT)."""
    mpcc, solver = _solvers(lp)
    ref = solver.solve()
    if not ref.success:
        pytest.skip(f"{lp.key}: no reference solve")
    branch = solver.solve_active_set(w0=ref.w, rounds=0)
    assert branch.success and branch.g_fixed is not None
    rng = np.random.default_rng(0)
    start = branch.w + 1e-2 * rng.standard_normal(branch.w.size)
    rt = solver.solve_realtime(w0=start, g_fixed=branch.g_fixed,
                               options=bl.RealTimeOptions(max_iter=30))
    assert rt.success, rt.stats
    assert rt.stats["converged"] and rt.stats["iterations"] <= 30
    idx = _primal(lp)
    assert np.allclose(rt.w[idx], branch.w[idx], atol=1e-5), (rt.w, branch.w)
    assert abs(rt.objective - branch.objective) <= 1e-6 * max(1.0, abs(branch.objective))
    assert rt.complementarity_residual <= 1e-9
    # the time split: both measured parts ran and fit inside the call
    s = rt.stats
    assert s["eval_s"] > 0 and s["qp_s"] > 0 and s["qp_iterations"] >= s["iterations"]
    assert s["eval_s"] + s["qp_s"] <= s["total_s"]


def _circle_problem():
    """min (x - 2)^2 + (y - 2)^2 s.t. x^2 + y^2 <= 2, y in argmin {(y - x / 2)^2 : y >= 0}:
    a nonlinear upper-level row, so one SQP step from afar cannot be exact."""
    yv, q = ca.SX.sym("y"), ca.SX.sym("q")
    follower = bl.ConvexLowerLevel(yv, q, (yv - q / 2) ** 2, [-yv], name="follower")
    prob = bl.BilevelProblem(name="circle")
    x = prob.variable("x", 1, lb=-3, ub=3)
    h = prob.add_lower_level(follower, parameters=x, name="f")
    prob.minimize((x - 2) ** 2 + (h.y - 2) ** 2)
    prob.subject_to(x**2 + h.y**2 - 2)
    return prob, x, h


def test_one_iteration_from_far_is_not_called_converged():
    prob, x, h = _circle_problem()
    mpcc = prob.to_mpcc()
    solver = bl.MPCCSolver(mpcc, "scholtes", side_slacks=True)
    ref = solver.solve()
    assert ref.success
    branch = solver.solve_active_set(w0=ref.w, rounds=0)
    start = np.full(mpcc.n_w, 0.2)
    one = solver.solve_realtime(w0=start, g_fixed=branch.g_fixed,
                                options=bl.RealTimeOptions(max_iter=1))
    assert one.stats["iterations"] == 1
    assert not one.success and one.status == "not_converged"
    assert max(one.stats["primal_residual"], one.stats["dual_residual"]) > 1e-6
    many = solver.solve_realtime(w0=start, g_fixed=branch.g_fixed,
                                 options=bl.RealTimeOptions(max_iter=50))
    assert many.success, many.stats
    idx = prob.index_of(ca.vertcat(x, h.y))
    assert np.allclose(many.w[idx], branch.w[idx], atol=1e-6)


def test_warm_result_supplies_start_and_branch():
    lp = CONVEX_UPPER[0]
    mpcc, solver = _solvers(lp)
    ref = solver.solve()
    first = solver.solve_realtime(w0=ref.w, options=bl.RealTimeOptions(max_iter=20))
    again = solver.solve_realtime(warm=first)
    assert np.array_equal(again.g_fixed, first.g_fixed)
    assert np.allclose(again.w, first.w, atol=1e-8)


@pytest.mark.parametrize("field,value", [
    ("max_iter", 0), ("max_iter", 2.5), ("max_iter", True), ("tol", 0.0), ("tol", np.nan),
    ("qp_solver", "nosuch"), ("line_search", "yes"), ("regularization", -1.0),
    ("max_backtracks", -1),
])
def test_bad_options_name_the_field(field, value):
    with pytest.raises(bl.OptionError, match=field):
        bl.RealTimeOptions(**{field: value})


def test_bad_inputs_are_refused():
    lp = CONVEX_UPPER[0]
    mpcc, solver = _solvers(lp)
    with pytest.raises(bl.DeclarationError, match="g_fixed"):
        solver.solve_realtime(g_fixed=np.ones(mpcc.n_comp + 3, bool))
    with pytest.raises(bl.DeclarationError, match=r"w0\[0\]"):
        solver.solve_realtime(w0=np.full(mpcc.n_w, np.nan))
    if mpcc.n_p:
        with pytest.raises(bl.DeclarationError, match="parameter"):
            solver.solve_realtime(p=np.full(mpcc.n_p, np.inf))


def test_a_nonconvex_objective_is_refused_not_solved():
    """min -w0^2 on [-1, 1] (a maximum at 0): the real-time iterations must not call the
    stationary point w0 = 0 a solution."""
    w = ca.SX.sym("w", 3)
    m = bl.MPCC(w=w, f=-w[0] ** 2, G=w[1:2], H=w[2:3], lbw=[-1, 0, 0], ubw=[1, 5, 5],
                name="concave")
    solver = bl.MPCCSolver(m, "scholtes", side_slacks=True)
    for start in (0.1, 0.5):
        rt = solver.solve_realtime(w0=np.array([start, 0.0, 1.0]))
        assert not rt.success and rt.nlp_status == "nonconvex"


def test_a_realtime_result_warm_starts_the_other_solves():
    """A real-time result's point belongs to the branch NLP: `solve(warm=...)` starts from its
    w instead (no shape error), for every local strategy."""
    lp = CONVEX_UPPER[0]
    mpcc = build(lp).problem.to_mpcc()
    for strategy in bl.LOCAL_STRATEGIES:
        solver = bl.MPCCSolver(mpcc, strategy, side_slacks=True)
        rt = solver.solve_realtime(w0=solver.solve().w, options=bl.RealTimeOptions(max_iter=20))
        again = solver.solve(warm=rt)
        assert again.success, (strategy, again.status)


def test_g_fixed_must_be_booleans_and_is_copied():
    lp = CONVEX_UPPER[0]
    mpcc, solver = _solvers(lp)
    n = solver.canonical.n_comp
    with pytest.raises(bl.DeclarationError, match="booleans"):
        solver.solve_realtime(g_fixed=np.full(n, 0.3))
    with pytest.raises(bl.DeclarationError, match="booleans"):
        solver.solve_realtime(g_fixed=np.array(["False"] * n))
    mine = np.ones(n, dtype=bool)
    rt = solver.solve_realtime(g_fixed=mine)
    assert not np.shares_memory(rt.g_fixed, mine)
    assert not np.shares_memory(rt.w, rt.x)


@pytest.mark.parametrize("lp", CONVEX_UPPER, ids=lambda p: p.key)
def test_an_answer_does_not_depend_on_earlier_calls(lp):
    """Same inputs, same answer bit for bit, whatever the solver solved before (no QP state
    carried between calls; with it, 7 of these 15 problems differed, one by 1e-2)."""
    _, solver = _solvers(lp)
    ref = solver.solve()
    branch = solver.solve_active_set(w0=ref.w, rounds=0) if ref.success else None
    if branch is None or not branch.success:
        pytest.skip(f"{lp.key}: no reference branch")
    rng = np.random.default_rng(1)
    starts = [branch.w + 1e-1 * rng.standard_normal(branch.w.size) for _ in range(2)]
    opts = bl.RealTimeOptions(max_iter=4)
    first = solver.solve_realtime(w0=starts[0], g_fixed=branch.g_fixed, options=opts)
    solver.solve_realtime(w0=starts[1], g_fixed=branch.g_fixed, options=opts)
    again = solver.solve_realtime(w0=starts[0], g_fixed=branch.g_fixed, options=opts)
    assert np.array_equal(first.w, again.w)
