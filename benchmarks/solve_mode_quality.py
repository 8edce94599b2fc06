"""Closed-loop quality of planner solve modes on the same test scenarios, JSON lines on stdout.

    python benchmarks/solve_mode_quality.py [--humans 3 5] [--scenarios 0 1 2 3 4]
        [--solve-modes realtime implicit] [--horizon 4] [--max-steps 120]

Per (N, solve mode): success rate, collision steps, mean navigation time of the successes,
per-call time (median / p95), the share of calls the solver answered, and per scenario the
outcome, so that modes are compared scenario by scenario in one process.
"""

from __future__ import annotations

import os

# one BLAS thread: the implicit mode's small dense algebra (88 x 88 eigh at N = 5, T = 8) took
# 100x longer with OpenBLAS' thread pool on this loaded 2-core machine; both modes run with it
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402

import numpy as np  # noqa: E402
from crowdnav.experiments.bench_planner import planner_episode  # noqa: E402
from crowdnav.planners.config import SOLVE_MODES  # noqa: E402
from crowdnav.planners.sicnav import SICNavPlanner  # noqa: E402
from crowdnav.sim import CrowdNavEnv  # noqa: E402
from crowdnav.sim.metrics import episode_metrics  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--planner", default="sicnav-p")
    ap.add_argument("--humans", type=int, nargs="+", default=[3, 5])
    ap.add_argument("--scenarios", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--solve-modes", nargs="+", default=["realtime", "implicit"],
                    choices=SOLVE_MODES)
    ap.add_argument("--horizon", type=int, default=4)
    ap.add_argument("--max-steps", type=int, default=120)
    ap.add_argument("--family", default="doorway")
    args = ap.parse_args()
    for N in args.humans:
        env = CrowdNavEnv(args.family, humans=N, split="test")
        for mode in args.solve_modes:
            planner = SICNavPlanner(args.planner, horizon=args.horizon, solve_mode=mode)
            times, answered, per = [], [], []
            for sc in args.scenarios:
                planner.reset()
                results, record = planner_episode(planner, env, sc, args.max_steps)
                m = episode_metrics(record)
                times += [r.total_time_s * 1e3 for r in results[1:]]  # first call builds
                answered += [r.branch == "solver" for r in results]
                per.append({"scenario": sc, "success": bool(m.success),
                            "collision_steps": int(m.collision_steps),
                            "navigation_time": m.navigation_time, "steps": int(m.total_steps)})
            nav = [p["navigation_time"] for p in per if p["success"]]
            print(json.dumps({
                "planner": args.planner, "humans": N, "horizon": args.horizon,
                "solve_mode": mode, "family": args.family, "episodes": len(per),
                "success_rate": float(np.mean([p["success"] for p in per])),
                "collision_steps": int(sum(p["collision_steps"] for p in per)),
                "mean_navigation_time": float(np.mean(nav)) if nav else None,
                "median_ms": float(np.median(times)), "p95_ms": float(np.percentile(times, 95)),
                "solver_fraction": float(np.mean(answered)), "per_scenario": per}), flush=True)


if __name__ == "__main__":
    main()
