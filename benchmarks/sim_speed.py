"""Time whole 500-episode doorway test sets with a trivial policy; prints JSON.

Usage: python benchmarks/sim_speed.py [--policy go_straight] [--humans 3 5] [--models orca sfm]
"""

from __future__ import annotations

import argparse
import json
import time

from crowdnav.sim import CrowdNavEnv, episode_metrics, summarize
from crowdnav.sim.recording import run_episode
from crowdnav.sim.scenarios import SPLIT_SIZES


def time_set(model: str, humans: int, policy: str, split: str = "test") -> dict:
    """Run every scenario of a split; wall-clock time and the set summary."""
    env = CrowdNavEnv("doorway", humans=humans, human_model=model, split=split)
    start = time.perf_counter()
    records = [run_episode(env, policy, i) for i in range(SPLIT_SIZES[split])]
    elapsed = time.perf_counter() - start
    summary = summarize([episode_metrics(r) for r in records])
    return {
        "human_model": model,
        "humans": humans,
        "policy": policy,
        "episodes": len(records),
        "seconds": round(elapsed, 3),
        "steps": summary.total_steps,
        "ms_per_step": round(1000 * elapsed / summary.total_steps, 4),
        "summary": summary.as_dict(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--policy", default="go_straight")
    parser.add_argument("--humans", type=int, nargs="+", default=[3, 5])
    parser.add_argument("--models", nargs="+", default=["orca", "sfm"])
    args = parser.parse_args()
    results = [time_set(m, n, args.policy) for m in args.models for n in args.humans]
    print(json.dumps({"benchmark": "sim_speed", "results": results}, indent=2))


if __name__ == "__main__":
    main()
