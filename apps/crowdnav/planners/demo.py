"""`crowdnav demo`: SICNav-p through the doorway, drawn as a PNG (and optionally a GIF)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

DEMO_SCENARIO = "0"
"""Doorway test scenario 0 (N = 3 ORCA humans); "doorway-blocked" is the Fig. 6 set."""
DEMO_MAX_STEPS = 80
HUMAN_COLOURS = ("tab:blue", "tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:cyan",
                 "tab:olive", "tab:red")


def run_demo(out_dir: str | Path = "out/demo", *, planner_name: str = "sicnav-p",
             scenario: str = DEMO_SCENARIO, max_steps: int = DEMO_MAX_STEPS, gif: bool = False,
             snapshots: int = 4, **config) -> dict:
    """Run the planner on a named scenario set (or doorway test index as a string of digits),
    write ``trajectories.png`` (and ``episode.gif``) into out_dir, return a summary."""
    from crowdnav.sim.validation import require_int

    require_int("max_steps", max_steps, 1, ValueError)
    require_int("snapshots", snapshots, 1, ValueError)
    if not isinstance(scenario, str):
        raise ValueError(f"scenario must be a scenario set name or a doorway test index as a "
                         f"string of digits, got {scenario!r}")
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import crowdnav.sim  # noqa: F401
    from crowdnav.experiments.bench_planner import run_episode
    from crowdnav.sim.metrics import episode_metrics

    from .sicnav import BRANCHES, SICNavPlanner

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if scenario.isdigit():
        env = gym.make("crowdnav/Doorway-v0", humans=3, split="test")
        index = int(scenario)
    else:
        env = gym.make("crowdnav/Doorway-v0", humans=3, scenario_set=scenario)
        index = 0
    planner = SICNavPlanner(planner_name, **config)
    results, record = run_episode(planner, env, index, max_steps)
    metrics = episode_metrics(record)
    record = record.without_head_start()  # draw from the robot's clock 0 on
    robot = np.asarray(record.robot_positions, float)
    humans = np.asarray(record.human_positions, float)
    obstacles = np.asarray(env.unwrapped.world.scenario.obstacles)
    goal = np.asarray(env.unwrapped.world.scenario.robot_goal)
    png = out / "trajectories.png"
    _draw(png, robot, humans, obstacles, goal, results, snapshots, record)
    files = {"png": str(png)}
    if gif:
        path = out / "episode.gif"
        _animate(path, robot, humans, obstacles, goal, results, record)
        files["gif"] = str(path)
    branches = {b: sum(r.branch == b for r in results) for b in BRANCHES}
    return {"files": files, "success": bool(metrics.success), "steps": len(results),
            "collision_steps": int(metrics.collision_steps), "branches": branches,
            "fallbacks": sum(r.branch != "solver" for r in results),
            "median_ms": float(np.median([r.total_time_s for r in results]) * 1e3)}


def _scene_axes(ax, obstacles, goal, robot, humans):
    for seg in obstacles:
        ax.plot(seg[:, 0], seg[:, 1], color="k", lw=3)
    ax.plot(*goal, marker="*", color="green", ms=16, ls="", label="robot goal")
    pts = np.vstack([robot.reshape(-1, 2), humans.reshape(-1, 2), obstacles.reshape(-1, 2)])
    lo, hi = pts.min(0) - 0.5, pts.max(0) + 0.5
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _draw(path, robot, humans, obstacles, goal, results, snapshots, record):
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    n_h = humans.shape[1]
    steps = len(results)
    picks = np.unique(np.linspace(0, max(steps - 1, 0), max(snapshots, 1)).astype(int))
    fig, axes = plt.subplots(1, len(picks), figsize=(3.2 * len(picks), 6.5), squeeze=False)
    colours = [HUMAN_COLOURS[j % len(HUMAN_COLOURS)] for j in range(n_h)]
    for ax, k in zip(axes[0], picks, strict=True):
        _scene_axes(ax, obstacles, goal, robot, humans)
        ax.plot(robot[: k + 1, 0], robot[: k + 1, 1], color="orange", lw=2, label="robot")
        ax.add_patch(Circle(robot[k], 0.25, color="orange", alpha=0.8))
        for j in range(n_h):
            ax.plot(humans[: k + 1, j, 0], humans[: k + 1, j, 1], color=colours[j], lw=1)
            ax.add_patch(Circle(humans[k, j], 0.3, color=colours[j], alpha=0.4))
            ax.text(*humans[k, j], str(j), ha="center", va="center", fontsize=8)
        r = results[k]
        plan = np.vstack([robot[k], r.plan])
        ax.plot(plan[:, 0], plan[:, 1], "o-", color="blue", ms=3, lw=1.5, label="MPC plan")
        for j in range(n_h):
            pred = np.vstack([humans[k, j], r.predictions[j]])
            ax.plot(pred[:, 0], pred[:, 1], "s--", color="green", ms=2.5, lw=1.2,
                    label="predictions" if j == 0 else None)
        ax.set_title(f"t = {k * 0.25:.2f} s ({r.branch})", fontsize=9)
    axes[0][-1].legend(loc="lower right", fontsize=7)
    fig.suptitle("SICNav-p: robot (orange), humans, MPC plan (blue), ORCA predictions (green)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _animate(path, robot, humans, obstacles, goal, results, record):
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    n_h = humans.shape[1]
    fig, ax = plt.subplots(figsize=(4, 6.5))
    colours = [HUMAN_COLOURS[j % len(HUMAN_COLOURS)] for j in range(n_h)]

    def frame(k):
        ax.clear()
        _scene_axes(ax, obstacles, goal, robot, humans)
        ax.plot(robot[: k + 1, 0], robot[: k + 1, 1], color="orange", lw=2)
        ax.add_patch(Circle(robot[k], 0.25, color="orange", alpha=0.8))
        for j in range(n_h):
            ax.add_patch(Circle(humans[k, j], 0.3, color=colours[j], alpha=0.4))
        if k < len(results):
            r = results[k]
            plan = np.vstack([robot[k], r.plan])
            ax.plot(plan[:, 0], plan[:, 1], "o-", color="blue", ms=3)
            for j in range(n_h):
                pred = np.vstack([humans[k, j], r.predictions[j]])
                ax.plot(pred[:, 0], pred[:, 1], "s--", color="green", ms=2.5)
        ax.set_title(f"t = {k * 0.25:.2f} s")

    anim = FuncAnimation(fig, frame, frames=min(len(results), robot.shape[0]), interval=250)
    anim.save(str(path), writer=PillowWriter(fps=4))
    plt.close(fig)
