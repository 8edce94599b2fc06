"""LP-based bound tightening of complementarity sides: the big-M values of the `big_m` and
`global` strategies.

For the MIP data of one parameter value (`MIPData`) and each pair 0 <= G_i _|_ H_i >= 0, two
LPs over the relaxation (rows, variable bounds, G >= 0, H >= 0; complementarity dropped):
    G_max = max G_i  s.t. H_i = 0,        H_max = max H_i  s.t. G_i = 0.
Conditioning on the other side is valid because G_i > 0 forces H_i = 0 on every feasible point
(and vice versa), so G_i <= G_max and H_i <= H_max hold on the whole MPCC feasible set. An
infeasible LP (H_i can never be 0) or a zero maximum fixes the pair (that side is 0 on every
feasible point); fixed sides become equalities and tighten the next round. An unbounded LP leaves
the side without a bound (inf): the multipliers of a lower level usually stay unbounded on the
relaxation, and no cheap test can do better in general (checking a big-M for the multipliers is
as hard as the bilevel problem itself: Kleinert, Labbe, Plein, Schmidt 2020, "There's no free
lunch"), hence SOS1 for such pairs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .mip_backends import HighsLP, MIPModel

ZERO_TOL = 1e-9  # a side whose LP maximum is at most this is 0 on every feasible point


@dataclass
class PairBound:
    """What bound tightening found for one pair and how the pair entered the MIP.

    G_max / H_max: the LP bounds above (inf: none found; 0 for a fixed side); fixed: "G" or "H"
    when that side is 0 on every feasible point, else ""; form: "big_m", "sos1" or "fixed";
    M_G / M_H: the big-M values used (bound * (1 + margin) + margin; inf unless form is big_m).
    """

    name: str
    G_max: float
    H_max: float
    fixed: str = ""
    form: str = ""
    M_G: float = np.inf
    M_H: float = np.inf

    @property
    def bounded(self) -> bool:
        return bool(np.isfinite(self.G_max) and np.isfinite(self.H_max))


@dataclass
class Tightening:
    """Bounds per pair; `feasible` is False when the relaxation itself has no point (then the
    MPCC has none either); `lps` counts the LPs solved; `complete` is False when a deadline
    stopped the tightening (the pairs not reached keep inf)."""

    pairs: list[PairBound]
    feasible: bool
    lps: int
    time_s: float
    complete: bool = True


def relaxation(data, fixed: list[str] | None = None) -> MIPModel:
    """The LP relaxation of the MIP data: columns z; rows A z (shifted by a), then JG z >= -g0
    and JH z >= -h0 per pair (an equality for a fixed side)."""
    n_c = data.n_comp
    fixed = fixed or [""] * n_c
    A = sp.vstack([data.A, data.JG, data.JH], format="csr")
    g_lo, h_lo = -data.g0, -data.h0
    g_hi = np.where(np.array([f == "G" for f in fixed], dtype=bool), g_lo, np.inf)
    h_hi = np.where(np.array([f == "H" for f in fixed], dtype=bool), h_lo, np.inf)
    return MIPModel(
        c=np.zeros(data.n_z), A=A,
        row_lb=np.concatenate([data.lbg - data.a, g_lo, h_lo]),
        row_ub=np.concatenate([data.ubg - data.a, g_hi, h_hi]),
        lb=data.lbz, ub=data.ubz, integer=np.zeros(data.n_z, dtype=bool))


def tighten_pair_bounds(data, names: tuple[str, ...] | list[str], rounds: int = 3, *,
                        seed: int = 0, threads: int = 1,
                        deadline: float | None = None) -> Tightening:
    """The bounds above for every pair of `data` (a `MIPData`), `rounds` rounds at most, until
    `deadline` (a `time.perf_counter()` value) if given."""
    t0 = time.perf_counter()
    n_c, n_g = data.n_comp, int(data.A.shape[0])
    fixed = [""] * n_c
    G_max, H_max = np.full(n_c, np.inf), np.full(n_c, np.inf)
    lp = HighsLP(relaxation(data), seed=seed, threads=threads)
    lps = 1
    if lp.run().status not in ("optimal", "unbounded"):
        return Tightening([PairBound(n, np.inf, np.inf) for n in names], False, lps,
                          time.perf_counter() - t0)
    row_G, row_H = n_g, n_g + n_c  # first rows of the G and H blocks
    rows = {"G": (data.JG, data.g0, row_G), "H": (data.JH, data.h0, row_H)}

    def side_max(side: str, i: int) -> float:
        """max of side i with the other side fixed at 0; -1 when that is infeasible."""
        nonlocal lps
        other = "H" if side == "G" else "G"
        J, off, _ = rows[side]
        _, ooff, ofirst = rows[other]
        lp.set_row_bounds(ofirst + i, -ooff[i], -ooff[i])
        lp.set_cost(-np.asarray(J[i].todense()).ravel())
        out = lp.run()
        lps += 1
        if out.status == "infeasible_or_unbounded":  # presolve could not tell: ask for a point
            lp.set_cost(np.zeros(data.n_z))
            out2 = lp.run()
            lps += 1
            out.status = "unbounded" if out2.status == "optimal" else "infeasible"
        lp.set_row_bounds(ofirst + i, -ooff[i], np.inf)  # pair i is not fixed (see below)
        if out.status == "optimal":
            return max(0.0, -(out.objective) + off[i])
        if out.status == "infeasible":
            return -1.0
        return np.inf

    complete = True
    for _ in range(int(rounds)):
        changed = False
        for i in range(n_c):
            if fixed[i]:
                continue
            if deadline is not None and time.perf_counter() > deadline:
                complete = False
                break
            for side in ("G", "H"):
                value = side_max(side, i)
                if value <= ZERO_TOL:  # 0 at most, or (-1) the other side can never be 0
                    fixed[i], changed = side, True
                    _, off, first = rows[side]
                    lp.set_row_bounds(first + i, -off[i], -off[i])
                    break
                (G_max if side == "G" else H_max)[i] = value
        if not changed or not complete:
            break
    pairs = []
    for i, name in enumerate(names):
        if fixed[i] == "G":
            pairs.append(PairBound(name, 0.0, float(H_max[i]), "G", "fixed"))
        elif fixed[i] == "H":
            pairs.append(PairBound(name, float(G_max[i]), 0.0, "H", "fixed"))
        else:
            pairs.append(PairBound(name, float(G_max[i]), float(H_max[i])))
    return Tightening(pairs, True, lps, time.perf_counter() - t0, complete)
