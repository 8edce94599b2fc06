"""Time whole 500-episode doorway test sets with a trivial policy; prints JSON.

Usage: python benchmarks/sim_speed.py [--policy go_straight] [--humans 3 5] [--models orca sfm]
                                      [--full-length] [--episodes K]

`go_straight` reaches its goal in 15 steps, so its sets mostly time resets. `--full-length`
uses the `stand_still` policy instead: every episode runs the whole 90 s (360 steps), which
measures the cost of a step; `--episodes K` times only the first K scenarios of each set.
"""

from __future__ import annotations

import argparse
import json
import time

from crowdnav.experiments import rollout as run_episode
from crowdnav.sim import CrowdNavEnv, episode_metrics, summarize
from crowdnav.sim.scenarios import SPLIT_SIZES


def time_set(
    model: str, humans: int, policy: str, split: str = "test", episodes: int | None = None
) -> dict:
    """Run the first `episodes` (default: every) scenarios of a split; wall-clock and CPU time
    and the set summary."""
    env = CrowdNavEnv("doorway", humans=humans, human_model=model, split=split)
    count = SPLIT_SIZES[split] if episodes is None else min(episodes, SPLIT_SIZES[split])
    start, cpu = time.perf_counter(), time.process_time()
    records = [run_episode(env, policy, i) for i in range(count)]
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    summary = summarize([episode_metrics(r) for r in records])
    return {
        "human_model": model,
        "humans": humans,
        "policy": policy,
        "episodes": len(records),
        "seconds": round(elapsed, 3),
        "steps": summary.total_steps,
        "ms_per_step": round(1000 * elapsed / summary.total_steps, 4),
        "cpu_ms_per_step": round(1000 * cpu / summary.total_steps, 4),
        "summary": summary.as_dict(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--policy", default="go_straight")
    parser.add_argument("--humans", type=int, nargs="+", default=[3, 5])
    parser.add_argument("--models", nargs="+", default=["orca", "sfm"])
    parser.add_argument(
        "--full-length", action="store_true",
        help="stand-still robot: every episode runs to the 90 s time limit (overrides --policy)",
    )  # fmt: skip
    parser.add_argument("--episodes", type=int, default=None, help="first K scenarios only")
    args = parser.parse_args()
    policy = "stand_still" if args.full_length else args.policy
    results = [
        time_set(m, n, policy, episodes=args.episodes) for m in args.models for n in args.humans
    ]
    print(json.dumps({"benchmark": "sim_speed", "results": results}, indent=2))


if __name__ == "__main__":
    main()
