"""MPCC standard form: pair kinds, natural residuals, canonical lifting, JSON files."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

import bilevel as bl
from bilevel.backends import build_nlp_solver
from bilevel.mpcc import PairKind

INF = np.inf


def _mixed_mpcc() -> bl.MPCC:
    """One pair of every kind on five variables (G_i = w_i, H_i = w_{i+5} + c_i)."""
    w = ca.SX.sym("w", 10)
    G = w[:5]
    H = w[5:] + ca.DM([0.0, 0.0, 0.0, 0.0, 1.0])
    return bl.MPCC(
        w=w,
        f=ca.sumsqr(w),
        G=G,
        H=H,
        lbG=[0, 0, 0, -INF, -INF],
        lbH=[0, 2.0, -INF, -1.0, 0.0],
        ubH=[INF, 5.0, 3.0, 1.0, INF],
    )


def test_pair_kinds_are_classified():
    m = _mixed_mpcc()
    assert m.kinds == [
        PairKind.STANDARD,
        PairKind.STANDARD,
        PairKind.UPPER_ONLY,
        PairKind.BOX,
        PairKind.BOX,
    ]


def test_natural_residual_formulas_per_kind():
    m = _mixed_mpcc()
    w = np.array([0.3, 0.5, 0.2, -0.4, 0.7, 0.1, 2.25, 2.5, 0.2, 0.0])
    G = w[:5]
    H = w[5:] + np.array([0, 0, 0, 0, 1.0])
    expected = [
        abs(min(G[0], H[0])),  # standard
        abs(min(G[1], H[1] - 2.0)),  # shifted lower bound
        abs(min(G[2], 3.0 - H[2])),  # upper-only
        abs(H[3] - np.clip(H[3] - G[3], -1.0, 1.0)),  # box, interior H: |G| unless clipped
        abs(H[4] - max(H[4] - G[4], 0.0)),  # box with l = 0, u = inf: the standard pair
    ]
    np.testing.assert_allclose(m.natural_residuals(w), expected, atol=1e-15)
    # the residual is never the product
    assert m.complementarity_residual(w) == pytest.approx(max(expected))


def test_residual_zero_at_box_pair_solutions():
    w = ca.SX.sym("w", 2)
    m = bl.MPCC(w=w, f=0, G=w[0], H=w[1], lbG=[-INF], lbH=[-1.0], ubH=[1.0])
    for point in (
        [0.7, -1.0],
        [-0.3, 1.0],
        [0.0, 0.2],
    ):  # H at l with G>=0, at u with G<=0, interior
        assert m.complementarity_residual(np.array(point)) == 0.0
    assert m.complementarity_residual(np.array([-0.5, -1.0])) == pytest.approx(0.5)


def test_constraint_violation_covers_bounds_and_signs():
    w = ca.SX.sym("w", 2)
    m = bl.MPCC(w=w, f=0, g=w[0] + w[1], lbg=[0], ubg=[1], G=w[0], H=w[1], lbw=[-1, -1], ubw=[1, 1])
    assert m.constraint_violation(np.array([0.5, 0.0])) == 0.0
    assert m.constraint_violation(np.array([-0.2, 0.0])) == pytest.approx(0.2)  # G < 0 and g < 0
    assert m.constraint_violation(np.array([1.5, 0.0])) == pytest.approx(0.5)  # ubw and ubg


def test_constraint_violation_equals_the_entrywise_definition():
    """On random points of an MPCC with standard, upper-only and box pairs and bounds on w and
    g: the largest of the entrywise bound violations of w, g, the sign conditions G >= lbG
    (not box pairs) and lbH <= H <= ubH, computed here from scratch; a non-finite value
    anywhere (also where no finite bound looks) is an infinite violation."""
    w = ca.SX.sym("w", 10)
    base = _mixed_mpcc()
    m = bl.MPCC(w=w, f=ca.sumsqr(w), g=ca.vertcat(w[0] + w[1], w[2] * w[3]), lbg=[-1, -INF],
                ubg=[1, 0.5], G=w[:5], H=w[5:] + ca.DM([0.0, 0.0, 0.0, 0.0, 1.0]),
                lbG=base.lbG, lbH=base.lbH, ubH=base.ubH, lbw=[-2] * 5 + [-INF] * 5,
                ubw=[2] * 10)
    rng = np.random.default_rng(5)
    box = np.array([k is bl.PairKind.BOX for k in m.kinds])
    for _ in range(50):
        x = rng.normal(scale=2.0, size=10)
        v = m.evaluate(x)
        parts = [m.lbw - x, x - m.ubw, m.lbg - v["g"], v["g"] - m.ubg,
                 np.where(box, -np.inf, m.lbG - v["G"]), m.lbH - v["H"], v["H"] - m.ubH]
        expected = max(0.0, max(float(np.max(q)) for q in parts))
        assert m.constraint_violation(x) == pytest.approx(expected, abs=1e-15)
    for i, value in ((6, np.nan), (3, np.nan), (7, -np.inf)):
        # H_1 = w_6 (finite bounds); G_3 = w_3 of a box pair (no sign condition); H_2 = w_7 of
        # the upper-only pair at -inf, where neither lbH nor lbw is finite
        x = np.zeros(10)
        x[i] = value
        assert m.constraint_violation(x) == np.inf, (i, value)


def test_canonical_lifting_solves_box_mcp():
    # min (w0 - 2)^2 + (w1 - 3)^2 with G = w0 free against H = w1 in [0, 1]:
    # H = 1 needs G <= 0 (w0 <= 0): best (0, 1), f = 8; H = 0 needs w0 >= 0: (2, 0), f = 9;
    # 0 < H < 1 needs w0 = 0: f > 8. So w = (0, 1), f = 8.
    w = ca.SX.sym("w", 2)
    m = bl.MPCC(
        w=w,
        f=(w[0] - 2) ** 2 + (w[1] - 3) ** 2,
        G=w[0],
        H=w[1],
        lbG=[-INF],
        lbH=[0.0],
        ubH=[1.0],
        w0=[0.5, 0.5],
    )
    cm = m.canonical()
    assert cm.n_lifted == 2 and cm.n_comp == 2
    res = bl.MPCCSolver(m, "scholtes").solve()
    assert res.success
    np.testing.assert_allclose(res.w, [0.0, 1.0], atol=1e-6)
    assert res.objective == pytest.approx(8.0, abs=1e-6)


def test_mismatched_pair_sizes_and_bad_bounds():
    w = ca.SX.sym("w", 3)
    with pytest.raises(bl.DeclarationError, match="same length"):
        bl.MPCC(w=w, f=0, G=w[:2], H=w[2])
    with pytest.raises(bl.DeclarationError, match="NaN"):
        bl.MPCC(w=w, f=0, G=w[0], H=w[1], lbw=[0, np.nan, 0])
    with pytest.raises(bl.DeclarationError, match="lbw must have 3 entries, got 2"):
        bl.MPCC(w=w, f=0, G=w[0], H=w[1], lbw=[0, 0])
    with pytest.raises(bl.DeclarationError, match="exceeds"):
        bl.MPCC(w=w, f=0, G=w[0], H=w[1], lbw=[1, 0, 0], ubw=[0, 1, 1])
    with pytest.raises(bl.DeclarationError, match="lbG must be 0 or -inf"):
        bl.MPCC(w=w, f=0, G=w[0], H=w[1], lbG=[1.0])


def test_json_round_trip(tmp_path):
    m = _mixed_mpcc()
    path = tmp_path / "mixed.json"
    m.to_json(path)
    back = bl.MPCC.from_json(path)
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = rng.standard_normal(m.n_w)
        a, b = m.evaluate(x), back.evaluate(x)
        for key in ("f", "G", "H"):
            np.testing.assert_allclose(a[key], b[key])
    np.testing.assert_array_equal(back.lbH, m.lbH)
    np.testing.assert_array_equal(back.ubH, m.ubH)
    assert back.kinds == m.kinds


def test_malformed_json_errors_name_file_and_key(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(bl.MPCCFormatError, match="bad.json.*not valid JSON"):
        bl.MPCC.from_json(bad)
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"w": "", "lbw": [0.0]}))
    with pytest.raises(bl.MPCCFormatError, match="missing keys"):
        bl.MPCC.from_json(partial)
    m = _mixed_mpcc()
    good = tmp_path / "good.json"
    m.to_json(good)
    data = json.loads(good.read_text())
    data["f_fun"] = "garbage"
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(data))
    with pytest.raises(bl.MPCCFormatError, match="cannot deserialize 'f_fun'"):
        bl.MPCC.from_json(broken)
    with pytest.raises(bl.MPCCFormatError, match="not found"):
        bl.MPCC.from_json(tmp_path / "missing.json")


def test_mpeclib_files_load(shared_dir):
    files = sorted((shared_dir / "data" / "mpeclib").glob("*.nl.json"))
    assert len(files) == 86
    small = [f for f in files if f.stat().st_size < 200_000]
    for f in small:
        m = bl.MPCC.from_json(f)
        val = m.evaluate(np.clip(m.w0, m.lbw, m.ubw))
        assert np.isfinite(val["f"]), f.name
        assert len(m.kinds) == m.n_comp


def test_side_slacks_keep_the_problem_and_lift_only_general_sides():
    # G = (w0 + w1 - 1, w2) against H = (w3, w0^2 + 0.5): the general sides w0 + w1 - 1 and
    # w0^2 + 0.5 become slacks; w2 and w3 are single variables and stay.
    w = ca.SX.sym("w", 4)
    m = bl.MPCC(w=w, f=ca.sumsqr(w - 0.4), G=ca.vertcat(w[0] + w[1] - 1, w[2]),
                H=ca.vertcat(w[3], w[0] ** 2 + 0.5), w0=[0.3, 0.9, 0.2, 0.1])
    cm = m.canonical()
    lifted = cm.with_side_slacks()
    assert lifted.n_lifted == cm.n_lifted + 2
    assert lifted.z.numel() == cm.z.numel() + 2 and lifted.g.numel() == cm.g.numel() + 2
    assert lifted.with_side_slacks().z.numel() == lifted.z.numel()  # nothing left to lift
    z = lifted.lift_w(m.w0)
    np.testing.assert_allclose(z[-2:], [0.3 + 0.9 - 1, 0.3**2 + 0.5])
    g = np.array(ca.Function("g", [lifted.z, lifted.p], [lifted.g])(z, m.p0)).ravel()
    np.testing.assert_allclose(g[-2:], 0.0, atol=1e-15)  # the rows side - s hold at the lift
    G = np.array(ca.Function("G", [lifted.z], [lifted.G])(z)).ravel()
    np.testing.assert_allclose(G, [0.2, 0.2], atol=1e-15)  # (s, w2)
    np.testing.assert_allclose(lifted.w_of_z(z), m.w0)


def test_side_slacks_reach_the_same_solution():
    w = ca.SX.sym("w", 2)
    m = bl.MPCC(w=w, f=(w[0] - 1) ** 2 + (w[1] - 1) ** 2, G=w[0] + 0.5 * w[1], H=w[1],
                w0=[0.5, 0.5])
    for strategy in ("penalty", "scholtes"):
        cm = m.canonical()
        nlp_a = bl.make_strategy(strategy).relax(cm)
        lifted = cm.with_side_slacks()
        nlp_b = bl.make_strategy(strategy).relax(lifted)
        out = []
        for c, nlp in ((cm, nlp_a), (lifted, nlp_b)):
            solver = build_nlp_solver(nlp, "ipopt", {"ipopt.tol": 1e-10})
            sol = solver(x0=nlp.x0(c.lift_w(m.w0)), p=[1e-4], lbx=nlp.lbx, ubx=nlp.ubx,
                         lbg=nlp.lbg, ubg=nlp.ubg)
            out.append(c.w_of_z(np.array(sol["x"]).ravel()[: nlp.n_z]))
        np.testing.assert_allclose(out[0], out[1], atol=1e-4)
