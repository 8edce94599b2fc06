"""Reduction: lift every complementarity side that is not a single variable to a slack.

The same problem with every complementarity side that is not a single variable
(plus a constant) replaced by a slack ``s`` and the row ``side - s = 0``.

Solvers then keep ``s >= 0`` as a bound, which interior-point iterates never violate;
penalty products ``s * H`` stay nonnegative, so the penalised objective is bounded
below along the way (with general rows ``G(z)``, iterates with ``G < 0`` can make
``G H`` arbitrarily negative and the solver wanders off). A slack and its row take the stage of
their side's pair.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..mpcc import INF, CanonicalMPCC
from ..symbols import single_variable_terms
from .base import InverseData, PrefixReduction


def simple_entries(sides: ca.SX, z: ca.SX) -> np.ndarray:
    """Per entry: is it ``a z_j + c`` with constants a != 0 and c?"""
    var, coef, _, rest = single_variable_terms(sides, z)
    return np.array([var[i] >= 0 and coef[i] != 0.0 and rest[i].is_constant()
                     for i in range(var.size)], dtype=bool)


def add_side_slacks(cm: CanonicalMPCC) -> CanonicalMPCC:
    """`cm` with side slacks (itself when every side is simple already)."""
    sides = ca.vertcat(cm.G, cm.H)
    n = int(sides.numel())
    simple = simple_entries(sides, cm.z)
    lift = [i for i in range(n) if not simple[i]]
    if not lift:
        return cm
    s = ca.SX.sym("side", len(lift))
    new_sides = ca.SX(sides)
    for k, i in enumerate(lift):
        new_sides[i] = s[k]
    nc = cm.n_comp
    side_stages = cm.stages.pairs[np.asarray(lift, dtype=int) % nc]
    return CanonicalMPCC(
        source=cm.source,
        z=ca.vertcat(cm.z, s),
        p=cm.p,
        f=cm.f,
        g=ca.vertcat(cm.g, sides[lift] - s),
        lbg=np.concatenate([cm.lbg, np.zeros(len(lift))]),
        ubg=np.concatenate([cm.ubg, np.zeros(len(lift))]),
        lbz=np.concatenate([cm.lbz, np.full(len(lift), -INF)]),
        ubz=np.concatenate([cm.ubz, np.full(len(lift), INF)]),
        G=new_sides[:nc],
        H=new_sides[nc:],
        n_lifted=cm.n_lifted + len(lift),
        parent=cm,
        side_values=ca.Function("side_values", [cm.z, cm.p], [sides[lift]]),
        kernels=tuple(cm.kernels),
        stages=cm.stages.extend(side_stages, side_stages),
        row_names=_slack_row_names(cm, lift),
        pair_names=cm.pair_names,
    )


def _slack_row_names(cm: CanonicalMPCC, lift: list[int]) -> tuple[str, ...]:
    """The source's row names, then one per slack row ("slack of <pair> G" or "... H")."""
    if not cm.row_names and not cm.pair_names:
        return ()
    nc = cm.n_comp
    pairs = cm.pair_names or tuple(f"pair[{i}]" for i in range(nc))
    side = ["G" if i < nc else "H" for i in lift]
    return tuple(cm.row_names) + tuple(f"slack of {pairs[i % nc]} {s}"
                                       for i, s in zip(lift, side, strict=True))


class SideSlacks(PrefixReduction):
    """CanonicalMPCC -> CanonicalMPCC with slacks ``s`` and rows ``side - s = 0``; `lift` sets
    each slack to its side's value."""

    name = "side_slacks"

    def apply(self, cm: CanonicalMPCC) -> tuple[CanonicalMPCC, InverseData]:
        out = add_side_slacks(cm)
        return out, InverseData(int(cm.z.numel()), int(cm.g.numel()), cm, out)

    def lift(self, z: np.ndarray, p: np.ndarray | None, inverse: InverseData) -> np.ndarray:
        out = inverse.target
        z = np.asarray(z, dtype=float).ravel()
        if out is inverse.source:
            return z
        pv = out.source.p0 if p is None else np.asarray(p, dtype=float)
        return np.concatenate([z, np.array(out.side_values(z, pv)).ravel()])
