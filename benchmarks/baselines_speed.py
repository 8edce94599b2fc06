"""Decision time of the ORCA robot and DWA baselines along doorway test episodes (JSON lines).

    taskset -c 1 python benchmarks/baselines_speed.py --humans 3,5 --episodes 5

Each decision is timed around ``policy.act`` only (the env step is not included).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", default="orca,dwa")
    ap.add_argument("--humans", default="3,5", help="comma-separated N values")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--max-steps", type=int, default=120)
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.max_steps < 1:
        ap.error(f"--episodes and --max-steps must be >= 1, got {args.episodes}, "
                 f"{args.max_steps}")
    from crowdnav.policies import make_policy
    from crowdnav.sim import CrowdNavEnv

    for humans in (int(n) for n in args.humans.split(",")):
        env = CrowdNavEnv("doorway", humans=humans, split="test")
        for name in args.policies.split(","):
            policy = make_policy(name)
            obs, info = env.reset(options={"scenario": 0})
            policy.act(obs, info)  # first call compiles (numba) outside the timing
            times = []
            for scenario in range(args.episodes):
                policy.reset()
                obs, info = env.reset(options={"scenario": scenario})
                for _ in range(args.max_steps):
                    t0 = time.perf_counter()
                    action = policy.act(obs, info)
                    times.append(time.perf_counter() - t0)
                    obs, _, terminated, truncated, info = env.step(action)
                    if terminated or truncated:
                        break
            t = np.array(times) * 1e3
            print(json.dumps({"policy": name, "humans": humans, "decisions": len(t),
                              "median_ms": float(np.median(t)),
                              "p95_ms": float(np.percentile(t, 95)),
                              "max_ms": float(np.max(t))}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
