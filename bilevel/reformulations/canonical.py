"""Reduction: any MPCC -> canonical MPCC with standard pairs only, 0 <= G' _|_ H' >= 0.

Per pair kind (`bilevel.mpcc.PairKind`): standard pairs shift H by its lower bound (a finite
upper bound becomes a row); upper-only pairs flip H; H-free pairs become G = 0; box pairs with
a proper box lift G = a - b into two new variables (a >= 0 against H - l, b >= 0 against u - H).
Variables and rows are appended after the source's, so the inverse is a truncation; each
appended variable and row, and each rewritten pair, takes the stage of the pair it comes from.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..mpcc import INF, MPCC, CanonicalMPCC, PairKind
from .base import InverseData, PrefixReduction


class Canonicalize(PrefixReduction):
    """MPCC -> CanonicalMPCC; `lift` sets the lifted box variables from G's sign at w."""

    name = "canonicalize"

    def apply(self, m: MPCC) -> tuple[CanonicalMPCC, InverseData]:
        cm = canonicalize(m)
        return cm, InverseData(m.n_w, m.n_g, m, cm)

    def lift(self, w: np.ndarray, p: np.ndarray | None, inverse: InverseData) -> np.ndarray:
        return inverse.target.lift_w(w, p)


def canonicalize(m: MPCC) -> CanonicalMPCC:
    """The canonical form of `m` (see `Canonicalize`)."""
    G_list, H_list, g_extra, lbg_extra, ubg_extra = [], [], [], [], []
    pair_names, row_names = [], list(m.row_names)
    lbw, ubw = m.lbw.copy(), m.ubw.copy()
    box_lift = [
        i
        for i, k in enumerate(m.kinds)
        if k is PairKind.BOX
        and np.isfinite(m.lbH[i])
        and np.isfinite(m.ubH[i])
        and m.lbH[i] < m.ubH[i]
    ]
    a = ca.SX.sym("lift_pos", len(box_lift))
    b = ca.SX.sym("lift_neg", len(box_lift))
    lift_index = {i: k for k, i in enumerate(box_lift)}
    pair_stages = m.stages.pairs
    row_stages, new_pair_stages = [], []  # of the appended rows and the canonical pairs
    for i, kind in enumerate(m.kinds):
        n_rows, n_pairs = len(g_extra), len(G_list)
        Gi, Hi, l, u = m.G[i], m.H[i], m.lbH[i], m.ubH[i]
        name = m.pair_names[i]
        n_rows, n_pairs = len(g_extra), len(G_list)
        if kind is PairKind.STANDARD:
            G_list.append(Gi)
            H_list.append(Hi - l)
            if np.isfinite(u):
                g_extra.append(Hi)
                lbg_extra.append(-INF)
                ubg_extra.append(u)
        elif kind is PairKind.UPPER_ONLY:
            G_list.append(Gi)
            H_list.append(u - Hi)
        elif kind is PairKind.H_FREE:
            g_extra.append(Gi)
            lbg_extra.append(0.0)
            ubg_extra.append(0.0)
        else:  # BOX
            lo_fin, up_fin = np.isfinite(l), np.isfinite(u)
            if lo_fin and up_fin and l == u:
                g_extra.append(Hi)
                lbg_extra.append(l)
                ubg_extra.append(l)
            elif lo_fin and up_fin:
                k = lift_index[i]
                g_extra.append(Gi - a[k] + b[k])
                lbg_extra.append(0.0)
                ubg_extra.append(0.0)
                G_list += [a[k], b[k]]
                H_list += [Hi - l, u - Hi]
            elif lo_fin:
                G_list.append(Gi)
                H_list.append(Hi - l)
            elif up_fin:
                G_list.append(-Gi)
                H_list.append(u - Hi)
            else:
                g_extra.append(Gi)
                lbg_extra.append(0.0)
                ubg_extra.append(0.0)
        row_stages += [pair_stages[i]] * (len(g_extra) - n_rows)
        new_pair_stages += [pair_stages[i]] * (len(G_list) - n_pairs)
        new_pairs = len(G_list) - n_pairs
        pair_names += [name] if new_pairs == 1 else [f"{name} (lower)", f"{name} (upper)"][
            :new_pairs]
        row_names += [f"{name} (canonical form)"] * (len(g_extra) - n_rows)
    z = ca.vertcat(m.w, a, b)
    n_l = 2 * len(box_lift)
    lbz = np.concatenate([lbw, np.zeros(n_l)])
    ubz = np.concatenate([ubw, np.full(n_l, INF)])
    g = ca.vertcat(m.g, *g_extra) if g_extra else m.g
    return CanonicalMPCC(
        source=m,
        z=z,
        p=m.p,
        f=m.f,
        g=g,
        lbg=np.concatenate([m.lbg, lbg_extra]),
        ubg=np.concatenate([m.ubg, ubg_extra]),
        lbz=lbz,
        ubz=ubz,
        G=ca.vertcat(*G_list) if G_list else ca.SX(0, 1),
        H=ca.vertcat(*H_list) if H_list else ca.SX(0, 1),
        n_lifted=n_l,
        kernels=tuple(m.kernels),
        stages=m.stages.extend(np.tile(pair_stages[np.asarray(box_lift, dtype=int)], 2),
                               row_stages, new_pair_stages),
        row_names=tuple(row_names),
        pair_names=tuple(pair_names),
    )


