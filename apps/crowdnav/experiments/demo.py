"""``crowdnav demo``: SICNav-p and MPC-CVMM through the paper's doorway scenes, each run
animated (GIF, MP4 where `imageio-ffmpeg` is installed), drawn as a snapshot strip (PNG), kept
as an `EpisodeRecord` (JSON) and an HTML replay, with a short metrics table.

Everything drawn comes from the runs' `EpisodeRecord`s (`crowdnav.experiments.rollout`).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from crowdnav.sim.metrics import EpisodeMetrics, episode_metrics
from crowdnav.sim.record import EpisodeRecord
from crowdnav.viz import style
from crowdnav.viz.replay import write_replay

DEMO_POLICIES = ("sicnav-p", "mpc-cvmm")
DEMO_SCENARIOS = ("0", "doorway-blocked")
"""Doorway test scene 0 (3 ORCA humans) and the paper's Fig. 6 scene (a human stands in the
doorway). A scenario is a doorway test index as a string of digits or a named scenario set
(`crowdnav scenarios list`; its first scene is run)."""
DEMO_MAX_STEPS = 80
QUICK_SCENARIOS = ("doorway-blocked",)
QUICK_MAX_STEPS = 30
DEMO_HUMANS = 3
COMPILE_NOTE = "building the SICNav planner (first run compiles kernels, ~15-30 s)..."


@dataclass(frozen=True)
class DemoRun:
    """One policy on one scenario: its record, metrics and the files written for it."""

    policy: str
    scenario: str
    record: EpisodeRecord
    metrics: EpisodeMetrics
    files: dict[str, Path] = field(default_factory=dict)
    seconds: float = 0.0
    """Wall time of the episode (planner build included), drawing excluded."""

    @property
    def median_decision_ms(self) -> float | None:
        times = [t for t in (self.record.decision_times or []) if t is not None]
        return float(np.median(times) * 1e3) if times else None


@dataclass(frozen=True)
class DemoResult:
    """The demo's runs (in order: scenario by scenario, policy by policy) and, per scenario run
    with several policies, the stacked comparison strip (``<scenario>_comparison.png``)."""

    runs: list[DemoRun]
    comparisons: dict[str, Path] = field(default_factory=dict)


def _env(scenario: str):
    """The env and scene index of a demo scenario (see `DEMO_SCENARIOS`)."""
    from crowdnav.sim.env import CrowdNavEnv

    if not isinstance(scenario, str) or not scenario:
        raise ValueError(f"scenario must be a scenario set name or a doorway test index as a "
                         f"string of digits, got {scenario!r}")
    if scenario.isdigit():
        from crowdnav.sim.scenarios import scenario_seed

        index = int(scenario)
        scenario_seed("doorway", "test", DEMO_HUMANS, index)  # refuses an index out of range
        return CrowdNavEnv(scenario_family="doorway", humans=DEMO_HUMANS, split="test"), index
    return CrowdNavEnv(scenario_set=scenario), 0


def _slug(scenario: str) -> str:
    return f"doorway-{scenario}" if scenario.isdigit() else scenario


def run_demo(out_dir: str | Path = "out/demo", *, policies: Sequence[str] | None = None,
             scenarios: Sequence[str] | None = None, max_steps: int | None = None,
             quick: bool = False, panels: int = 5, progress: TextIO | None = sys.stderr,
             **planner_config) -> DemoResult:
    """Run every policy on every scenario and write, per run, into `out_dir`:
    ``<scenario>_<policy>.gif`` (and ``.mp4`` where `imageio-ffmpeg` is installed),
    ``<scenario>_<policy>_snapshots.png``, ``<scenario>_<policy>.json`` (the record) and
    ``<scenario>_<policy>.html`` (the replay); per scenario with several policies, their
    strips stacked in ``<scenario>_comparison.png`` (as the paper's Figs. 5 and 6).

    Defaults: `DEMO_POLICIES` on `DEMO_SCENARIOS`, at most `DEMO_MAX_STEPS` robot steps;
    `quick`: `QUICK_SCENARIOS` and `QUICK_MAX_STEPS` (explicit arguments still win).
    `planner_config` goes to the MPC planners. Progress lines go to `progress` (None: quiet).
    """
    from crowdnav.policies import PLANNERS, REGISTRY
    from crowdnav.sim.validation import require_int

    policies = tuple(DEMO_POLICIES if policies is None else policies)
    scenarios = tuple((QUICK_SCENARIOS if quick else DEMO_SCENARIOS)
                      if scenarios is None else scenarios)
    if max_steps is None:
        max_steps = QUICK_MAX_STEPS if quick else DEMO_MAX_STEPS
    require_int("max_steps", max_steps, 1, ValueError)
    require_int("panels", panels, 1, ValueError)
    if not policies or not scenarios:
        raise ValueError(f"policies and scenarios must not be empty, got {policies!r} and "
                         f"{scenarios!r}")
    for name in policies:
        if name not in REGISTRY:
            raise ValueError(f"policy must be one of {sorted(REGISTRY)}, got {name!r}")
    envs = {s: _env(s) for s in scenarios}  # refuses an unknown scenario before writing
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def say(text: str) -> None:
        if progress is not None:
            progress.write(text + "\n")
            progress.flush()

    total = len(policies) * len(scenarios)
    runs: list[DemoRun] = []
    comparisons: dict[str, Path] = {}
    built: set[str] = set()
    for scenario in scenarios:
        env, index = envs[scenario]
        first = len(runs)
        for name in policies:
            label = f"[{len(runs) + 1}/{total}] {name} on {_slug(scenario)}"
            if name.startswith("sicnav") and not built & {"sicnav-p", "sicnav-np"}:
                say(f"{label}: {COMPILE_NOTE}")
            say(f"{label}: running (at most {max_steps} steps)...")
            run = _run(env, index, name, scenario, max_steps,
                       planner_config if name in PLANNERS else {})
            built.add(name)
            say(f"{label}: {run.record.robot_steps} steps in {run.seconds:.1f} s "
                f"({'reached the goal' if run.metrics.success else 'did not reach the goal'}); "
                f"drawing...")
            t0 = time.perf_counter()
            _write(run, out / f"{_slug(scenario)}_{name}", panels)
            say(f"{label}: wrote {len(run.files)} files in {time.perf_counter() - t0:.1f} s")
            runs.append(run)
        if len(runs) - first > 1:
            from crowdnav.viz.snapshots import comparison_strips

            comparisons[scenario] = comparison_strips(
                [r.record for r in runs[first:]], out / f"{_slug(scenario)}_comparison.png",
                panels=panels)
            say(f"{_slug(scenario)}: wrote the comparison strip")
    return DemoResult(runs, comparisons)


def _run(env, index: int, name: str, scenario: str, max_steps: int, config: dict) -> DemoRun:
    from crowdnav.policies import make_policy

    from .episode import rollout

    t0 = time.perf_counter()
    record = rollout(env, make_policy(name, **config), index, max_steps=max_steps)
    seconds = time.perf_counter() - t0
    return DemoRun(name, scenario, record, episode_metrics(record), {}, seconds)


def _write(run: DemoRun, stem: Path, panels: int) -> None:
    from crowdnav.viz.animation import write_gif, write_mp4
    from crowdnav.viz.snapshots import snapshot_strip

    files = run.files
    files["record"] = run.record.save(stem.with_suffix(".json"))
    files["gif"] = write_gif(run.record, stem.with_suffix(".gif"))
    mp4 = write_mp4(run.record, stem.with_suffix(".mp4"))
    if mp4 is not None:
        files["mp4"] = mp4
    files["snapshots"] = snapshot_strip(run.record, stem.with_name(stem.name + "_snapshots.png"),
                                        panels=panels)
    files["replay"] = _write_replay(run.record, stem.with_suffix(".html"))


def _write_replay(record: EpisodeRecord, path: Path) -> Path:
    """The HTML replay of `record` (`crowdnav.viz.replay.write_replay`)."""
    return Path(write_replay(record, path))


def metrics_table(runs: Sequence[DemoRun]) -> str:
    """The runs' metrics as a fixed-width text table (one row per run)."""
    head = ("policy", "scenario", "success", "nav. time", "collisions", "min. dist.",
            "decision")
    rows = [head, ("", "", "", "(s)", "(steps)", "(m)", "(ms, median)")]
    for run in runs:
        m = run.metrics
        nav = "-" if m.navigation_time is None else f"{m.navigation_time:.2f}"
        dist = "-" if not np.isfinite(m.min_surface_distance) else f"{m.min_surface_distance:.2f}"
        ms = run.median_decision_ms
        rows.append((run.policy, _slug(run.scenario), "yes" if m.success else "no", nav,
                     str(m.collision_steps), dist, "-" if ms is None else f"{ms:.1f}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    line = lambda r: "  ".join(c.ljust(w) if i < 2 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True)))
    return "\n".join(line(r) for r in rows)


def describe_files(result: DemoResult) -> str:
    """What each run is, in the user's words, and the files written for it."""
    lines = []
    for run in result.runs:
        lines.append(style.run_title(run.record.meta, run.record.n_humans))
        lines += [f"  {kind:10s} {path}" for kind, path in run.files.items()]
    for scenario, path in result.comparisons.items():
        lines.append(f"{_slug(scenario)}, the policies side by side")
        lines.append(f"  {'comparison':10s} {path}")
    return "\n".join(lines)
