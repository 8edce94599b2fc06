"""Kernels: lifted repeated maps whose derivatives are assembled per kernel (bilevel.kernels)."""

from __future__ import annotations

import shutil

import casadi as ca
import numpy as np
import pytest

import bilevel as bl
from bilevel.backends import build_nlp_solver
from bilevel.errors import DeclarationError
from bilevel.kernels import structured_derivatives


def _toy_kernel() -> ca.Function:
    a = ca.SX.sym("a", 3)
    out = ca.vertcat(ca.sin(a[0]) * a[1], ca.exp(0.3 * a[2]) * a[0] ** 2,
                     ca.if_else(a[0] > a[1], a[0] * a[2], ca.cos(a[1])))
    return ca.Function("toy_kernel", [a], [out])


def _toy_problem():
    K = _toy_kernel()
    prob = bl.BilevelProblem(name="kernel_toy")
    x = prob.variable("x", 4, lb=-2, ub=2)
    P = prob.parameter("P", 2)
    # entries: variables (with coefficients), parameter expressions, the same variable twice
    z1 = prob.kernel(K, [ca.vertcat(x[0], x[1], P[0]), ca.vertcat(2 * x[2], P[1], -x[0])],
                     name="first")
    z2 = prob.kernel(K, [ca.vertcat(x[3], x[3], P[0] + P[1])], name="second")
    zs = z1 + z2
    prob.subject_to(ca.sumsqr(ca.vertcat(*zs)) + x[1] * x[2], ub=3)
    prob.minimize(ca.sumsqr(x - 0.3) + zs[0][0] * zs[1][1] + ca.cos(zs[2][0]) + zs[1][2] ** 2)
    return prob


@pytest.mark.parametrize("compile_", [False, True])
def test_assembled_derivatives_equal_flat_casadi(compile_, tmp_path):
    if compile_ and shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    m = _toy_problem().to_mpcc()
    kernels = m.kernels
    assert [k.name for k in kernels] == ["first", "second"]
    st = structured_derivatives(m.w, m.p, m.f, m.g, kernels, compile=compile_,
                                cache_dir=tmp_path, name="toy")
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", m.g.numel())
    flat_j = ca.Function("fj", [m.w, m.p], [m.g, ca.jacobian(m.g, m.w)])
    flat_h = ca.Function("fh", [m.w, m.p, lf, lg],
                         [ca.triu(ca.hessian(lf * m.f + ca.dot(lg, m.g), m.w)[0])])
    rng = np.random.default_rng(3)
    for _ in range(5):
        w, p = rng.normal(size=m.n_w), rng.normal(size=2)
        l0, lam = rng.normal(), rng.normal(size=m.n_g)
        g1, J1 = st.jac_g(w, p)
        g2, J2 = flat_j(w, p)
        np.testing.assert_allclose(np.array(g1), np.array(g2), atol=1e-12)
        np.testing.assert_allclose(ca.densify(J1).full(), ca.densify(J2).full(), atol=1e-12)
        H1, H2 = st.hess_lag(w, p, l0, lam), flat_h(w, p, l0, lam)
        assert H1.sparsity().is_triu()
        np.testing.assert_allclose(ca.densify(H1).full(), ca.densify(H2).full(), atol=1e-11)


