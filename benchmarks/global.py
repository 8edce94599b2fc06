"""Global (mixed-integer) strategies against the local ones on the literature problems.

Usage (from the repository root):

    .venv/bin/python benchmarks/global.py [--repeats 3] [--random 3,8,10/5,15,20/8,25,30]
        [--markdown out.md]

Prints ONE JSON object on stdout: one row per literature problem (tests/bilevel/
literature_problems.py) and mode, a summary per mode, and (with --random) rows for seeded
random bilevel LPs of growing size. Modes:

- global, sos1: the global strategies with default options;
- big_m: as is (it raises BigMError when LP bound tightening finds no bound for a pair);
- big_m_declared: big_m after declaring lam <= 1e3 on the follower's multipliers (a user
  declaration: it restricts the problem, so a hit here shows the declared bound was large
  enough, nothing more);
- scholtes: the default local strategy from the default start;
- scholtes_ms5: the same with multistart=5, seed 0.

"hit" = status solved and |F - F*| <= 1e-4 max(1, |F*|) (the criterion of
tests/bilevel/test_literature.py). Times: `build_s` is the solver construction (KKT, class
check, NLP or MIP template), `solve_s` the median over the repeats of one solve (certificate
included), on whatever the machine has free; compare modes within one run only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import casadi as ca  # noqa: E402

import bilevel as bl  # noqa: E402
from tests.bilevel.literature_problems import PROBLEMS, build  # noqa: E402

DECLARED = 1e3
MODES: dict[str, tuple[str, dict[str, Any], bool]] = {  # name -> (strategy, solve kwargs, bound)
    "global": ("global", {}, False),
    "sos1": ("sos1", {}, False),
    "big_m": ("big_m", {}, False),
    "big_m_declared": ("big_m", {}, True),
    "scholtes": ("scholtes", {}, False),
    "scholtes_ms5": ("scholtes", {"multistart": 5, "seed": 0}, False),
}


def _hit(value: float, ref: float) -> bool:
    return bool(np.isfinite(value) and abs(value - ref) <= 1e-4 * max(1.0, abs(ref)))


def run_mode(lp, mode: str, repeats: int) -> dict[str, Any]:
    strategy, kwargs, declare = MODES[mode]
    built = build(lp)
    if declare:
        built.problem.subject_to(built.handle.lam, ub=DECLARED, name="declared multiplier bound")
    row: dict[str, Any] = {"problem": lp.key, "kind": lp.kind, "mode": mode, "F_star": lp.F_star}
    try:
        t0 = time.perf_counter()
        solver = bl.BilevelSolver(built.problem, strategy)
        row["build_s"] = time.perf_counter() - t0
        times, res = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = solver.solve(**kwargs)
            times.append(time.perf_counter() - t0)
    except bl.BilevelError as exc:
        row.update(status="refused", error=type(exc).__name__, message=str(exc)[:300], hit=False)
        return row
    opt = res.certificate.optimality
    row.update(
        status=res.status, objective=float(res.objective), solve_s=statistics.median(times),
        hit=bool(res.status == "solved" and _hit(res.objective, lp.F_star)),
        lower_level_ok=bool(res.certificate.ok(1e-6)),
    )
    if opt is not None:
        forms: dict[str, int] = {}
        for pb in opt.pairs:
            forms[pb.form] = forms.get(pb.form, 0) + 1
        row.update(proven=opt.proven, gap=opt.gap, bound=opt.bound, solver=opt.solver,
                   formulation=opt.formulation, problem_class=opt.problem_class,
                   nodes=opt.nodes, pair_forms=forms, tightening_lps=opt.tightening_lps,
                   tightening_s=opt.tightening_time_s, mip_s=opt.mip_time_s)
    return row


def random_blp(seed: int, n_x: int, n_y: int, m: int) -> bl.BilevelProblem:
    """min c'x + e'y, x in [0, 10]^n_x, y in argmin {d'y : A y <= b + B x, 0 <= y <= 10}."""
    rng = np.random.default_rng(seed)
    A, B = rng.uniform(-1, 1, (m, n_y)), rng.uniform(-1, 1, (m, n_x))
    b, d = rng.uniform(1, 5, m), rng.uniform(-1, 1, n_y)
    y, q = ca.SX.sym("y", n_y), ca.SX.sym("q", n_x)
    rows = ca.mtimes(ca.DM(A), y) - ca.DM(b) - ca.mtimes(ca.DM(B), q)
    ll = bl.ConvexLowerLevel(y, q, ca.dot(ca.DM(d), y), ca.vertcat(rows, -y, y - 10), name="ll")
    prob = bl.BilevelProblem(name=f"random_{n_x}_{n_y}_{m}")
    x = prob.variable("x", n_x, lb=0, ub=10)
    h = prob.add_lower_level(ll, parameters=x, name="follower")
    prob.minimize(ca.dot(ca.DM(rng.uniform(-1, 1, n_x)), x)
                  + ca.dot(ca.DM(rng.uniform(-1, 1, n_y)), h.y))
    return prob


def run_random(size: tuple[int, int, int], seed: int) -> dict[str, Any]:
    prob = random_blp(seed, *size)
    row: dict[str, Any] = {"size": list(size), "seed": seed}
    for mode, (strategy, kwargs) in {"global": ("global", {}), "scholtes": ("scholtes", {}),
                                     "scholtes_ms5": ("scholtes", {"multistart": 5})}.items():
        t0 = time.perf_counter()
        res = bl.solve(prob, strategy, **kwargs)
        entry = {"status": res.status, "objective": float(res.objective),
                 "wall_s": time.perf_counter() - t0}
        opt = res.certificate.optimality
        if opt is not None:
            entry.update(proven=opt.proven, gap=opt.gap, nodes=opt.nodes,
                         n_comp=len(opt.pairs))
        row[mode] = entry
    g = row["global"]["objective"]
    for mode in ("scholtes", "scholtes_ms5"):
        row[mode]["gap_to_global"] = (row[mode]["objective"] - g) / max(1.0, abs(g))
    return row


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    out = {}
    for mode in MODES:
        mine = [r for r in rows if r["mode"] == mode]
        times = [r["solve_s"] for r in mine if "solve_s" in r]
        out[mode] = {
            "problems": len(mine),
            "hit": sum(r["hit"] for r in mine),
            "proven": sum(bool(r.get("proven")) for r in mine),
            "refused": sum(r["status"] == "refused" for r in mine),
            "median_solve_s": statistics.median(times) if times else None,
            "total_solve_s": sum(times),
        }
    return out


def markdown(rows: list[dict[str, Any]], summ: dict[str, Any]) -> str:
    def cell(r: dict[str, Any]) -> str:
        if r["status"] == "refused":
            return "no bound" if r["error"] == "BigMError" else "refused (class)"
        mark = "**hit**" if r["hit"] else f"{r['objective']:.4g}"
        gap = f", gap {r['gap']:.0e}" if "gap" in r else ""
        return f"{mark} {r['solve_s'] * 1e3:.0f} ms{gap}"

    head = "| problem | kind | F* | " + " | ".join(MODES) + " |"
    lines = [head, "|" + "---|" * (3 + len(MODES))]
    for lp in PROBLEMS:
        by = {r["mode"]: r for r in rows if r["problem"] == lp.key}
        lines.append(f"| {lp.key} | {lp.kind} | {lp.F_star:.4g} | "
                     + " | ".join(cell(by[m]) for m in MODES) + " |")
    lines.append("| **hit / proven** | | | " + " | ".join(
        f"{summ[m]['hit']} / {summ[m]['proven']}" for m in MODES) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="solves per problem and mode")
    parser.add_argument("--random", default="3,8,10/5,15,20/8,25,30",
                        help="random bilevel LP sizes n_x,n_y,m separated by '/' ('' for none)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random problems")
    parser.add_argument("--markdown", help="also write the literature table to this file")
    args = parser.parse_args()
    warnings.simplefilter("ignore", bl.QualificationWarning)
    rows = []
    for lp in PROBLEMS:
        for mode in MODES:
            rows.append(run_mode(lp, mode, args.repeats))
            print(f"{lp.key} {mode}: {rows[-1]['status']}", file=sys.stderr)
    summ = summary(rows)
    sizes = [tuple(int(v) for v in s.split(",")) for s in args.random.split("/") if s]
    random_rows = [run_random(s, args.seed) for s in sizes]
    if args.markdown:
        Path(args.markdown).write_text(markdown(rows, summ))
    print(json.dumps({"benchmark": "global", "summary": summ, "literature": rows,
                      "random": random_rows}, indent=1))


if __name__ == "__main__":
    main()
