"""Build and per-solve overhead of bilevel problems with many lower levels (prints JSON).

Lower level: an ORCA-shaped QCQP per instance, v in R^2 and a slack xi,
    min ||v - v_pref||^2 + M xi^2
    s.t. ||v||^2 <= v_max^2,  n_i'v >= rho_i - xi (k rows),  xi >= 0,
whose parameters (v_pref, n_i, rho_i) are expressions of upper-level variables. We time
declaration + KKT instantiation (`to_mpcc`), solver construction, and repeated solves with new
parameter values, splitting each solve's wall time into the NLP solver's own time and the
library's overhead (homotopy loop, certificates excluded/included).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import casadi as ca
import numpy as np

import bilevel as bl


def orca_like_lower_level(k: int, slack_penalty: float = 1e4) -> bl.ConvexLowerLevel:
    v = ca.SX.sym("v", 2)
    xi = ca.SX.sym("xi")
    p = ca.SX.sym("p", 2 + 3 * k)  # v_pref, then (n_x, n_y, rho) per row
    rows = [p[2 + 3 * i + 2] - xi - ca.dot(p[2 + 3 * i : 4 + 3 * i], v) for i in range(k)]
    return bl.ConvexLowerLevel(
        ca.vertcat(v, xi),
        p,
        ca.sumsqr(v - p[:2]) + slack_penalty * xi**2,
        ca.vertcat(ca.sumsqr(v) - 1.5**2, *rows, -xi),
        name="orca_like",
    )


def build_problem(n_lower: int, k: int) -> bl.BilevelProblem:
    ll = orca_like_lower_level(k)
    prob = bl.BilevelProblem(name=f"many_{n_lower}")
    theta = prob.parameter("theta", 2, value=[0.3, -0.2])
    u = prob.variable("u", 2, lb=-1, ub=1)
    cost = ca.sumsqr(u - theta)
    for j in range(n_lower):
        angle = 2 * np.pi * j / n_lower
        normals = [ca.vertcat(np.cos(angle + i), np.sin(angle + i)) for i in range(k)]
        params = [0.5 * u + ca.DM([np.cos(angle), np.sin(angle)])]
        for i, nrm in enumerate(normals):
            params += [nrm, ca.dot(nrm, u) * 0.3 - 0.2 * i]
        h = prob.add_lower_level(ll, parameters=ca.vertcat(*params), name=f"agent{j}")
        cost = cost + 0.1 * ca.sumsqr(h.y[:2])
    prob.minimize(cost)
    return prob


def run(n_lower: int, k: int, repeats: int, strategy: str, seed: int) -> dict:
    t0 = time.perf_counter()
    prob = build_problem(n_lower, k)
    t_declare = time.perf_counter() - t0
    t0 = time.perf_counter()
    mpcc = prob.to_mpcc()
    t_mpcc = time.perf_counter() - t0
    t0 = time.perf_counter()
    solver = bl.BilevelSolver(prob, strategy, certify=False)
    t_solver = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    walls, nlp_times, overheads, ok = [], [], [], 0
    warm = None
    for _ in range(repeats):
        theta = rng.uniform(-0.5, 0.5, 2)
        t0 = time.perf_counter()
        res = solver.solve(theta, warm=warm)
        wall = time.perf_counter() - t0
        nlp_time = sum(h.wall_time_s for h in res.mpcc_result.history)
        walls.append(wall)
        nlp_times.append(nlp_time)
        overheads.append(wall - nlp_time)
        ok += int(res.success)
        warm = res
    t0 = time.perf_counter()
    cert = solver.certificate(res.w, res.parameter_values, res.mpcc_result)
    t_cert = time.perf_counter() - t0
    return {
        "n_lower_levels": n_lower,
        "rows_per_lower_level": k,
        "n_w": mpcc.n_w,
        "n_comp": mpcc.n_comp,
        "declare_s": t_declare,
        "to_mpcc_s": t_mpcc,
        "solver_build_s": t_solver,
        "solves": repeats,
        "solved": ok,
        "solve_wall_median_s": statistics.median(walls),
        "solve_nlp_median_s": statistics.median(nlp_times),
        "overhead_median_s": statistics.median(overheads),
        "certificate_s": t_cert,
        "certificate_ok": cert.ok(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="1,10,50", help="numbers of lower levels")
    parser.add_argument("--rows", type=int, default=6, help="agent rows per lower level")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--strategy", default="scholtes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rows = [
        run(int(n), args.rows, args.repeats, args.strategy, args.seed)
        for n in args.sizes.split(",")
    ]
    print(
        json.dumps(
            {"benchmark": "bilevel_build", "strategy": args.strategy, "results": rows}, indent=1
        )
    )


if __name__ == "__main__":
    main()
