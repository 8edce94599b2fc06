"""CQ checks catch constructed violations and say what they mean."""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np
import pytest

import bilevel as bl


def test_licq_fails_for_collinear_active_constraints_and_names_them():
    y, p = ca.SX.sym("y", 2), ca.SX.sym("p")
    ll = bl.ConvexLowerLevel(
        y,
        p,
        ca.sumsqr(y),
        [1 - y[0] - y[1], 2 - 2 * y[0] - 2 * y[1], y[0] - 5],
        inequality_names=["line", "same_line_scaled", "cap"],
    )
    res = bl.check_licq(ll, np.array([0.5, 0.5]), np.array([0.0]))
    assert not res.holds
    assert res.active == ["line", "same_line_scaled"]
    assert res.rank == 1
    assert res.dependent == [["line", "same_line_scaled"]]


def test_licq_holds_for_independent_constraints():
    y, p = ca.SX.sym("y", 2), ca.SX.sym("p")
    ll = bl.ConvexLowerLevel(y, p, ca.sumsqr(y), [1 - y[0], 1 - y[1]])
    res = bl.check_licq(ll, np.array([1.0, 1.0]), np.array([0.0]))
    assert res.holds and res.rank == 2 and res.dependent == []


def test_slater_fails_for_empty_interior():
    y, p = ca.SX.sym("y", 2), ca.SX.sym("p")
    # the disc ||y||^2 <= p^2 has no interior when p = 0
    ll = bl.ConvexLowerLevel(y, p, ca.sumsqr(y - 1), [ca.sumsqr(y) - p**2])
    res = bl.check_slater(ll, np.array([[1.0], [0.0]]))
    assert res.failed_samples == [1]
    assert res.margins[0] > 0.9
    assert not res.holds


def test_refined_slater_accepts_affine_rows_without_interior():
    y, p = ca.SX.sym("y", 2), ca.SX.sym("p")
    # affine rows y0 <= 0 and -y0 <= 0 pin y0 = 0 (no interior), but the refined
    # condition only needs strict feasibility of the non-affine row
    ll = bl.ConvexLowerLevel(y, p, ca.sumsqr(y), [y[0], -y[0], ca.sumsqr(y) - 1 - p**2])
    res = bl.check_slater(ll, np.array([[0.0], [1.0]]))
    assert res.holds, res


def test_report_warns_and_explains():
    y, p = ca.SX.sym("y", 2), ca.SX.sym("p")
    ll = bl.ConvexLowerLevel(y, p, y[0] ** 2, [ca.sumsqr(y) - p**2])  # not strongly convex
    with pytest.warns(bl.QualificationWarning) as record:
        report = ll.check(np.array([[0.0], [1.0]]))
    messages = " ".join(str(r.message) for r in record)
    assert "strong convexity not shown" in messages
    assert "Slater fails at parameter samples [0]" in messages
    assert not report.ok
    text = str(report)
    assert "convexity in y: convex" in text and "Slater" in text


def test_clean_report_emits_no_warning():
    y, p = ca.SX.sym("y", 2), ca.SX.sym("p", 2)
    ll = bl.ConvexLowerLevel(y, p, ca.sumsqr(y - p), [ca.sumsqr(y) - 4])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        report = ll.check(np.random.default_rng(1).standard_normal((4, 2)))
    assert report.ok and report.strongly_convex
