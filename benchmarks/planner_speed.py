"""Planner speed sweep: `crowdnav bench-planner` for several (N, T), JSON lines on stdout.

    python benchmarks/planner_speed.py [--humans 1 2 3 5] [--horizons 4 8] [--episodes 1]
        [--max-steps 12] [--baseline-solves 3] [--neighbours K] [--family doorway]
        [--solve-modes mpcc active_set realtime] [--config KEY=VALUE ...]

Each line is the bench-planner JSON of one (solve mode, N, T) (whole planner calls, warm start
included, structure built outside the timing). The Opti/IPOPT baseline runs once per (N, T), in
the first mode's run, on a random subset of its recorded instances; every mode's line of that
(N, T) carries it, so before and after come from the same run.
"""

from __future__ import annotations

import os

# one BLAS thread: the implicit mode's small dense algebra (88 x 88 eigh at N = 5, T = 8) took
# 100x longer with OpenBLAS' thread pool on this loaded 2-core machine; both modes run with it
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402

from crowdnav.experiments.bench_planner import bench_planner  # noqa: E402
from crowdnav.planners.config import SOLVE_MODES  # noqa: E402
from crowdnav.sim.scenarios import FAMILIES  # noqa: E402
from planner_quality import parse_overrides  # noqa: E402  (benchmarks/ is on sys.path)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--planner", default="sicnav-p")
    ap.add_argument("--humans", type=int, nargs="+", default=[1, 2, 3, 5])
    ap.add_argument("--horizons", type=int, nargs="+", default=[4, 8])
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=12)
    ap.add_argument("--baseline-solves", type=int, default=3)
    ap.add_argument("--neighbours", type=int, default=None)
    ap.add_argument("--family", default="doorway", choices=FAMILIES)
    ap.add_argument("--solve-modes", nargs="+", default=["mpcc"], choices=SOLVE_MODES)
    ap.add_argument("--config", action="append", default=[],
                    help="planner field KEY=VALUE for every mode (JSON values), repeatable")
    args = ap.parse_args()
    extra = {} if args.neighbours is None else {"interactive_neighbours": args.neighbours}
    extra.update(parse_overrides(args.config))
    taken = {"solve_mode", "horizon", "humans", "episodes", "family"} & set(extra)
    if taken:
        raise SystemExit(f"--config {sorted(taken)}: set by this script's own options")
    for T in args.horizons:
        for N in args.humans:
            baseline = None
            for k, mode in enumerate(args.solve_modes):
                out = bench_planner(args.planner, N, T, args.episodes, max_steps=args.max_steps,
                                    baseline_solves=args.baseline_solves if k == 0 else 0,
                                    family=args.family, solve_mode=mode, **extra)
                if k == 0 and out.get("baseline_median_ms") is not None:
                    baseline = {key: out[key] for key in ("baseline_median_ms",
                                                          "baseline_p95_ms", "baseline_solves")}
                elif baseline:
                    out.update(baseline)
                    out["speedup_median"] = baseline["baseline_median_ms"] / out["median_ms"]
                print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
