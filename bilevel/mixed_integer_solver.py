"""Solve an MPCC to global optimality with a mixed-integer strategy; build once, solve many.

`MixedIntegerSolver(mpcc, "global" | "big_m" | "sos1")` applies the chain Canonicalize ->
`MixedInteger` (the class check, `bilevel.reformulations.mixed_integer`) once. Each
`solve(p, w0, warm=...)` then, at the parameters p:
1. evaluates the MIP data and tightens the pair bounds by LPs (`bilevel.bound_tightening`);
2. turns every pair into big-M rows with a binary, an SOS1 set of two slacks, or (fixed pairs)
   one equality, as the strategy says; `big_m` without a bound raises `BigMError` naming the pair;
3. polishes a warm start (w0 or a previous result, e.g. a local strategy's) to an exact point
   of its branch and hands it to the solver as the first incumbent;
4. solves with HiGHS (LPs, QPs, MILPs) or SCIP (anything with SOS1 or a quadratic objective);
5. polishes the incumbent on its branch (the LP/QP with each pair's smaller side fixed at 0:
   exact complementarity) and maps it back; the result's `optimality` is the certificate.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp

from .bound_tightening import PairBound, Tightening, relaxation, tighten_pair_bounds
from .errors import BigMError, DeclarationError, OptionError, UnknownStrategyError
from .mip_backends import HighsLP, MIPModel, solve_mip
from .mpcc import MPCC, CanonicalMPCC
from .mpcc_solver import MPCCResult
from .reformulations import GLOBAL_STRATEGIES, MixedIntegerProgram, make_strategy
from .reformulations.base import Chain, Solution
from .reformulations.canonical import Canonicalize
from .reformulations.mixed_integer import MIPData
from .symbols import finite_vector
from .verify import OptimalityCertificate

PROVEN_GAP_TOL = 1e-9  # gap above the requested mip_gap still counted as closed (rounding)


class MixedIntegerSolver:
    """Build once (class check, MIP template), solve many times with new parameters.

    Args:
        mpcc: the problem; rows, complementarity sides affine and objective convex quadratic in
            the variables (any dependence on the parameters).
        strategy: one of `GLOBAL_STRATEGIES` ("global", "big_m", "sos1").
        strategy_options: dict or `MixedIntegerOptions`.
        feas_tol: a result counts as solved when its constraint violation is within it (as
            `MPCCSolver`).
        residual_tol: likewise for the natural complementarity residual (default: feas_tol).
    """

    def __init__(self, mpcc: MPCC, strategy: str = "global", strategy_options: Any = None, *,
                 feas_tol: float = 1e-6, residual_tol: float | None = None) -> None:
        t0 = time.perf_counter()
        if strategy not in GLOBAL_STRATEGIES:
            raise UnknownStrategyError(
                f"{mpcc.name}: {strategy!r} is not a mixed-integer strategy; available: "
                f"{list(GLOBAL_STRATEGIES)}")
        for label, tol in (("feas_tol", feas_tol), ("residual_tol", residual_tol)):
            if tol is not None and not (isinstance(tol, (int, float)) and 0 < tol < np.inf):
                raise DeclarationError(f"{mpcc.name}: {label} must be a finite number > 0, "
                                       f"got {tol!r}")
        self.mpcc = mpcc
        self.strategy = make_strategy(strategy, strategy_options)
        self.options = self.strategy.options
        self.feas_tol = float(feas_tol)
        self.residual_tol = self.feas_tol if residual_tol is None else float(residual_tol)
        canon = Canonicalize()
        self.chain = Chain([canon, self.strategy])
        self.program: MixedIntegerProgram
        self.program, inverses = self.chain.apply(mpcc)
        self.canonical: CanonicalMPCC = inverses[-1].source
        self._mpcc_chain = Chain([canon], inverses[:1])
        self.build_time_s = time.perf_counter() - t0

    # --- formulation ---------------------------------------------------------------------
    def _forms(self, tight: Tightening, data: MIPData, p: np.ndarray) -> list[PairBound]:
        """How each pair enters the MIP (sets `form`, `M_G`, `M_H`), or BigMError."""
        margin = self.options.bound_margin
        formulation = self.program.formulation
        for i, pb in enumerate(tight.pairs):
            if pb.fixed:
                pb.form = "fixed"
            elif formulation == "sos1" or (formulation == "auto" and not pb.bounded):
                pb.form = "sos1"
            elif pb.bounded:
                pb.form = "big_m"
                pb.M_G = pb.G_max * (1 + margin) + margin
                pb.M_H = pb.H_max * (1 + margin) + margin
            else:
                cm = self.canonical
                side, expr = ("G", cm.G[i]) if not np.isfinite(pb.G_max) else ("H", cm.H[i])
                at = f" at parameters p = {np.round(p, 6).tolist()}" if p.size else ""
                why = (f"is unbounded on the LP relaxation{at}" if tight.complete else
                       "was not reached before the time limit stopped the bound tightening")
                raise BigMError(
                    f"{self.mpcc.name}: no big-M bound for complementarity pair '{pb.name}': its "
                    f"side {side} = {expr} {why}; declare a bound "
                    "on it (a variable bound or an upper-level constraint, e.g. on that "
                    "multiplier) or use strategy 'sos1' or 'global' (SOS1, no bound needed)")
        return tight.pairs

    def _backend(self, pairs: list[PairBound], data: MIPData) -> str:
        choice = self.options.backend
        sos = any(pb.form == "sos1" for pb in pairs)
        mixed_integer = any(pb.form in ("big_m", "sos1") for pb in pairs)
        needs_scip = sos or (data.quadratic and mixed_integer)
        if choice == "highs" and needs_scip:
            why = "SOS1 constraints" if sos else "a mixed-integer QP"
            raise OptionError(f"{self.mpcc.name}: backend 'highs' cannot solve {why}; use "
                              "backend 'scip' or 'auto'")
        if choice == "auto":
            return "scip" if needs_scip else "highs"
        return choice

    def _model(self, data: MIPData, pairs: list[PairBound]) -> tuple[MIPModel, dict]:
        """The MIP: columns [z; one binary per big-M pair; two slacks per SOS1 pair]."""
        n_z, n_g, n_c = data.n_z, int(data.A.shape[0]), data.n_comp
        base = relaxation(data, [pb.fixed for pb in pairs])
        big = np.array([i for i, pb in enumerate(pairs) if pb.form == "big_m"], dtype=int)
        sos = np.array([i for i, pb in enumerate(pairs) if pb.form == "sos1"], dtype=int)
        n_b, k_s = len(big), len(sos)
        n = n_z + n_b + 2 * k_s
        M_G = np.array([pairs[i].M_G for i in big])
        M_H = np.array([pairs[i].M_H for i in big])
        eye_b, eye_s = sp.identity(n_b, format="csr"), sp.identity(k_s, format="csr")
        slack_G = sp.kron(eye_s, sp.csr_matrix([[1.0, 0.0]]), format="csr")  # columns s_G
        slack_H = sp.kron(eye_s, sp.csr_matrix([[0.0, 1.0]]), format="csr")  # columns s_H
        zero = lambda r, c: sp.csr_matrix((r, c))
        blocks = [
            [base.A, zero(n_g + 2 * n_c, n_b), zero(n_g + 2 * n_c, 2 * k_s)],
            # big-M: G_i - M_G u_i <= -g0_i,  H_i + M_H u_i <= M_H - h0_i
            [data.JG[big], -sp.diags(M_G) @ eye_b, zero(n_b, 2 * k_s)],
            [data.JH[big], sp.diags(M_H) @ eye_b, zero(n_b, 2 * k_s)],
            # SOS1: G_i - s_G = -g0_i,  H_i - s_H = -h0_i
            [data.JG[sos], zero(k_s, n_b), -slack_G],
            [data.JH[sos], zero(k_s, n_b), -slack_H],
        ]
        g0, h0 = data.g0, data.h0
        lo = [base.row_lb, np.full(2 * n_b, -np.inf), -g0[sos], -h0[sos]]
        hi = [base.row_ub, -g0[big], M_H - h0[big], -g0[sos], -h0[sos]]
        n_s = 2 * k_s
        margin = self.options.bound_margin  # the slacks' caps get the big-M margin as well
        s_ub = np.ravel([[pairs[i].G_max, pairs[i].H_max] for i in sos]) * (1 + margin) + margin \
            if k_s else np.zeros(0)
        Q = None
        if data.quadratic:
            Q = np.zeros((n, n))
            Q[:n_z, :n_z] = data.Q
        names = list(self.program.variable_names)
        names += [f"u[{pairs[i].name}]" for i in big]
        names += [f"s{side}[{pairs[i].name}]" for i in sos for side in ("G", "H")]
        model = MIPModel(
            c=np.concatenate([data.c, np.zeros(n_b + n_s)]),
            A=sp.bmat(blocks, format="csr"),
            row_lb=np.concatenate(lo),
            row_ub=np.concatenate(hi),
            lb=np.concatenate([data.lbz, np.zeros(n_b + n_s)]),
            ub=np.concatenate([data.ubz, np.ones(n_b), s_ub]),
            integer=np.concatenate([np.zeros(n_z, bool), np.ones(n_b, bool), np.zeros(n_s, bool)]),
            c0=data.c0, Q=Q,
            sos1=[(n_z + n_b + 2 * k, n_z + n_b + 2 * k + 1) for k in range(k_s)],
            names=names,
        )
        return model, {"big": big.tolist(), "sos": sos.tolist()}

    # --- branch polish -------------------------------------------------------------------
    def _branch(self, data: MIPData, z: np.ndarray, pairs: list[PairBound]
                ) -> tuple[np.ndarray, float] | None:
        """The LP/QP optimum on the branch of z (per pair the smaller side fixed at 0), or None
        when that branch is infeasible."""
        G, H = data.sides(z)
        fixed = [pb.fixed or ("G" if G[i] <= H[i] else "H") for i, pb in enumerate(pairs)]
        model = relaxation(data, fixed)
        model.c, model.c0 = data.c.copy(), data.c0
        model.Q = data.Q if data.quadratic else None
        opts = self.options
        out = HighsLP(model, seed=opts.seed, threads=opts.threads).run()
        if out.status != "optimal" or out.x is None:
            return None
        return out.x, out.objective

    def _start(self, data: MIPData, w: np.ndarray, p: np.ndarray, pairs: list[PairBound],
               layout: dict, n: int) -> tuple[np.ndarray, float] | None:
        """A MIP start from an MPCC point: its branch polished, binaries and slacks set."""
        z = self._mpcc_chain.lift(np.asarray(w, dtype=float), p)
        z = np.clip(z, data.lbz, data.ubz)
        branch = self._branch(data, z, pairs)
        if branch is None:
            return None
        zs, obj = branch
        G, H = data.sides(zs)
        x = np.zeros(n)
        x[: data.n_z] = zs
        for k, i in enumerate(layout["big"]):
            x[data.n_z + k] = 1.0 if H[i] <= G[i] else 0.0
        off = data.n_z + len(layout["big"])
        for k, i in enumerate(layout["sos"]):
            x[off + 2 * k], x[off + 2 * k + 1] = max(G[i], 0.0), max(H[i], 0.0)
            if x[off + 2 * k] <= x[off + 2 * k + 1]:
                x[off + 2 * k] = 0.0
            else:
                x[off + 2 * k + 1] = 0.0
        return x, obj

    # --- solve ---------------------------------------------------------------------------
    def solve(self, p: np.ndarray | None = None, w0: np.ndarray | None = None, *,
              warm: MPCCResult | None = None, time_limit: float | None = None,
              deadline: float | None = None, **unsupported: Any) -> MPCCResult:
        """Solve at parameters p (default p0). `warm` (any strategy's result) or `w0` is
        polished on its branch and given as the first incumbent; `time_limit` (seconds) or
        `deadline` (a `time.perf_counter()` value) bounds the whole solve: on a limit the
        incumbent comes back with its gap, flagged not proven."""
        t_start = time.perf_counter()
        m = self.mpcc
        if unsupported:
            raise OptionError(
                f"{m.name}: option(s) {sorted(unsupported)} do not apply to the mixed-integer "
                f"strategy {self.strategy.name!r} (it takes p, w0, warm, time_limit, deadline)")
        p = m.p0 if p is None else finite_vector(p, m.n_p, f"{m.name}: parameter values p")
        w0 = None if w0 is None else finite_vector(w0, m.n_w, f"{m.name}: start w0")
        if time_limit is not None:
            if not (isinstance(time_limit, (int, float)) and float(time_limit) > 0
                    and np.isfinite(time_limit)):
                raise DeclarationError(f"{m.name}: time_limit must be a positive number of "
                                       f"seconds, got {time_limit!r}")
            limit = t_start + float(time_limit)
            deadline = limit if deadline is None else min(deadline, limit)
        opts = self.options
        data = self.program.numbers(p)
        tight = tighten_pair_bounds(data, self.program.pair_names, opts.tightening_rounds,
                                    seed=opts.seed, threads=opts.threads, deadline=deadline)
        if not tight.feasible:
            return self._infeasible(p, data, tight, t_start)
        pairs = self._forms(tight, data, p)
        backend = self._backend(pairs, data)
        model, layout = self._model(data, pairs)
        start_w = w0 if warm is None else finite_vector(warm.w, m.n_w, f"{m.name}: warm.w")
        start, start_obj = None, np.nan
        if start_w is not None:
            got = self._start(data, start_w, p, pairs, layout, model.n)
            if got is not None and model.violation(got[0]) <= 1e-6:
                start, start_obj = got
        remaining = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
        out = solve_mip(model, backend, start=start, seed=opts.seed, threads=opts.threads,
                        time_limit=remaining, mip_gap=opts.mip_gap)
        start_state = out.start if start is not None else ("rejected" if start_w is not None
                                                             else "none")
        return self._result(p, data, pairs, tight, model, out, backend, start_state, start_obj,
                            t_start)

    def _describe(self, pairs: list[PairBound], data: MIPData) -> tuple[str, str]:
        forms = {pb.form for pb in pairs} - {"fixed", ""}
        formulation = "+".join(f for f in ("big_m", "sos1") if f in forms) or "none"
        integer = "MI" if forms else ""
        return formulation, integer + ("QP" if data.quadratic else "LP")

    def _infeasible(self, p, data, tight, t_start) -> MPCCResult:
        m = self.mpcc
        formulation, klass = self._describe(tight.pairs, data)
        cert = OptimalityCertificate("highs", klass, formulation, "infeasible", True, np.inf,
                                     np.inf, 0.0, tight.pairs, 0, 0.0, tight.time_s, tight.lps)
        a = m.assess(m.w0, p)
        return MPCCResult(m.w0.copy(), np.inf, "infeasible", False, 0,
                          time.perf_counter() - t_start, a.complementarity, a.violation,
                          self.strategy.name, "highs", nlp_status="infeasible",
                          optimality=cert)

    def _result(self, p, data, pairs, tight, model, out, backend, start_state, start_obj,
                t_start) -> MPCCResult:
        m, cm = self.mpcc, self.canonical
        formulation, klass = self._describe(pairs, data)
        polished, z = False, None
        if out.x is None:
            w, f_val = m.w0.copy(), np.inf
        else:
            z = out.x[: data.n_z]
            if self.options.polish:
                # against the incumbent's own objective (SCIP's epigraph value can undercut it
                # by its feasibility tolerance)
                f_mip = model.objective(out.x)
                branch = self._branch(data, z, pairs)
                if branch is not None and branch[1] <= f_mip + 1e-6 * max(1.0, abs(f_mip)):
                    z, polished = branch[0], True
            w = cm.w_of_z(z)
            f_val = m.assess(w, p).objective
        a = m.assess(w, p)
        has_point = out.x is not None
        success = bool(has_point and a.violation <= self.feas_tol
                       and a.complementarity <= self.residual_tol and np.isfinite(a.objective))
        bound = np.inf if out.status == "infeasible" else out.bound
        if has_point and np.isfinite(bound):  # the MIP's own gap: its incumbent and its bound
            gap = max(0.0, out.objective - bound) / max(1.0, abs(out.objective))
        else:
            gap = 0.0 if out.status == "infeasible" else np.inf
        proven = (out.status == "infeasible"
                  or (out.status == "optimal" and success
                      and gap <= self.options.mip_gap + PROVEN_GAP_TOL))
        cert = OptimalityCertificate(
            backend, klass, formulation, out.status, bool(proven), float(f_val), float(bound),
            float(gap), pairs, out.nodes, out.time_s, tight.time_s, tight.lps, start_state,
            float(start_obj), polished, float(out.objective))
        if success:
            status = "solved"
        elif out.status == "infeasible":
            status = "infeasible"
        else:
            status = "not_converged"
        return MPCCResult(
            w=w, objective=float(f_val) if has_point else np.inf, status=status,
            success=success, iterations=out.nodes, wall_time_s=time.perf_counter() - t_start,
            complementarity_residual=a.complementarity, constraint_violation=a.violation,
            strategy=self.strategy.name, nlp=backend, polished=polished, z=z,
            nlp_status=out.status, solution=Solution(w) if has_point else None,
            optimality=cert)
