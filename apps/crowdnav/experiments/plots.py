"""Figures from a result store (matplotlib, PNG and SVG; ``crowdnav plots``): box plots of the
per-episode metrics per policy, and decision time against the number of humans."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .statistics import METRIC_LABELS, METRICS, samples, setting_label
from .tables import POLICY_LABELS, policy_order


def _figure(**kw):
    """A figure without pyplot (no backend switch, no global state)."""
    from matplotlib.figure import Figure

    return Figure(**kw)


def _save(fig, out: Path, stem: str) -> list[str]:
    """PNG and SVG, byte-identical for the same figure (no date, fixed SVG ids), so that
    regenerated plots change in version control only when the data do."""
    from matplotlib import rc_context

    paths = []
    for ext in ("png", "svg"):
        path = out / f"{stem}.{ext}"
        with rc_context({"svg.hashsalt": stem}):
            fig.savefig(path, dpi=130, bbox_inches="tight", metadata={"Date": None}
                        if ext == "svg" else None)
        paths.append(str(path))
    return paths


def box_plots(rows: Iterable[Mapping[str, Any]], out_dir: str | Path,
              time_limit: float) -> list[str]:
    """One figure per setting (family, split, simulator): a row of panels per N, one panel per
    metric, a box per policy (the per-episode values of `crowdnav.experiments.statistics`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = samples(rows, time_limit)
    files = []
    for setting in sorted({k[0] for k in data}):
        ns = sorted({k[1] for k in data if k[0] == setting})
        fig = _figure(figsize=(4.2 * len(METRICS), 3.2 * len(ns)))
        axes = fig.subplots(len(ns), len(METRICS), squeeze=False)
        for i, n in enumerate(ns):
            policies = sorted({k[2] for k in data if k[:2] == (setting, n)}, key=policy_order)
            for j, m in enumerate(METRICS):
                ax = axes[i, j]
                ax.boxplot([data[(setting, n, p)][m] for p in policies], showfliers=True,
                           flierprops={"markersize": 2})
                ax.set_xticks(range(1, len(policies) + 1),
                              [POLICY_LABELS.get(p, p) for p in policies], rotation=35,
                              ha="right", fontsize=8)
                ax.set_title(f"{METRIC_LABELS[m]}, N = {n}", fontsize=10)
                ax.grid(axis="y", alpha=0.3)
        fig.suptitle(f"Per-episode metrics, {setting_label(setting)}")
        fig.tight_layout()
        files += _save(fig, out, "boxplots_" + "_".join(setting))
    return files


def decision_time_plot(rows: Iterable[Mapping[str, Any]], out_dir: str | Path) -> list[str]:
    """Against N, one line per policy, every family and simulator of the rows together: the
    median over episodes of each episode's median decision time (solid) and the 95th percentile
    over episodes of each episode's p95 (dashed, the slow tail); log scale."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    by: dict[str, dict[int, list[tuple[float, float]]]] = {}
    for r in rows:
        if r["status"] == "ok" and r["decision_ms_p50"] is not None:
            by.setdefault(r["policy"], {}).setdefault(r["humans"], []).append(
                (r["decision_ms_p50"], r["decision_ms_p95"]))
    fig = _figure(figsize=(6, 4))
    ax = fig.subplots()
    for k, policy in enumerate(sorted(by, key=policy_order)):
        ns = sorted(by[policy])
        med = [np.median([a for a, _ in by[policy][n]]) for n in ns]
        p95 = [np.percentile([b for _, b in by[policy][n]], 95) for n in ns]
        colour = f"C{k % 10}"
        ax.plot(ns, med, "o-", color=colour, label=POLICY_LABELS.get(policy, policy))
        ax.plot(ns, p95, "x--", color=colour, alpha=0.7)
    ax.set_yscale("log")
    ax.set_xlabel("number of humans N")
    ax.set_ylabel("decision time per step (ms)")
    ax.set_title("Decision time over episodes: median of medians (solid),\n"
                 "95th percentile of p95s (dashed)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out, "decision_time")
