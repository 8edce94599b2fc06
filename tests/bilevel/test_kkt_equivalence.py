"""Property: solving a lower level through its KKT MPCC gives the same y as a direct solve.

Hypothesis draws strongly convex parametric QPs and QCQPs with a planted active set at a planted
parameter, then evaluates them at random parameters (so the active set changes). The bilevel
problem has no upper-level choice (objective 0, parameters fixed), so its MPCC feasible set is
exactly the lower level's KKT set; every strategy must return the argmin that proxsuite (QP) or
cvxpy/Clarabel (QCQP) computes independently (the global strategies too, on the QPs).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

import bilevel as bl
from bilevel.qp import solve_qp

STRATEGY_NAMES = sorted(bl.LOCAL_STRATEGIES)
# the global ones too (a QP lower level is in their class), but big_m: it needs multiplier
# bounds that the LP relaxation of a lower level does not give (tests/bilevel/test_global.py)
QP_STRATEGY_NAMES = sorted(set(bl.STRATEGIES) - {"big_m"})


@dataclass
class RandomQP:
    P: np.ndarray  # (n, n) positive definite
    q0: np.ndarray  # (n,)
    B: np.ndarray  # (n, m) parameter effect on the linear term
    A: np.ndarray  # (k, n) inequality rows: A y <= b0 + C p
    b0: np.ndarray
    C: np.ndarray  # (k, m)
    disc: tuple[np.ndarray, float] | None  # ||y - c||^2 <= r^2 (QCQP) or None
    p: np.ndarray  # evaluation parameter


@st.composite
def random_qps(draw, quadratic_constraint: bool) -> RandomQP:
    seed = draw(st.integers(0, 2**31 - 1))
    n = draw(st.integers(1, 4))
    m = draw(st.integers(1, 3))
    k = draw(st.integers(1, 5))
    rng = np.random.default_rng(seed)
    L = rng.standard_normal((n, n))
    P = L @ L.T + 0.2 * np.eye(n)
    A = rng.standard_normal((k, n))
    y_star = rng.standard_normal(n)
    active = rng.random(k) < 0.5
    slack = np.where(active, 0.0, rng.uniform(0.1, 1.0, k))
    p_plant = rng.standard_normal(m)
    C = rng.standard_normal((k, m)) * 0.5
    b0 = A @ y_star + slack - C @ p_plant
    lam = np.where(active, rng.uniform(0.1, 2.0, k), 0.0)
    B = rng.standard_normal((n, m)) * 0.5
    q0 = -(P @ y_star + A.T @ lam) - B @ p_plant
    disc = None
    if quadratic_constraint:
        center = y_star + rng.standard_normal(n) * 0.3
        radius = float(np.linalg.norm(y_star - center) * rng.uniform(0.8, 1.5) + 0.05)
        disc = (center, radius)
    # evaluate at the planted parameter or nearby (active set may change)
    p = p_plant + rng.standard_normal(m) * draw(st.sampled_from([0.0, 0.3, 1.0]))
    return RandomQP(P, q0, B, A, b0, C, disc, p)


def _lower_level(qp: RandomQP) -> bl.ConvexLowerLevel:
    n, m = qp.P.shape[0], qp.B.shape[1]
    y, p = ca.SX.sym("y", n), ca.SX.sym("p", m)
    P, q0, B, A, b0, C = (ca.DM(v) for v in (qp.P, qp.q0, qp.B, qp.A, qp.b0, qp.C))
    f = 0.5 * ca.bilin(P, y, y) + ca.dot(q0 + B @ p, y)
    g = [A @ y - b0 - C @ p]
    if qp.disc is not None:
        c, r = qp.disc
        g.append(ca.sumsqr(y - ca.DM(c)) - r**2)
    return bl.ConvexLowerLevel(y, p, f, ca.vertcat(*g), name="random")


def _reference(qp: RandomQP) -> np.ndarray | None:
    q = qp.q0 + qp.B @ qp.p
    h = qp.b0 + qp.C @ qp.p
    if qp.disc is None:
        y_qp, ok = solve_qp(qp.P, q, qp.A, h)
        return y_qp if ok else None
    # cvxpy/Clarabel finds the argmin to about 1e-6 in y at its tightest reliable tolerance
    # (the disc becomes a second-order cone); IPOPT on the QCQP itself, started there, gets it to
    # machine precision. Both are independent of the library's KKT/MPCC pipeline.
    n = qp.P.shape[0]
    y = cp.Variable(n)
    c, r = qp.disc
    prob = cp.Problem(
        cp.Minimize(0.5 * cp.quad_form(y, cp.psd_wrap(qp.P)) + q @ y),
        [qp.A @ y <= h, cp.sum_squares(y - c) <= r**2],
    )
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return None
    y_cvx = np.asarray(y.value)
    ys = ca.SX.sym("y", n)
    nlp = {
        "x": ys,
        "f": 0.5 * ca.bilin(ca.DM(qp.P), ys, ys) + ca.dot(ca.DM(q), ys),
        "g": ca.vertcat(ca.DM(qp.A) @ ys - ca.DM(h), ca.sumsqr(ys - ca.DM(c)) - r**2),
    }
    opts = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-13,
        "ipopt.bound_relax_factor": 0.0,
    }
    solver = ca.nlpsol("qcqp_reference", "ipopt", nlp, opts)
    sol = solver(x0=y_cvx, lbg=-np.inf, ubg=0.0)
    y_ref = np.array(sol["x"]).ravel()
    assert solver.stats()["success"]
    np.testing.assert_allclose(y_ref, y_cvx, atol=1e-4)  # the two references agree
    return y_ref


def _interior_margin(qp: RandomQP) -> float:
    """Largest t such that some y satisfies every inequality with slack t (capped at 1)."""
    n = qp.P.shape[0]
    h = qp.b0 + qp.C @ qp.p
    if qp.disc is None:  # an LP: max t s.t. A y + t <= h, t <= 1
        k = qp.A.shape[0]
        lp = linprog(
            np.r_[np.zeros(n), -1.0],
            A_ub=np.c_[qp.A, np.ones(k)],
            b_ub=h,
            bounds=[(None, None)] * n + [(None, 1.0)],
            method="highs",
        )
        return -float(lp.fun) if lp.status == 0 else -np.inf
    y, t = cp.Variable(n), cp.Variable()
    cons = [qp.A @ y + t <= qp.b0 + qp.C @ qp.p, t <= 1.0]
    if qp.disc is not None:
        c, r = qp.disc
        cons.append(cp.sum_squares(y - c) + t <= r**2)
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(t.value) if prob.status == cp.OPTIMAL else -np.inf


def _check(qp: RandomQP, strategy: str) -> None:
    # The property is about well-posed lower levels: a feasible set with an interior (Slater with
    # a margin). Draws whose moved constraints pin y to (almost) a single point or leave nothing
    # feasible are discarded, not silently passed.
    assume(_interior_margin(qp) >= 1e-3)
    y_ref = _reference(qp)
    assert y_ref is not None, "reference solver failed on a problem with an interior"
    ll = _lower_level(qp)
    prob = bl.BilevelProblem(name="kkt_equivalence")
    p = prob.parameter("p", ll.n_p, value=qp.p)
    handle = prob.add_lower_level(ll, parameters=p)
    prob.minimize(0.0)
    res = bl.solve(prob, strategy)
    y = np.atleast_1d(res.value(handle.y))
    lam = np.atleast_1d(res.value(handle.lam))
    assert res.success, (res.status, res.mpcc_result.history[-1:], res.mpcc_result.optimality)
    mr = res.mpcc_result
    detail = (mr.polished, mr.complementarity_residual, str(res.certificate))
    np.testing.assert_allclose(y, y_ref, atol=1e-6, rtol=0, err_msg=str(detail))
    assert lam.min() >= -1e-8  # dual feasibility
    assert res.certificate is not None and res.certificate.ok(1e-6), str(res.certificate)


@pytest.mark.parametrize("strategy", QP_STRATEGY_NAMES)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(qp=random_qps(quadratic_constraint=False))
def test_qp_kkt_solution_equals_direct_solution(strategy: str, qp: RandomQP) -> None:
    _check(qp, strategy)


@pytest.mark.parametrize("strategy", STRATEGY_NAMES)
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(qp=random_qps(quadratic_constraint=True))
def test_qcqp_kkt_solution_equals_direct_solution(strategy: str, qp: RandomQP) -> None:
    _check(qp, strategy)
