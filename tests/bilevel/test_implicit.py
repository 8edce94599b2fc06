"""The implicit (reduced-space) strategy (`bilevel.ImplicitSolver`) and `BilevelProblem.define`.

Answers are compared with the KKT/MPCC strategies on the same problems (literature problems
with unique lower-level solutions, and the merging MPC of examples/merging.py), derivatives
with finite differences, and bad declarations are refused with messages naming the culprit.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import bilevel as bl
from examples import merging as mg

from .literature_problems import PROBLEMS, build

BY_KEY = {p.key: p for p in PROBLEMS}


def _start(lp, shift: float = 0.3) -> np.ndarray:
    """x_star moved by `shift` into the box (a start where the lower level is feasible)."""
    lo = np.maximum(np.array(lp.x_lb), -10.0)
    hi = np.minimum(np.array(lp.x_ub), 50.0)
    return np.clip(np.array(lp.x_star) + shift, lo, hi)


# --- literature problems -----------------------------------------------------------------------
# lower levels with unique, smooth-around-the-optimum solutions: the implicit strategy's domain
SMOOTH = ["shimizu_aiyoshi1981_ex2", "bard_book1998", "aiyoshi_shimizu1984_ex2"]


@pytest.mark.parametrize("key", SMOOTH)
def test_literature_reaches_the_known_optimum(key):
    """From x_star + 0.3 the implicit solve converges to the independently verified optimum;
    where the MPCC strategy (scholtes, IPOPT) reaches it too, both agree on x and y."""
    lp = BY_KEY[key]
    b = build(lp)
    solver = bl.ImplicitSolver(b.problem, bl.ImplicitOptions(max_iter=30, tol=1e-9,
                                                             dual_tol=1e-8))
    r = solver.solve(w0=b.problem.initial_guess([(b.x, _start(lp))]))
    st = r.mpcc_result.stats
    assert r.success and st["status"] == "converged", st
    # F within 1e-6 (relative to max(1, |F*|)): the converged reduced KKT point, whose lower
    # level is solved by piqp to 1e-11
    assert abs(r.objective - lp.F_star) <= 1e-6 * max(1.0, abs(lp.F_star)), r.objective
    assert np.allclose(r.value(b.x), lp.x_star, atol=1e-6), r.value(b.x)
    assert np.allclose(r.value(b.handle.y), lp.y_star, atol=1e-6)
    # the completed point solves the full MPCC: lower-level KKT to solver precision
    assert r.mpcc_result.constraint_violation <= 1e-8
    assert r.mpcc_result.complementarity_residual <= 1e-8
    assert all(c.ok() for c in r.certificate.lower_levels)
    ref = bl.solve(b.problem, "scholtes")
    if ref.success and abs(ref.objective - lp.F_star) <= 1e-5 * max(1.0, abs(lp.F_star)):
        # scholtes ends at relaxation 1e-8 with IPOPT's tolerance 1e-8: agreement to 1e-5
        assert np.allclose(r.value(b.x), ref.value(b.x), atol=1e-5)
        assert np.allclose(r.value(b.handle.y), ref.value(b.handle.y), atol=1e-5)


def test_optimum_at_an_active_set_switch_is_not_called_converged():
    """bard1988_ex1's optimum x = 1 lies where the follower's active set switches: the reduced
    objective has a kink there, no one-sided model certifies it, and the strategy stops (line
    search) close to the optimum without claiming convergence."""
    lp = BY_KEY["bard1988_ex1"]
    b = build(lp)
    r = bl.ImplicitSolver(b.problem, bl.ImplicitOptions(max_iter=30)).solve(
        w0=b.problem.initial_guess([(b.x, _start(lp))]))
    assert not r.success
    assert r.mpcc_result.stats["status"] == "line_search_failed"
    assert abs(r.objective - lp.F_star) <= 1e-3 * lp.F_star
    # every returned point is completed: its lower level is solved
    assert r.mpcc_result.stats["lower_level_kkt"] <= 1e-6


def test_nonconvex_objective_stops_without_a_step():
    lp = BY_KEY["bard1988_ex3"]  # non-convex upper level: no Gauss-Newton model
    b = build(lp)
    r = bl.ImplicitSolver(b.problem).solve(w0=b.problem.initial_guess([(b.x, _start(lp))]))
    assert r.mpcc_result.stats["status"] == "nonconvex" and r.mpcc_result.iterations == 0


# --- the merging MPC ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def merging():
    cfg = mg.MergeConfig()
    mpc = mg.build_problem(cfg)
    w0 = mg.rollout_guess(mpc, np.array(cfg.start))
    return mpc, w0


def test_merging_matches_the_mpcc_strategy(merging):
    """The implicit solve of the first merging MPC reaches the answer of the scholtes MPCC
    (IPOPT) from the same start: inputs within 1e-6 (IPOPT's tolerance 1e-8 on a problem of
    objective ~14 and inputs ~1), objective within 1e-7 relative."""
    mpc, w0 = merging
    prob = mpc.problem
    r = bl.ImplicitSolver(prob, bl.ImplicitOptions(max_iter=20, tol=1e-9,
                                                   dual_tol=1e-8)).solve(w0=w0)
    ref = bl.BilevelSolver(prob, "scholtes").solve(w0=w0)
    assert ref.success and r.success, r.mpcc_result.stats
    assert r.mpcc_result.iterations <= 10
    inputs = ca.vertcat(*mpc.accel, *mpc.lateral_rate)
    assert np.max(np.abs(r.value(inputs) - ref.value(inputs))) <= 1e-6
    assert abs(r.objective - ref.objective) <= 1e-7 * abs(ref.objective)
    # states and the human's responses read by expression, consistent with the dynamics
    h = ca.vertcat(*[hd.y for hd in mpc.humans])
    assert np.max(np.abs(r.value(h) - ref.value(h))) <= 1e-6
    assert r.mpcc_result.constraint_violation <= 1e-9
    assert all(c.ok() for c in r.certificate.lower_levels)
    s = r.mpcc_result.stats
    assert s["forward_s"] > 0 and s["derivatives_s"] > 0 and s["qp_s"] > 0
    assert s["forward_s"] + s["derivatives_s"] + s["qp_s"] <= s["total_s"]


def test_merging_is_deterministic(merging):
    mpc, w0 = merging
    a = bl.ImplicitSolver(mpc.problem).solve(w0=w0)
    b = bl.ImplicitSolver(mpc.problem).solve(w0=w0)
    solver = bl.ImplicitSolver(mpc.problem)
    c, d = solver.solve(w0=w0), solver.solve(w0=w0)
    for other in (b, c, d):
        assert np.array_equal(a.w, other.w)
        assert a.mpcc_result.iterations == other.mpcc_result.iterations


def _merit(s, u, p):
    """Objective and reduced constraints at the completed point of u."""
    w, _ = s.forward(u, p)
    f, c = s._values(w, p)
    return float(f[0]), c.copy()


def test_reduced_derivatives_match_finite_differences(merging):
    """The chain rule through the definitions and the IFT sensitivities of the lower levels:
    the reduced gradient and constraint Jacobian against central differences (step 1e-6) at a
    point where no lower-level active set switches."""
    mpc, w0 = merging
    s = bl.ImplicitSolver(mpc.problem)
    p = mpc.problem.p0
    u = w0[s.u_pos] + 0.05
    w, info = s.forward(u, p)
    assert info["converged"]
    d = s.derivatives(w, p, s.options)
    h = 1e-6
    G = np.zeros(s.n_u)
    J = np.zeros((s.n_c, s.n_u))
    for i in range(s.n_u):
        e = np.zeros(s.n_u)
        e[i] = h
        fp, cp = _merit(s, u + e, p)
        fm, cm = _merit(s, u - e, p)
        G[i] = (fp - fm) / (2 * h)
        J[:, i] = (cp - cm) / (2 * h)
    assert np.allclose(d["grad"], G, rtol=1e-5, atol=1e-6), np.max(np.abs(d["grad"] - G))
    assert np.allclose(d["J"], J, rtol=1e-5, atol=1e-6), np.max(np.abs(d["J"] - J))


def test_numeric_hook_is_used(merging):
    """A lower level's own numeric solver (here the closed-form human response) replaces the
    default QP solve, with the same answer."""
    cfg = mg.MergeConfig()
    calls = []

    def human(Q):
        calls.append(Q.shape[0])
        tau, k = cfg.lookahead, 0.5 * cfg.lookahead**2
        gap, dv, a_e, lat = Q.T
        c = gap + tau * dv + k * a_e - cfg.gap_ref
        a = cfg.w_gap * lat * k * c / (cfg.w_comfort + cfg.w_gap * lat * k**2)
        y = np.clip(a, *cfg.human_accel)
        grad = 2 * cfg.w_comfort * y - 2 * cfg.w_gap * lat * k * (c - k * y)
        lam = np.column_stack([np.maximum(-grad, 0) * (y >= cfg.human_accel[1]),
                               np.maximum(grad, 0) * (y <= cfg.human_accel[0])])
        return y[:, None], lam, np.zeros((Q.shape[0], 0))

    mpc, w0 = merging
    ll = mpc.humans[0].lower_level
    fast = bl.ConvexLowerLevel(ll.y, ll.p, ll.f, ll.g, name="human_fast",
                               inequality_names=ll.inequality_names,
                               parameter_bounds=ll.parameter_bounds, numeric=human)
    prob = bl.BilevelProblem(name="merging_fast")
    x0 = prob.parameter("x0", 5, value=cfg.start)
    prev, cost = x0, 0
    dt, k = cfg.dt, 0.5 * cfg.dt**2
    for t in range(cfg.horizon):  # the example's declarations, with the fast lower level
        a = prob.variable(f"a_{t}", lb=cfg.ego_accel[0], ub=cfg.ego_accel[1])
        u = prob.variable(f"u_{t}", lb=-cfg.lateral_rate, ub=cfg.lateral_rate)
        x = prob.variable(f"x_{t + 1}", 5, lb=[-np.inf, 0, 0, -np.inf, 0],
                          ub=[np.inf, 40, 1, np.inf, 40])
        s_e, v_e, lat, s_h, v_h = (prev[i] for i in range(5))
        hd = prob.add_lower_level(fast, ca.vertcat(s_e - s_h, v_e - v_h, a, lat))
        prob.define(x, ca.vertcat(s_e + dt * v_e + k * a, v_e + dt * a, lat + dt * u,
                                  s_h + dt * v_h + k * hd.y, v_h + dt * hd.y))
        prob.subject_to(x[0] - x[3] - cfg.d_safe * x[2] + cfg.big_m * (1 - x[2]), lb=0,
                        ub=np.inf)
        cost += (cfg.q_lateral * (x[2] - 1) ** 2 + cfg.q_speed * (x[1] - cfg.v_ref) ** 2
                 + cfg.r_accel * a**2 + cfg.r_lateral * u**2)
        prev = x
    prob.minimize(cost)
    r = bl.ImplicitSolver(prob, certify=False).solve(w0=w0)
    ref = bl.ImplicitSolver(mpc.problem, certify=False).solve(w0=w0)
    assert calls and all(n == 1 for n in calls)  # one instance per round (a chain)
    assert r.success and ref.success
    assert np.allclose(r.w, ref.w, atol=1e-7)


# --- define is equal for every other strategy -------------------------------------------------
def _tiny(use_define: bool):
    ll_y, ll_q = ca.SX.sym("y"), ca.SX.sym("q")
    ll = bl.ConvexLowerLevel(ll_y, ll_q, (ll_y - ll_q) ** 2, [ll_y - 1.0, -ll_y], name="f")
    prob = bl.BilevelProblem(name="tiny")
    x = prob.variable("x", lb=-2, ub=2)
    z = prob.variable("z")
    if use_define:
        prob.define(z, x**2 + 0.5, name="z_def")
    else:
        prob.equal(z - (x**2 + 0.5), name="z_def")
    h = prob.add_lower_level(ll, z, name="follower")
    prob.minimize((x - 1) ** 2 + (h.y - 0.8) ** 2)
    return prob, x, h


def test_define_writes_the_rows_equal_writes():
    a, _, _ = _tiny(True)
    b, _, _ = _tiny(False)
    ma, mb = a.to_mpcc(), b.to_mpcc()
    assert ma.row_names == mb.row_names and ma.n_w == mb.n_w
    rng = np.random.default_rng(0)
    fa = ca.Function("a", [ma.w, ma.p], [ma.g, ma.G, ma.H, ma.f])
    fb = ca.Function("b", [mb.w, mb.p], [mb.g, mb.G, mb.H, mb.f])
    for _ in range(3):
        w, p = rng.normal(size=ma.n_w), rng.normal(size=int(ma.p.numel()))
        for va, vb in zip(fa(w, p), fb(w, p), strict=True):
            assert np.array_equal(np.array(va), np.array(vb))
    ra, rb = bl.solve(a, "scholtes"), bl.solve(b, "scholtes")
    assert np.array_equal(ra.w, rb.w)
    assert [d.name for d in a.definitions] == ["z_def"] and not b.definitions


def test_tiny_implicit_matches_scholtes():
    prob, x, h = _tiny(True)
    r = bl.ImplicitSolver(prob, bl.ImplicitOptions(tol=1e-10, dual_tol=1e-9)).solve()
    ref = bl.solve(prob, "scholtes")
    assert r.success and ref.success
    assert abs(r.value(x) - ref.value(x)) <= 1e-6 and abs(r.value(h.y) - ref.value(h.y)) <= 1e-6


# --- bad inputs --------------------------------------------------------------------------------
def test_define_refuses_bad_declarations():
    prob = bl.BilevelProblem(name="bad")
    x = prob.variable("x", 2)
    z = prob.variable("z")
    with pytest.raises(bl.DeclarationError, match="upper-level variable"):
        prob.define(x[0] + 1, z, name="expr")
    with pytest.raises(bl.DeclarationError, match="1 variables but the expression has 2"):
        prob.define(z, x, name="size")
    prob.define(z, x[0] * x[1], name="first")
    with pytest.raises(bl.DeclarationError, match="already defined by 'first'"):
        prob.define(z, x[0], name="second")
    ll_y, ll_q = ca.SX.sym("y"), ca.SX.sym("q")
    ll = bl.ConvexLowerLevel(ll_y, ll_q, (ll_y - ll_q) ** 2, name="f")
    h = prob.add_lower_level(ll, x[0])
    with pytest.raises(bl.DeclarationError, match="lower-level symbol"):
        prob.define(h.y, x[1], name="ll")
    with pytest.raises(bl.DeclarationError, match="numeric must be a callable"):
        bl.ConvexLowerLevel(ll_y, ll_q, (ll_y - ll_q) ** 2, numeric="piqp")


def test_out_of_order_declarations_are_refused():
    prob = bl.BilevelProblem(name="order")
    x = prob.variable("x")
    a, b = prob.variable("a"), prob.variable("b")
    prob.define(a, b + x, name="uses_b")  # b is defined only below
    prob.define(b, 2 * x, name="b_def")
    prob.minimize(x**2 + a**2)
    with pytest.raises(bl.DeclarationError,
                       match=r"definition 'uses_b' uses b, which is set by definition 'b_def', "
                             r"declared after it"):
        bl.ImplicitSolver(prob)
    # a lower level whose parameters use a later definition
    prob = bl.BilevelProblem(name="order_ll")
    x, z = prob.variable("x"), prob.variable("z")
    ll_y, ll_q = ca.SX.sym("y"), ca.SX.sym("q")
    h = prob.add_lower_level(bl.ConvexLowerLevel(ll_y, ll_q, (ll_y - ll_q) ** 2, name="f"), z,
                             name="early")
    prob.define(z, x + h.y, name="z_def")
    prob.minimize(x**2)
    with pytest.raises(bl.DeclarationError, match=r"lower level \(parameters\) 'early' uses z"):
        bl.ImplicitSolver(prob)
    # a definition of itself
    prob = bl.BilevelProblem(name="self")
    x, z = prob.variable("x"), prob.variable("z")
    prob.define(z, z * x + 1, name="loop")
    prob.minimize(x**2 + z**2)
    with pytest.raises(bl.DeclarationError, match="its own variable"):
        bl.ImplicitSolver(prob)


def test_bad_solver_inputs_are_refused():
    prob, _, _ = _tiny(True)
    with pytest.raises(bl.OptionError, match="max_iter = 0"):
        bl.ImplicitOptions(max_iter=0)
    with pytest.raises(bl.OptionError, match="tol = -1"):
        bl.ImplicitOptions(tol=-1.0)
    with pytest.raises(bl.OptionError, match="armijo"):
        bl.ImplicitOptions(armijo=0.7)
    s = bl.ImplicitSolver(prob)
    with pytest.raises(bl.DeclarationError, match="w0"):
        s.solve(w0=np.zeros(3))
    with pytest.raises(bl.DeclarationError, match="parameter_values"):
        s.solve(parameter_values=[1.0])
    with pytest.raises(bl.OptionError, match="ImplicitOptions"):
        s.solve(options={"max_iter": 3})
    # every upper-level variable defined: nothing left to optimise
    p2 = bl.BilevelProblem(name="all_defined")
    q = p2.parameter("q")
    z = p2.variable("z")
    p2.define(z, 2 * q)
    p2.minimize(z**2)
    with pytest.raises(bl.DeclarationError, match="at least one free"):
        bl.ImplicitSolver(p2)


def test_a_numeric_solver_of_the_wrong_shape_is_named():
    ll_y, ll_q = ca.SX.sym("y", 2), ca.SX.sym("q")
    ll = bl.ConvexLowerLevel(ll_y, ll_q, ca.sumsqr(ll_y - ll_q), name="shape",
                             numeric=lambda Q: (np.zeros((Q.shape[0], 1)), np.zeros((1, 0)),
                                                np.zeros((1, 0))))
    prob = bl.BilevelProblem(name="shape_problem")
    x = prob.variable("x")
    h = prob.add_lower_level(ll, x)
    prob.minimize(ca.sumsqr(h.y) + x**2)
    with pytest.raises(bl.DeclarationError, match=r"shape: numeric solver returned Y of shape "
                                                  r"\(1, 1\), expected \(1, 2\)"):
        bl.ImplicitSolver(prob).solve()


def test_second_order_hessian_reaches_the_same_answer(merging):
    """The second-order reduced Hessian (adjoint-weighted curvature of the definitions and
    constraints) reaches the Gauss-Newton answer of the merging MPC (the same KKT point), in
    no more iterations; it is symmetric positive semidefinite by construction (clipped)."""
    mpc, w0 = merging
    opts = dict(max_iter=30, tol=1e-9, dual_tol=1e-8)
    gn = bl.ImplicitSolver(mpc.problem, certify=False).solve(
        w0=w0, options=bl.ImplicitOptions(**opts))
    so_solver = bl.ImplicitSolver(mpc.problem, certify=False)
    so = so_solver.solve(w0=w0, options=bl.ImplicitOptions(hessian="second_order", **opts))
    assert gn.success and so.success
    assert so.mpcc_result.iterations <= gn.mpcc_result.iterations
    inputs = ca.vertcat(*mpc.accel, *mpc.lateral_rate)
    assert np.max(np.abs(so.value(inputs) - gn.value(inputs))) <= 1e-6
    d = so_solver.derivatives(so.w, mpc.problem.p0,
                              bl.ImplicitOptions(hessian="second_order"),
                              so.mpcc_result.lam_g)
    assert np.allclose(d["H"], d["H"].T)
    assert np.linalg.eigvalsh(d["H"])[0] >= -1e-9 * max(1.0, np.abs(d["H"]).max())
    with pytest.raises(bl.OptionError, match="hessian = 'exact'"):
        bl.ImplicitOptions(hessian="exact")


def test_second_order_hessian_is_the_reduced_hessian_where_the_maps_are_smooth():
    """On `_tiny` at x = 0.2 (the follower's bounds inactive, so y = z = x^2 + 0.5) the reduced
    objective is F(x) = (x - 1)^2 + (x^2 - 0.3)^2 with F'' = 2 + 12 x^2 - 1.2 = 1.28: the
    second-order Hessian has the definition's curvature (and equals central differences of the
    reduced gradient), Gauss-Newton has only 2 + 8 x^2 = 2.32."""
    prob, _, _ = _tiny(True)
    s = bl.ImplicitSolver(prob, certify=False)
    p = prob.p0
    u = np.array([0.2])
    so = bl.ImplicitOptions(hessian="second_order")
    d = s.derivatives(s.forward(u, p)[0], p, so, np.zeros(s.n_c))
    assert abs(d["H"][0, 0] - 1.28) <= 1e-9 and abs(d["H_gn"][0, 0] - 2.32) <= 1e-9
    h = 1e-5
    gp = s.derivatives(s.forward(u + h, p)[0], p, so)["grad"][0]
    gm = s.derivatives(s.forward(u - h, p)[0], p, so)["grad"][0]
    assert abs((gp - gm) / (2 * h) - d["H"][0, 0]) <= 1e-6
