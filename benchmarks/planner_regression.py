"""Record or compare planner controls on fixed doorway states (behaviour check for refactors).

    python benchmarks/planner_regression.py record OUT.npz   # closed-loop states + controls
    python benchmarks/planner_regression.py compare REF.npz  # replay the states, print JSON
    python benchmarks/planner_regression.py episodes OUT.npz [MODE] # closed-loop commands, times

Each state is replayed by a fresh planner (no previous plan), so the comparison depends only
on the state. Modes: the default solve and ``solve_mode="active_set"``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import numpy as np

MODES = {"mpcc": {}, "active_set": {"solve_mode": "active_set"}}
KEYS = ("robot_position", "robot_velocity", "robot_heading", "robot_command", "robot_goal",
        "robot_radius", "human_positions", "human_velocities", "human_radii", "obstacles",
        "time")


def collect_states(humans=3, scenarios=(0, 1, 2), steps=8, every=2):
    from crowdnav.planners import make_planner
    from crowdnav.sim import CrowdNavEnv

    env = CrowdNavEnv("doorway", humans=humans, split="test")
    planner = make_planner("sicnav-p")
    states = []
    for s in scenarios:
        planner.reset()
        obs, info = env.reset(options={"scenario": s})
        for k in range(steps):
            if k % every == 0:
                states.append((dict(obs), np.array(info["human_goals"]),
                               np.array(info["human_preferred_speeds"])))
            obs, _, term, trunc, info = env.step(planner(obs, info))
            if term or trunc:
                break
    return states


def configs() -> dict[str, dict]:
    """The resolved planner configuration of each mode (stored with a recording)."""
    from crowdnav.planners import make_planner

    return {mode: dataclasses.asdict(make_planner("sicnav-p", **cfg).config)
            for mode, cfg in MODES.items()}


def planner_from(config: dict):
    from crowdnav.planners import PlannerConfig, SICNavPlanner

    cfg = dict(config)
    cfg["sigma"] = tuple(cfg["sigma"])
    return SICNavPlanner(PlannerConfig(**cfg))


def replay(states, config: dict[str, dict] | None = None):
    config = config or configs()
    out = {}
    for mode in MODES:
        controls, branches = [], []
        for obs, goals, speeds in states:
            r = planner_from(config[mode]).plan(obs, goals, speeds)
            controls.append(r.controls)
            branches.append(r.branch)
        out[mode] = (np.array(controls), branches)
    return out


def episodes(path, mode="mpcc", scenarios=(0, 1, 2), humans=3):
    from crowdnav.experiments.bench_planner import planner_episode
    from crowdnav.planners import make_planner
    from crowdnav.sim import CrowdNavEnv

    env = CrowdNavEnv("doorway", humans=humans, split="test")
    planner = make_planner("sicnav-p", **MODES[mode])
    obs, info = env.reset(options={"scenario": 0})
    planner(obs, info)  # build outside the timing
    cmds, times, branches, lengths = [], [], [], []
    t0 = time.perf_counter()
    for s in scenarios:
        res, _ = planner_episode(planner, env, s, 60)
        cmds += [r.command for r in res]
        times += [r.total_time_s for r in res]
        branches += [r.branch for r in res]
        lengths.append(len(res))
    np.savez(path, commands=np.array(cmds), times=np.array(times), branches=np.array(branches),
             lengths=np.array(lengths))
    print(json.dumps({"mode": mode, "steps": len(cmds), "median_ms": 1e3 * float(
        np.median(times)), "wall_s": time.perf_counter() - t0}))


def main(argv):
    cmd, path = argv[1], argv[2]
    if cmd == "episodes":
        episodes(path, *argv[3:4])
        return
    if cmd == "record":
        states = collect_states()
        cfgs = configs()
        res = replay(states, cfgs)
        data = {f"obs_{i}_{k}": np.asarray(o[k]) for i, (o, _, _) in enumerate(states)
                for k in o}
        data["config"] = np.array(json.dumps(cfgs))
        data.update({f"goals_{i}": g for i, (_, g, _) in enumerate(states)})
        data.update({f"speeds_{i}": s for i, (_, _, s) in enumerate(states)})
        for mode, (u, b) in res.items():
            data[f"controls_{mode}"] = u
            data[f"branches_{mode}"] = np.array(b)
        np.savez(path, n=len(states), **data)
        print(json.dumps({"states": len(states)}))
        return
    ref = np.load(path)
    n = int(ref["n"])
    states = [({k: ref[f"obs_{i}_{k}"] for k in KEYS}, ref[f"goals_{i}"], ref[f"speeds_{i}"])
              for i in range(n)]
    res = replay(states, json.loads(str(ref["config"])) if "config" in ref else None)
    report = {}
    for mode, (u, b) in res.items():
        du = np.abs(u - ref[f"controls_{mode}"])
        report[mode] = {"states": n, "max_abs_control_diff": float(du.max()),
                        "median_abs_control_diff": float(np.median(du.max(axis=(1, 2)))),
                        "branch_changes": int(sum(x != y for x, y in
                                                  zip(b, ref[f"branches_{mode}"], strict=True)))}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main(sys.argv)
