"""Closed-loop quality of the planners and baselines on a scenario split (the paper's table
metrics). Any name of the policy registry (`crowdnav.policies.POLICY_NAMES`) works, e.g.
``--planners orca,dwa``; ``--config`` changes then go to that policy's factory.

Prints one JSON object per (family, N, human model, planner): success rate, mean navigation
time over successes, collision / frozen / wall-contact frequencies (pooled over the robot's
steps), solve-time percentiles and how often a call did not end on the solver's answer.

    python benchmarks/planner_quality.py --planners sicnav-p,mpc-cvmm --humans 3 \
        --family doorway --split test --episodes 50 --workers 2

``--config KEY=VALUE`` (repeatable) overrides planner fields (values are parsed as JSON, else
kept as strings); ``--config configuration=paper`` starts from the original SICNav planner's
values (`crowdnav.planners.config.PAPER_CONFIGURATION`).
Episodes run in a process pool; every episode is deterministic, so the figures do not depend
on ``--workers``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")


def _episode(args: tuple) -> dict:
    planner_name, family, split, humans, model, index, overrides = args
    import crowdnav.sim  # noqa: F401
    from crowdnav.experiments import rollout
    from crowdnav.policies import PLANNERS, make_policy
    from crowdnav.sim import CrowdNavEnv, episode_metrics

    env = CrowdNavEnv(family, humans=humans, human_model=model, split=split)
    policy = make_policy(planner_name, **overrides)
    t0 = time.perf_counter()
    record = rollout(env, policy, index)
    wall = time.perf_counter() - t0
    k = record.head_start_steps
    call_ms = [t * 1e3 for t in record.decision_times[k:]]
    branches = [s["branch"] for s in record.policy_stats[k:]] if planner_name in PLANNERS else []
    m = episode_metrics(record)
    return {"index": index, "metrics": m.as_dict(), "wall_s": wall, "call_ms": call_ms,
            "branches": branches}


def summarise(episodes: list[dict]) -> dict:
    """The paper's row from per-episode results (step frequencies pooled over episodes)."""
    ms = [e["metrics"] for e in episodes]
    steps = sum(m["total_steps"] for m in ms)
    times = [m["navigation_time"] for m in ms if m["success"]]
    calls = np.concatenate([e["call_ms"] for e in episodes])
    branches = [b for e in episodes for b in e["branches"]]
    return {
        "episodes": len(ms),
        "success_rate": float(np.mean([m["success"] for m in ms])),
        "mean_navigation_time": float(np.mean(times)) if times else None,
        "collision_frequency": sum(m["collision_steps"] for m in ms) / steps,
        "frozen_frequency": sum(m["frozen_steps"] for m in ms) / steps,
        "wall_contact_frequency": sum(m["wall_contact_steps"] for m in ms) / steps,
        "steps": steps,
        "call_median_ms": float(np.median(calls)),
        "call_p95_ms": float(np.percentile(calls, 95)),
        "not_solver_fraction": (float(np.mean([b != "solver" for b in branches]))
                                if branches else None),
        "failed_scenarios": [e["index"] for e in episodes if not e["metrics"]["success"]],
    }


def parse_overrides(items: list[str]) -> dict:
    """``--config KEY=VALUE`` items -> planner field changes (JSON values, else strings)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--config needs KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
        if isinstance(out[key], list):
            out[key] = tuple(out[key])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planners", default="sicnav-p,mpc-cvmm,sicnav-np")
    ap.add_argument("--humans", default="3", help="comma-separated N values")
    ap.add_argument("--family", default="doorway", help="comma-separated families")
    ap.add_argument("--split", default="test", choices=["test", "val", "train"])
    ap.add_argument("--human-model", default="orca", choices=["orca", "sfm"])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--first", type=int, default=0, help="first scenario index")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--config", action="append", default=[], help="planner KEY=VALUE")
    ap.add_argument("--label", default="", help="a name for this configuration in the JSON")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    overrides = parse_overrides(args.config)
    for family in args.family.split(","):
        for humans in (int(n) for n in args.humans.split(",")):
            for name in args.planners.split(","):
                jobs = [(name, family, args.split, humans, args.human_model, i, overrides)
                        for i in range(args.first, args.first + args.episodes)]
                t0 = time.perf_counter()
                if args.workers > 1:
                    with ProcessPoolExecutor(args.workers) as pool:
                        episodes = list(pool.map(_episode, jobs))
                else:
                    episodes = [_episode(j) for j in jobs]
                row = {"planner": name, "label": args.label, "family": family,
                       "split": args.split, "humans": humans, "human_model": args.human_model,
                       "first": args.first, "config": overrides, **summarise(episodes),
                       "wall_time_s": time.perf_counter() - t0}
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