def test_compiled_evaluation_gives_the_flat_values(tmp_path):
    """`MPCC.compile_evaluation`: f, g, G, H and the assessments of a point are those of the
    flat expressions (kernel rows through the compiled value functions), at feasible and
    infeasible points alike."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    flat = _toy_problem().to_mpcc()
    fast = _toy_problem().to_mpcc()
    fast.compile_evaluation(tmp_path)
    assert "_kernel_eval" in fast.__dict__
    rng = np.random.default_rng(4)
    for _ in range(5):
        w, p = rng.normal(size=flat.n_w), rng.normal(size=2)
        a, b = flat.evaluate(w, p), fast.evaluate(w, p)
        for key in ("g", "G", "H"):
            np.testing.assert_allclose(b[key], a[key], rtol=1e-13, atol=1e-13)
        assert b["f"] == pytest.approx(a["f"], rel=1e-13, abs=1e-13)
        assert tuple(vars(fast.assess(w, p)).values()) == pytest.approx(
            tuple(vars(flat.assess(w, p)).values()), rel=1e-12, abs=1e-12)
    # the flat function was never built: every value above came from the kernel evaluation
    assert "_buffered" not in fast.__dict__ and "_buffered" in flat.__dict__


def test_compiled_evaluation_without_gcc_keeps_the_flat_one(monkeypatch, caplog):
    """No compiler: one warning, the flat evaluation stays, and it is not tried again."""
    import bilevel.kernels as kernels

    calls = []

    def no_gcc(*args, **kwargs):
        calls.append(1)
        raise RuntimeError("compiling kernels failed: gcc: not found")

    monkeypatch.setattr(kernels, "compile_functions", no_gcc)
    m = _toy_problem().to_mpcc()
    with caplog.at_level("WARNING"):
        m.compile_evaluation()
        m.compile_evaluation()
    assert len(calls) == 1
    assert sum("kernel compilation failed" in r.message for r in caplog.records) == 1
    w = np.linspace(-1, 1, m.n_w)
    assert np.array_equal(m.evaluate(w, np.zeros(2))["g"],
                          _toy_problem().to_mpcc().evaluate(w, np.zeros(2))["g"])


def test_kernel_solver_reaches_the_flat_solvers_answer():
    m = _toy_problem().to_mpcc()
    cm = m.canonical()
    nlp = bl.make_strategy("direct").relax(cm)
    flat = build_nlp_solver(nlp, "ipopt", {"ipopt.tol": 1e-10})
    kern = build_nlp_solver(nlp, "ipopt", {"ipopt.tol": 1e-10}, kernels=m.kernels)
    args = {"x0": nlp.x0(np.full(cm.z.numel(), 0.1)), "p": [0.2, -0.4, 1e-6], "lbx": nlp.lbx,
            "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
    a, b = flat(**args), kern(**args)
    assert flat.stats()["success"] and kern.stats()["success"]
    np.testing.assert_allclose(np.array(a["x"]), np.array(b["x"]), atol=1e-7)
    assert flat.stats()["iter_count"] == kern.stats()["iter_count"]


def test_kernel_arguments_must_be_variables_or_parameters():
    K = _toy_kernel()
    prob = bl.BilevelProblem(name="bad")
    x = prob.variable("x", 2)
    P = prob.parameter("P", 1)
    prob.kernel(K, [ca.vertcat(x[0] * x[1], P[0], x[0])], name="nonlinear")
    m = prob.to_mpcc()
    with pytest.raises(DeclarationError, match="nonlinear"):
        structured_derivatives(m.w, m.p, m.f, m.g, m.kernels)
    prob2 = bl.BilevelProblem(name="bad2")
    y = prob2.variable("y", 2)
    prob2.kernel(K, [ca.vertcat(y[0] + y[1], 1.0, 2.0)], name="several")
    m2 = prob2.to_mpcc()
    with pytest.raises(DeclarationError, match="several decision variables"):
        structured_derivatives(m2.w, m2.p, m2.f, m2.g, m2.kernels)


def test_kernel_declaration_errors_name_the_problem():
    K = _toy_kernel()
    prob = bl.BilevelProblem(name="decl")
    x = prob.variable("x", 3)
    with pytest.raises(DeclarationError, match="argument 0 has 2 entries"):
        prob.kernel(K, [x[0:2]], name="short")
    with pytest.raises(DeclarationError, match="at least one argument"):
        prob.kernel(K, [], name="empty")
    prob.kernel(K, [x], name="ok")
    with pytest.raises(DeclarationError, match="taken"):
        prob.kernel(K, [x], name="ok")
    two_out = ca.Function("two", [ca.SX.sym("a", 2)], [ca.SX(1), ca.SX(2)])
    with pytest.raises(DeclarationError, match="one input and one output"):
        prob.kernel(two_out, [x[0:2]], name="two")


def test_mpcc_solver_uses_kernels_and_gets_the_same_result():
    """A bilevel problem whose lower-level parameter comes from a kernel: MPCCSolver with the
    kernel's assembled derivatives and without them (flat) reach the same point."""
    import dataclasses

    a = ca.SX.sym("a", 2)
    K = ca.Function("wave", [a], [ca.sin(a[0]) + 0.5 * a[1] ** 2])
    y = ca.SX.sym("y")
    q = ca.SX.sym("q")
    ll = bl.ConvexLowerLevel(variables=y, parameters=q, objective=(y - q) ** 2,
                             inequalities=[-y], name="clip")
    prob = bl.BilevelProblem(name="kernel_bilevel")
    x = prob.variable("x", 2, lb=-2, ub=2)
    (z,) = prob.kernel(K, [ca.vertcat(x[0], x[1])], name="wave")
    h = prob.add_lower_level(ll, parameters=z)
    prob.minimize((h.y[0] - 0.7) ** 2 + 0.1 * ca.sumsqr(x))
    m = prob.to_mpcc()
    flat = dataclasses.replace(m, meta={})
    res_k = bl.MPCCSolver(m, "scholtes").solve(w0=np.full(m.n_w, 0.3))
    res_f = bl.MPCCSolver(flat, "scholtes").solve(w0=np.full(m.n_w, 0.3))
    assert res_k.success and res_f.success
    np.testing.assert_allclose(res_k.w, res_f.w, atol=1e-6)
    assert res_k.objective == pytest.approx(res_f.objective, abs=1e-8)


def test_scalar_input_kernel_with_several_columns():
    a = ca.SX.sym("a")
    K = ca.Function("cube", [a], [a**3])
    prob = bl.BilevelProblem(name="scalar")
    x = prob.variable("x", 3)
    zs = prob.kernel(K, [x[0], -x[1], x[2]], name="cubes")
    prob.minimize(ca.sumsqr(ca.vertcat(*zs)) + ca.sumsqr(x))
    m = prob.to_mpcc()
    st = structured_derivatives(m.w, m.p, m.f, m.g, m.kernels)
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", m.g.numel())
    flat_h = ca.Function("fh", [m.w, m.p, lf, lg],
                         [ca.triu(ca.hessian(lf * m.f + ca.dot(lg, m.g), m.w)[0])])
    w, lam = np.linspace(-1, 1, m.n_w), np.linspace(0.5, -0.5, m.n_g)
    np.testing.assert_allclose(ca.densify(st.hess_lag(w, [], 1.0, lam)).full(),
                               ca.densify(flat_h(w, [], 1.0, lam)).full(), atol=1e-12)


def test_non_differentiable_dependence_on_variables_is_rejected():
    K = _toy_kernel()
    prob = bl.BilevelProblem(name="floor")
    x = prob.variable("x", 2)
    prob.kernel(K, [ca.vertcat(ca.floor(x[0]), x[1], 1.0)], name="floored")
    m = prob.to_mpcc()
    with pytest.raises(DeclarationError, match="non-differentiable operation"):
        structured_derivatives(m.w, m.p, m.f, m.g, m.kernels)
