"""The MPCC on one branch of its pairs, with multiplier-guided re-branching.

On a branch every pair has one side fixed at 0, so the problem is a smooth NLP and each of its
solutions satisfies complementarity exactly. The sides must be single variables of the NLP
(``coef * x_j + c``; the `SideSlacks` reduction makes them so): a side is fixed through the
bounds of its variable, never by extra rows, so one built nlpsol serves every branch.

Re-branching: at a solution, a pair that is biactive (both sides 0) whose fixed side's bound
multiplier says that side wants to grow is moved to the other branch, and the NLP is solved again
from there; kept while the objective drops (a step towards B-stationarity).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .backends import solver_stats
from .errors import DeclarationError
from .mpcc import CanonicalMPCC
from .reformulations.base import RelaxedNLP, relaxed_nlp, split_sign_conditions
from .symbols import single_variable_terms


@dataclass
class ActiveSetOptions:
    """rounds: re-branching rounds after the first branch solve (0: one solve);
    retry_near_biactive: when the first branch fails, try once more with the pairs that are
    nearly biactive at the start (max(|G|, |H|) <= near_tol) on the other side; biactive_tol:
    |side| below this counts as 0; flip_tol: a fixed side's multiplier above flip_tol * max(1,
    max |lam_x|) moves its pair to the other branch."""

    rounds: int = 3
    retry_near_biactive: bool = True
    biactive_tol: float = 1e-7
    flip_tol: float = 1e-6
    near_tol: float = 1e-3

    def __post_init__(self) -> None:
        if int(self.rounds) < 0:
            raise DeclarationError(f"invalid option rounds = {self.rounds!r} (>= 0)")
        for name in ("biactive_tol", "flip_tol", "near_tol"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise DeclarationError(f"invalid option {name} = {v!r} (> 0)")


@dataclass
class ActiveSetResult:
    """The best accepted branch solution (``success``), or the last failure's status."""

    x: np.ndarray | None
    lam_x: np.ndarray | None
    lam_g: np.ndarray | None
    success: bool
    objective: float
    iterations: int
    status: str
    g_fixed: np.ndarray | None
    solves: int


def sides_are_variables(cm: CanonicalMPCC) -> bool:
    """Is every side of every pair ``coef * z_j + c`` (constants, coef != 0)?"""
    return _side_terms(cm) is not None


def _side_terms(cm: CanonicalMPCC):
    sides = ca.vertcat(cm.G, cm.H)
    var, coef, _, rest = single_variable_terms(sides, cm.z)
    if not all(var[i] >= 0 and coef[i] != 0.0 and rest[i].is_constant()
               for i in range(var.size)):
        return None
    const = np.array([float(rest[i]) for i in range(var.size)])
    return var, coef, const


def branch_nlp(cm: CanonicalMPCC) -> RelaxedNLP:
    """The unrelaxed NLP of `cm` (objective f, rows g, sign conditions as bounds), with a
    dummy last parameter so that it is called like a strategy's NLP."""
    signs = split_sign_conditions(cm)
    if signs.rows.numel():
        raise DeclarationError(
            f"{cm.source.name}: branch NLP needs every side to be a single variable "
            "(apply the SideSlacks reduction first)")
    n = 0
    return relaxed_nlp(cm, signs, ca.SX.sym("unused"), objective=cm.f, comp_rows=ca.SX(0, 1),
                       comp_lb=np.zeros(n), comp_ub=np.zeros(n))


