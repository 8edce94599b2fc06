"""Named lower-level models."""

from __future__ import annotations

import subprocess
import sys

import casadi as ca
import pytest

import bilevel as bl
from bilevel import registry


def _toy(scale: float = 1.0) -> bl.ConvexLowerLevel:
    y, p = ca.SX.sym("y"), ca.SX.sym("p")
    return bl.ConvexLowerLevel(y, p, scale * (y - p) ** 2, name="toy")


def test_register_create_and_conflicts():
    registry.register("toy_model_for_tests", _toy, overwrite=True)
    assert "toy_model_for_tests" in registry.available()
    ll = registry.create("toy_model_for_tests", scale=2.0)
    assert isinstance(ll, bl.ConvexLowerLevel) and ll.n_y == 1
    registry.register("toy_model_for_tests", _toy)  # same factory again: fine
    with pytest.raises(bl.DeclarationError, match="registered already"):
        registry.register("toy_model_for_tests", lambda: _toy())
    with pytest.raises(bl.DeclarationError, match="unknown lower-level model 'no_such'"):
        registry.get("no_such")


def test_orca_model_available_without_importing_crowdnav():
    code = (
        "import sys, bilevel\n"
        "ll = bilevel.registry.create('orca', n_neighbours=2, n_segments=1)\n"
        "print(ll.n_y, ll.n_g, 'crowdnav.sim' in sys.modules)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    ).stdout.split()
    assert out == ["3", "5", "False"]  # 2 agent rows + 1 segment row + speed + slack
