"""Reductions: apply / lift / invert round trips on random MPCCs (hypothesis)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import bilevel as bl

KINDS = ("standard", "standard_box", "upper_only", "h_free", "box_lower", "box_upper",
         "box_inside", "box_fixed", "box_only_lower", "box_only_upper", "box_free")


@st.composite
def mpcc_with_solution(draw):
    """A random MPCC with a point w* that is feasible and complementary by construction:
    every G_i, H_i, g_k is affine (plus a quadratic term) around w*."""
    n_w = draw(st.integers(1, 4))
    n_p = draw(st.integers(0, 1))
    n_c = draw(st.integers(1, 4))
    n_g = draw(st.integers(0, 2))
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    w, p = ca.SX.sym("w", n_w), ca.SX.sym("p", n_p)
    w_star = rng.normal(size=n_w)
    p0 = rng.normal(size=n_p)
    d = w - w_star

    def affine(value, single=False):
        if single:  # value + a (w_j - w*_j): a single-variable side
            j = int(rng.integers(n_w))
            return value + float(rng.choice([-2.0, 1.0, 3.0])) * d[j]
        e = value + ca.dot(ca.DM(rng.normal(size=n_w)), d) + rng.normal() * d[0] ** 2
        if n_p:
            e += rng.normal() * (p[0] - p0[0])
        return e

    G, H, lbG, lbH, ubH = [], [], [], [], []
    for _ in range(n_c):
        kind = draw(st.sampled_from(KINDS))
        l = rng.normal()
        u = l + 0.5 + abs(rng.normal())
        t = abs(rng.normal()) * draw(st.sampled_from([0.0, 1.0]))
        g_side = draw(st.booleans())  # which side is active at w*
        if kind == "standard":
            lg, lo, hi = 0.0, l, np.inf
            g, h = (0.0, l + t) if g_side else (t, l)
        elif kind == "standard_box":
            lg, lo, hi = 0.0, l, u
            g, h = (0.0, min(l + t, u)) if g_side else (t, l)
        elif kind == "upper_only":
            lg, lo, hi = 0.0, -np.inf, u
            g, h = (0.0, u - t) if g_side else (t, u)
        elif kind == "h_free":
            lg, lo, hi = 0.0, -np.inf, np.inf
            g, h = 0.0, rng.normal()
        elif kind == "box_lower":
            lg, lo, hi, g, h = -np.inf, l, u, t, l
        elif kind == "box_upper":
            lg, lo, hi, g, h = -np.inf, l, u, -t, u
        elif kind == "box_inside":
            lg, lo, hi, g, h = -np.inf, l, u, 0.0, (l + u) / 2
        elif kind == "box_fixed":
            lg, lo, hi, g, h = -np.inf, l, l, rng.normal(), l
        elif kind == "box_only_lower":
            lg, lo, hi = -np.inf, l, np.inf
            g, h = (0.0, l + t) if g_side else (t, l)
        elif kind == "box_only_upper":
            lg, lo, hi = -np.inf, -np.inf, u
            g, h = (0.0, u - t) if g_side else (-t, u)
        else:  # box_free
            lg, lo, hi, g, h = -np.inf, -np.inf, np.inf, 0.0, rng.normal()
        G.append(affine(g, single=draw(st.booleans())))
        H.append(affine(h, single=draw(st.booleans())))
        lbG.append(lg)
        lbH.append(lo)
        ubH.append(hi)
    rows = [affine(0.0) for _ in range(n_g)]
    f = ca.sumsqr(w - rng.normal(size=n_w)) + (p[0] * w[0] if n_p else 0)
    m = bl.MPCC(w=w, f=f, G=ca.vertcat(*G), H=ca.vertcat(*H), g=ca.vertcat(*rows) if rows
                else None, p=p, lbg=-0.5 * np.ones(n_g), ubg=0.5 * np.ones(n_g), lbG=lbG,
                lbH=lbH, ubH=ubH, lbw=w_star - 1.0, ubw=w_star + 1.0, p0=p0, name="random")
    return m, w_star, p0


def _chains(strategy):
    return [
        [bl.Canonicalize()],
        [bl.Canonicalize(), bl.SideSlacks()],
        [bl.Canonicalize(), bl.make_strategy(strategy)],
        [bl.Canonicalize(), bl.SideSlacks(), bl.make_strategy(strategy)],
    ]


@settings(max_examples=40, deadline=None)
@given(mpcc_with_solution(), st.sampled_from(sorted(bl.LOCAL_STRATEGIES)))
def test_lift_then_invert_is_the_identity(data, strategy):
    m, w_star, p0 = data
    assert m.complementarity_residual(w_star, p0) <= 1e-12
    assert m.constraint_violation(w_star, p0) <= 1e-12
    rng = np.random.default_rng(0)
    for reductions in _chains(strategy):
        chain = bl.Chain(reductions)
        out, inverses = chain.apply(m)
        assert len(inverses) == len(reductions)
        for w in (w_star, w_star + 0.1 * rng.normal(size=m.n_w)):
            x = chain.lift(w, p0)
            n_x = int((out.x if hasattr(out, "x") else out.z).numel())
            assert x.size == n_x
            back = chain.invert(bl.Solution(x, np.ones(n_x), np.ones(int(out.g.numel()))))
            np.testing.assert_array_equal(back.x, w)
            assert back.lam_x.size == m.n_w and back.lam_g.size == m.n_g


@settings(max_examples=40, deadline=None)
@given(mpcc_with_solution(), st.booleans())
def test_a_canonical_solution_maps_back_with_the_same_residual_and_objective(data, slacks):
    """w* lifts to a feasible, complementary canonical point with the same objective, and that
    point maps back to w* (natural residual 0 again)."""
    m, w_star, p0 = data
    chain = bl.Chain([bl.Canonicalize(), bl.SideSlacks()] if slacks else [bl.Canonicalize()])
    cm, _ = chain.apply(m)
    z = chain.lift(w_star, p0)
    fun = ca.Function("cm", [cm.z, cm.p], [cm.f, cm.g, cm.G, cm.H])
    f, g, G, H = (np.array(v).ravel() for v in fun(z, p0))
    tol = 1e-9
    assert np.all(z >= cm.lbz - tol) and np.all(z <= cm.ubz + tol)
    assert np.all(g >= cm.lbg - tol) and np.all(g <= cm.ubg + tol)
    assert np.all(G >= -tol) and np.all(H >= -tol)
    assert np.max(np.abs(np.minimum(G, H)), initial=0.0) <= tol
    assert f[0] == pytest.approx(float(m.evaluate(w_star, p0)["f"]), abs=1e-12)
    w = chain.invert(bl.Solution(z)).x
    a = m.assess(w, p0)
    assert a.complementarity <= tol and a.violation <= tol
    assert a.objective == pytest.approx(f[0], abs=1e-12)


def test_side_slacks_leave_simple_sides_alone():
    w = ca.SX.sym("w", 2)
    m = bl.MPCC(w=w, f=ca.sumsqr(w), G=ca.vertcat(2 * w[0] + 1, w[0] * w[1]),
                H=ca.vertcat(w[1], w[0]))
    cm = bl.Chain([bl.Canonicalize(), bl.SideSlacks()]).apply(m)[0]
    assert int(cm.z.numel()) == 3 and int(cm.g.numel()) == 1  # only w0 w1 got a slack