class ActiveSetSolver:
    """Branch solves of `cm` on a built NLP whose first entries are cm's z.

    Args:
        cm: the canonical MPCC (sides single variables of z).
        nlp: its NLP (a strategy's `RelaxedNLP`, or `branch_nlp(cm)`); on a branch its
            feasible set and objective must be the MPCC's (true for every relaxation of
            G_i H_i once one side is 0).
        solver: the nlpsol of `nlp` (None: branch bookkeeping only, `solve` refuses).
        sigma: the last parameter passed to the NLP.
    """

    def __init__(self, cm: CanonicalMPCC, nlp: RelaxedNLP, solver: ca.Function | None,
                 sigma: float = 0.0) -> None:
        terms = _side_terms(cm)
        if terms is None:
            raise DeclarationError(
                f"{cm.source.name}: the active-set solve needs every side to be a single "
                "variable (apply the SideSlacks reduction first)")
        var, coef, const = terms
        n = cm.n_comp
        self.cm, self.nlp, self.solver, self.sigma = cm, nlp, solver, float(sigma)
        self.gi, self.hi = var[:n], var[n:]
        self.g_coef, self.h_coef = coef[:n], coef[n:]
        self.g_const, self.h_const = const[:n], const[n:]

    def sides(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G, H) at an NLP point."""
        return (self.g_coef * x[self.gi] + self.g_const, self.h_coef * x[self.hi] + self.h_const)

    def initial_branch(self, x: np.ndarray) -> np.ndarray:
        """G fixed where G <= H at x (the smaller side), else H."""
        G, H = self.sides(x)
        return G <= H

    def bounds(self, g_fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lbx, ubx = self.nlp.lbx.copy(), self.nlp.ubx.copy()
        gi, hi = self.gi[g_fixed], self.hi[~g_fixed]
        gv = -self.g_const[g_fixed] / self.g_coef[g_fixed]
        hv = -self.h_const[~g_fixed] / self.h_coef[~g_fixed]
        lbx[gi] = ubx[gi] = gv
        lbx[hi] = ubx[hi] = hv
        return lbx, ubx

    def rebranch(self, x: np.ndarray, lam_x: np.ndarray, g_fixed: np.ndarray,
                 options: ActiveSetOptions | None = None) -> np.ndarray | None:
        """The next branch at a branch solution (x, bound multipliers lam_x in CasADi's sign
        convention), or None: every biactive pair whose fixed side's multiplier says that side
        wants to grow (above flip_tol * max(1, max |lam_x|)) moves to the other side."""
        opts = options or ActiveSetOptions()
        G, H = self.sides(x)
        tol = opts.biactive_tol
        biactive = (np.abs(G) <= tol) & (np.abs(H) <= tol)
        fixed_mult = np.where(g_fixed, np.sign(self.g_coef) * lam_x[self.gi],
                              np.sign(self.h_coef) * lam_x[self.hi])
        scale = max(1.0, float(np.max(np.abs(lam_x)))) if lam_x.size else 1.0
        flip = biactive & (fixed_mult > opts.flip_tol * scale)
        return np.where(flip, ~g_fixed, g_fixed) if flip.any() else None

    def solve(self, p: np.ndarray, x0: np.ndarray,
              accept: Callable[[np.ndarray], tuple[bool, float]],
              options: ActiveSetOptions | None = None, *, deadline: float | None = None,
              g_fixed: np.ndarray | None = None) -> ActiveSetResult:
        """Branch of x0 (or `g_fixed`), then re-branching rounds (see the module docstring).

        `accept(x) -> (ok, objective)` judges a branch solution (feasibility, residual); an
        unaccepted or not better solution ends the rounds. No round after the first starts
        past `deadline` (a `time.perf_counter()` value).
        """
        if self.solver is None:
            raise DeclarationError(f"{self.cm.source.name}: this ActiveSetSolver has no nlpsol")
        opts = options or ActiveSetOptions()
        nlp = self.nlp
        x = np.asarray(x0, dtype=float).ravel()
        g_fixed = self.initial_branch(x) if g_fixed is None else np.asarray(g_fixed, bool)
        best: ActiveSetResult | None = None
        iters, solves, status = 0, 0, "not_solved"
        retried = not opts.retry_near_biactive
        r = 0
        while r <= int(opts.rounds):
            if r and deadline is not None and time.perf_counter() > deadline:
                break
            lbx, ubx = self.bounds(g_fixed)
            sol = self.solver(x0=np.clip(x, lbx, ubx), p=np.append(p, self.sigma), lbx=lbx,
                              ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
            ok_nlp, it, status = solver_stats(self.solver)
            iters += it
            solves += 1
            x_new = np.array(sol["x"]).ravel()
            if not (ok_nlp and np.all(np.isfinite(x_new))):
                if best is None and not retried and opts.rounds > 0:
                    retried = True
                    G, H = self.sides(x)
                    near = np.maximum(np.abs(G), np.abs(H)) <= opts.near_tol
                    if near.any():
                        g_fixed = np.where(near, ~g_fixed, g_fixed)
                        continue
                break
            ok, f = accept(x_new)
            if not ok or (best is not None and f >= best.objective - 1e-9 * max(1.0, abs(f))):
                break
            lam_x = np.array(sol["lam_x"]).ravel()
            best = ActiveSetResult(x_new, lam_x, np.array(sol["lam_g"]).ravel(), True, f, 0,
                                   status, g_fixed.copy(), 0)
            x = x_new
            flipped = self.rebranch(x, lam_x, g_fixed, opts)
            if flipped is None:
                break
            g_fixed = flipped
            r += 1
        if best is None:
            return ActiveSetResult(None, None, None, False, np.inf, iters, status, None, solves)
        best.iterations, best.solves = iters, solves
        return best
