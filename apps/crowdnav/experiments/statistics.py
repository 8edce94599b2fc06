"""The paper's appendix (Tables III-VIII) from a result store: Shapiro-Wilk normality tests
per metric, policy and N, and two-sided Mann-Whitney U tests of SICNav-p vs SICNav-np and of
each SICNav variant vs each baseline (scipy), per simulator (``crowdnav stats``).

Per-episode samples (one value per scenario, as the paper tests over its 500 scenarios):

- navigation time: the arrival time, or the time limit for an episode that did not arrive
  (a censored value; leaving failures out would hide them);
- collision / frozen frequency: the episode's fraction of robot steps in collision / frozen.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

from .tables import POLICY_LABELS, SIM_LABELS, policy_order, step_fraction

METRICS = ("nav_time", "collision_freq", "frozen_freq")
METRIC_LABELS = {"nav_time": "Nav. Time", "collision_freq": "Coll. Freq.",
                 "frozen_freq": "Frozen Freq."}
OURS = ("sicnav-p", "sicnav-np")


def episode_samples(row: Mapping[str, Any], time_limit: float) -> dict[str, float]:
    """The three per-episode values of a stored row (see the module docstring)."""
    nav = row["navigation_time"] if row["success"] else time_limit
    return {"nav_time": float(nav), "collision_freq": step_fraction(row, "collision_steps"),
            "frozen_freq": step_fraction(row, "frozen_steps")}


Setting = tuple[str, str, str]
"""(family, split, sim): samples of different settings are never pooled."""


def setting_of(row: Mapping[str, Any]) -> Setting:
    return (row["family"], row["split"], row["sim"])


def setting_label(setting: Setting) -> str:
    family, split, sim = setting
    return f"{family} {split}, {SIM_LABELS.get(sim, sim)}"


def samples(rows: Iterable[Mapping[str, Any]], time_limit: float) -> dict[tuple, dict]:
    """(setting, humans, policy) -> metric -> array over the episodes, ordered by scenario
    (`setting_of`: family, split and simulator)."""
    out: dict[tuple, dict[str, list]] = {}
    for row in sorted((r for r in rows if r["status"] == "ok"),
                      key=lambda r: (setting_of(r), r["humans"], r["policy"], r["scenario"])):
        values = episode_samples(row, time_limit)
        group = out.setdefault((setting_of(row), row["humans"], row["policy"]),
                               {m: [] for m in METRICS})
        for m in METRICS:
            group[m].append(values[m])
    return {k: {m: np.array(v) for m, v in g.items()} for k, g in out.items()}


def shapiro_wilk(x: np.ndarray) -> tuple[float, float]:
    """(statistic, p-value); a constant sample is reported as (1.0, 1.0), scipy's own value
    for it, without its warning."""
    if x.size < 3:
        return (math.nan, math.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.shapiro(x)
    return float(res.statistic), float(res.pvalue)


def mann_whitney(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Two-sided Mann-Whitney U: (U statistic of `a`, p-value); NaN for an empty sample."""
    if a.size == 0 or b.size == 0:
        return (math.nan, math.nan)
    res = stats.mannwhitneyu(a, b, alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def appendix(rows: Iterable[Mapping[str, Any]], time_limit: float) -> dict[str, list[dict]]:
    """All tests as flat records: ``{"shapiro": [...], "mann_whitney": [...]}``."""
    data = samples(rows, time_limit)
    shapiro = []
    for (setting, n, policy), metrics in sorted(
            data.items(), key=lambda kv: (kv[0][0], kv[0][1], policy_order(kv[0][2]))):
        for m in METRICS:
            w, p = shapiro_wilk(metrics[m])
            shapiro.append({**_setting_fields(setting), "humans": n, "policy": policy,
                            "metric": m, "episodes": int(metrics[m].size), "statistic": w,
                            "p_value": p})
    pairs = []
    policies = sorted({k[2] for k in data}, key=policy_order)
    if "sicnav-p" in policies and "sicnav-np" in policies:
        pairs.append(("sicnav-p", "sicnav-np"))
    pairs += [(ours, other) for ours in OURS if ours in policies
              for other in policies if other not in OURS]
    mw = []
    for setting, n in sorted({(k[0], k[1]) for k in data}):
        for a, b in pairs:
            if (setting, n, a) not in data or (setting, n, b) not in data:
                continue
            for m in METRICS:
                u, p = mann_whitney(data[(setting, n, a)][m], data[(setting, n, b)][m])
                mw.append({**_setting_fields(setting), "humans": n, "policy": a, "versus": b,
                           "metric": m, "statistic": u, "p_value": p})
    return {"shapiro": shapiro, "mann_whitney": mw}


def _setting_fields(setting: Setting) -> dict[str, str]:
    return dict(zip(("family", "split", "sim"), setting, strict=True))


def _p(p: float) -> str:
    if math.isnan(p):
        return "-"
    return f"{p:.2e}" if p < 1e-3 else f"{p:.3f}"


def render_markdown(tests: Mapping[str, Sequence[Mapping[str, Any]]]) -> str:
    """The appendix in the paper's layout: per simulator, a Shapiro-Wilk table (policy rows,
    one p-value column per metric, N blocks), then one Mann-Whitney table per pair group
    (metric rows, statistic and p-value per N)."""
    parts = []
    for setting in sorted({setting_of(r) for r in tests["shapiro"]}):
        label = setting_label(setting)
        rows = [r for r in tests["shapiro"] if setting_of(r) == setting]
        lines = [f"### Shapiro-Wilk normality test, {label} (p-values)", "",
                 "| N | Approach | " + " | ".join(METRIC_LABELS[m] for m in METRICS) + " |",
                 "|---|---|" + "---|" * len(METRICS)]
        keys = []
        for r in rows:
            if (r["humans"], r["policy"]) not in keys:
                keys.append((r["humans"], r["policy"]))
        for n, policy in keys:
            ps = {r["metric"]: r["p_value"] for r in rows
                  if r["humans"] == n and r["policy"] == policy}
            lines.append(f"| {n} | {POLICY_LABELS.get(policy, policy)} | "
                         + " | ".join(_p(ps[m]) for m in METRICS) + " |")
        parts.append("\n".join(lines))
        mw = [r for r in tests["mann_whitney"] if setting_of(r) == setting]
        ns = sorted({r["humans"] for r in mw})
        for ours in OURS:
            versus = [v for v in dict.fromkeys(r["versus"] for r in mw if r["policy"] == ours)]
            if not versus:
                continue
            head = " | ".join(f"Stat. (N={n}) | p (N={n})" for n in ns)
            lines = [f"### Mann-Whitney U, {POLICY_LABELS[ours]} vs. others, {label}", "",
                     f"| Versus | Metric | {head} |", "|---|---|" + "---|" * (2 * len(ns))]
            for other in versus:
                for m in METRICS:
                    cells = []
                    for n in ns:
                        hit = [r for r in mw if r["policy"] == ours and r["versus"] == other
                               and r["humans"] == n and r["metric"] == m]
                        cells += ([f"{hit[0]['statistic']:.1f}", _p(hit[0]["p_value"])]
                                  if hit else ["-", "-"])
                    lines.append(f"| {POLICY_LABELS.get(other, other)} | {METRIC_LABELS[m]} | "
                                 + " | ".join(cells) + " |")
            parts.append("\n".join(lines))
    return "\n\n".join(parts) + "\n"
