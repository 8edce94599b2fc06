"""Solving: backends, options validation, warm start, build once / solve many."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import bilevel as bl
from examples.bard1988_ex1 import build as build_bard


@pytest.mark.parametrize(
    ("nlp", "strategy"),
    [
        ("ipopt", "scholtes"),
        ("sqpmethod", "scholtes"),
        ("sqpmethod", "direct"),
        ("fatrop", "direct"),
    ],
)
def test_backends_reach_bards_optimum(nlp, strategy):
    prob, x, follower = build_bard()
    res = bl.solve(prob, strategy, nlp)
    assert res.success, res.status
    assert res.objective == pytest.approx(17.0, abs=1e-6)
    assert res.value(x) == pytest.approx(1.0, abs=1e-5)
    assert res.value(follower.y) == pytest.approx(0.0, abs=1e-5)
    assert res.certificate.ok()


def test_unknown_names_and_bad_options_raise_clear_errors():
    prob, _, _ = build_bard()
    with pytest.raises(bl.UnknownStrategyError, match="unknown MPCC strategy 'nope'.*scholtes"):
        bl.solve(prob, "nope")
    with pytest.raises(bl.UnknownStrategyError, match="unknown NLP backend 'snopt_x'"):
        bl.solve(prob, "scholtes", "snopt_x")
    with pytest.raises(bl.UnknownStrategyError, match="unknown option.*'sigma0'"):
        bl.solve(prob, "scholtes", strategy_options={"sigma0": 1.0})
    with pytest.raises(bl.DeclarationError, match="kappa = 2.0"):
        bl.solve(prob, "scholtes", strategy_options={"kappa": 2.0})
    with pytest.raises(bl.DeclarationError, match="sigma_0 = -1"):
        bl.HomotopyOptions(sigma_0=-1)
    with pytest.raises(bl.DeclarationError, match="mode = 'l2'"):
        bl.make_strategy("penalty", {"mode": "l2"})


def test_homotopy_schedule_follows_options():
    opts = bl.HomotopyOptions(sigma_0=1.0, sigma_N=1e-4, kappa=0.1)
    np.testing.assert_allclose(opts.schedule(), [1.0, 0.1, 0.01, 1e-3, 1e-4])
    capped = bl.HomotopyOptions(sigma_0=1.0, sigma_N=1e-12, kappa=0.5, max_homotopy_iter=3)
    assert len(capped.schedule()) == 3


def _parametric_problem():
    """Upper level tracks a moving target t (a parameter) through a box-constrained follower."""
    y = ca.SX.sym("y", 2)
    q = ca.SX.sym("q", 2)
    follower = bl.ConvexLowerLevel(
        y, q, ca.sumsqr(y - q), [y[0] + y[1] - 1.0, -y[0], -y[1]], name="projection"
    )
    prob = bl.BilevelProblem(name="tracking")
    t = prob.parameter("t", 2, value=[0.2, 0.3])
    x = prob.variable("x", 2, lb=-3, ub=3)
    h = prob.add_lower_level(follower, parameters=x)
    prob.minimize(ca.sumsqr(h.y - t) + 1e-2 * ca.sumsqr(x))
    return prob, t, x, h


def test_build_once_solve_many_with_parameters_and_warm_start():
    prob, _, _, h = _parametric_problem()
    solver = bl.BilevelSolver(prob, "scholtes")
    targets = [np.array([0.2, 0.3]), np.array([0.6, 0.2]), np.array([0.9, 0.9])]
    previous = None
    for target in targets:
        cold = solver.solve(target)
        warm = solver.solve(target, warm=previous) if previous is not None else cold
        for res in (cold, warm):
            assert res.success and res.certificate.ok()
            y = np.atleast_1d(res.value(h.y))
            # the follower's projection onto the simplex is reachable exactly, so the upper level
            # gets y close to the projection of the target onto {y >= 0, y0 + y1 <= 1}
            assert y.sum() <= 1 + 1e-6 and y.min() >= -1e-6
        np.testing.assert_allclose(warm.value(h.y), cold.value(h.y), atol=1e-5)
        previous = warm
    # a warm start from the solution of the same parameters needs few iterations
    again = solver.solve(targets[-1], warm=previous)
    assert again.mpcc_result.iterations < previous.mpcc_result.iterations or (
        previous.mpcc_result.iterations <= 10
    )


def test_dual_of_named_constraint_is_usable_in_upper_level():
    y = ca.SX.sym("y")
    q = ca.SX.sym("q")
    follower = bl.ConvexLowerLevel(y, q, (y - q) ** 2, [y - 1.0], inequality_names=["cap"])
    prob = bl.BilevelProblem(name="dual_use")
    x = prob.variable("x", lb=0, ub=4)
    h = prob.add_lower_level(follower, parameters=x)
    # the leader pays for pushing against the cap: lam_cap = 2 (x - 1) when x > 1
    prob.minimize(-(h.y) + h.dual("cap"))
    res = bl.solve(prob, "scholtes")
    assert res.success
    # F(x) = -min(x, 1) + 2 max(x - 1, 0): a sharp minimum at x = 1 with F = -1 and lam = 0
    assert res.objective == pytest.approx(-1.0, abs=1e-6)
    assert res.value(h.dual("cap")) == pytest.approx(0.0, abs=1e-5)
    with pytest.raises(bl.DeclarationError, match="no constraint named 'caps'"):
        h.dual("caps")


def test_problem_declaration_errors():
    y = ca.SX.sym("y")
    q = ca.SX.sym("q", 2)
    follower = bl.ConvexLowerLevel(y, q, (y - q[0]) ** 2)
    prob = bl.BilevelProblem(name="errors")
    x = prob.variable("x")
    with pytest.raises(bl.DeclarationError, match="takes 2 parameters, got 1"):
        prob.add_lower_level(follower, parameters=x)
    prob.add_lower_level(follower, parameters=ca.vertcat(x, x), name="f")
    with pytest.raises(bl.DeclarationError, match="named 'f' exists"):
        prob.add_lower_level(follower, parameters=ca.vertcat(x, x), name="f")
    with pytest.raises(bl.DeclarationError, match="NaN"):
        prob.variable("z", 2, lb=[0.0, np.nan])
    with pytest.raises(bl.DeclarationError, match="expects a ConvexLowerLevel"):
        prob.add_lower_level("orca", parameters=x)
    stranger = ca.SX.sym("stranger")
    prob.minimize(x**2 + stranger)
    with pytest.raises(bl.DeclarationError, match="stranger"):
        prob.to_mpcc()


def test_many_lower_levels_share_one_kkt_derivation():
    y = ca.SX.sym("y", 2)
    q = ca.SX.sym("q", 2)
    follower = bl.ConvexLowerLevel(y, q, ca.sumsqr(y - q), [ca.sumsqr(y) - 1.0])
    prob = bl.BilevelProblem(name="many")
    x = prob.variable("x", 2, lb=-2, ub=2)
    handles = [prob.add_lower_level(follower, parameters=x * (1 + 0.1 * k)) for k in range(20)]
    prob.minimize(sum(ca.sumsqr(h.y - ca.DM([0.5, 0.5])) for h in handles))
    mpcc = prob.to_mpcc()
    assert len(prob._kkt_cache) == 1
    assert mpcc.n_comp == 20
    res = bl.solve(prob, "scholtes")
    assert res.success and res.certificate.ok()
    assert len(res.certificate.lower_levels) == 20


def test_certificate_names_licq_failure_at_bards_optimum():
    # at (x, y) = (1, 0) both c1: -3x + y + 3 <= 0 and y >= 0 are active with gradients +-1 in y:
    # the multipliers are not unique (only lam_c1 - lam_y = 3.5 is fixed), which the
    # certificate must say
    prob, _, _ = build_bard()
    cert = bl.solve(prob, "scholtes").certificate
    (ll_cert,) = cert.lower_levels
    assert not ll_cert.licq
    assert ll_cert.dependent == [["c1", "y_nonneg"]]
    assert "LICQ fails" in str(cert)


def test_initial_guess_accepts_vector_symbols_and_names():
    prob, t, x, h = _parametric_problem()
    w0 = prob.initial_guess([(x, [0.1, 0.2]), (h.y, [0.3, 0.4])])
    w0_named = prob.initial_guess({"x": [0.1, 0.2], "projection_0.y": [0.3, 0.4]})
    np.testing.assert_array_equal(w0, w0_named)
    np.testing.assert_array_equal(w0[:4], [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(bl.DeclarationError, match="unknown variable 'nope'"):
        prob.initial_guess({"nope": 1.0})
    with pytest.raises(bl.DeclarationError, match="not a decision variable"):
        prob.initial_guess([(t, [0.0, 0.0])])  # a parameter, not a variable


def test_portfolio_keeps_the_best_strategy_result():
    # 0 <= z0 _|_ z1 >= 0, min (z0 - 1)^2 + (z1 - 1)^2 + 0.5 z0 from w0 = (1, 0): scholtes finds
    # (0, 1) with f = 1, direct stops at the other local minimum (0.75, 0) with f = 1.4375;
    # the portfolio must keep the better one and say which strategy produced it
    z = ca.SX.sym("z", 2)
    m = bl.MPCC(
        w=z, f=(z[0] - 1) ** 2 + (z[1] - 1) ** 2 + 0.5 * z[0], G=z[0], H=z[1], w0=[1.0, 0.0]
    )
    assert bl.MPCCSolver(m, "direct").solve().objective == pytest.approx(1.4375, abs=1e-6)
    solver = bl.MPCCSolver(m, "direct")
    best = solver.solve(portfolio=["scholtes"])
    assert best.success
    assert best.objective == pytest.approx(1.0, abs=1e-6)
    assert best.strategy == "scholtes"
    assert set(solver._portfolio) == {"scholtes"}
