"""Stationarity classification at biactive points with known answers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import bilevel as bl
from bilevel.stationarity import StationarityChecker


def _classify(f_of_z, point):
    z = ca.SX.sym("z", 2)
    m = bl.MPCC(w=z, f=f_of_z(z), G=z[0], H=z[1])
    return StationarityChecker(m.canonical()).classify(np.array(point), np.zeros(0))


@pytest.mark.parametrize(
    ("name", "f", "point", "kind"),
    [
        # grad f = (1, 1): gamma = eta = 1 >= 0, the global minimum
        ("strong", lambda z: z[0] + z[1], [0.0, 0.0], "S"),
        # grad f = (-1, 0): gamma = -1, eta = 0; M (product zero), not S
        ("mordukhovich", lambda z: -z[0] + z[1] ** 2, [0.0, 0.0], "M"),
        # grad f = (-2, -2): gamma = eta = -2, product > 0: C only
        ("clarke", lambda z: (z[0] - 1) ** 2 + (z[1] - 1) ** 2, [0.0, 0.0], "C"),
        # grad f = (-1, 1): gamma = -1, eta = 1, product < 0: weak only
        ("weak", lambda z: -z[0] + z[1], [0.0, 0.0], "weak"),
        # not biactive: z = (0, 2) with grad f = (1, 0) is stationary (gamma = 1)
        ("nondegenerate", lambda z: z[0] + (z[1] - 2) ** 2, [0.0, 2.0], "S"),
        # z = (0, 1) with grad f = (0, -2): H > 0 can still decrease f: not stationary
        ("not_stationary", lambda z: (z[1] - 2) ** 2, [0.0, 1.0], "none"),
    ],
)
def test_known_stationarity(name, f, point, kind):
    assert _classify(f, point).kind == kind, name


def test_bilevel_certificate_reports_strong_stationarity():
    from examples.bard1988_ex1 import build

    prob, _, _ = build()
    res = bl.solve(prob, "scholtes")
    assert res.certificate.stationarity in {"S", "M", "C", "weak", "none", "undecided"}
    assert res.certificate.stationarity == "S"
