"""Statistics, tables and plots on synthetic rows with known outcomes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from crowdnav.experiments import statistics
from crowdnav.experiments.tables import JSON_KEYS, render, summary_rows
from scipy import stats


def test_mann_whitney_matches_scipys_documented_example():
    # scipy.stats.mannwhitneyu's documentation: U1 = 17 and exact p = 0.1111
    males, females = np.array([19, 22, 16, 29, 24.0]), np.array([20, 11, 17, 12.0])
    u, p = statistics.mann_whitney(males, females)
    assert u == 17.0 and p == pytest.approx(0.1111, abs=1e-4)


def test_shapiro_wilk_tells_normal_from_skewed_and_handles_constants():
    normal = stats.norm.ppf((np.arange(1, 501) - 0.5) / 500)  # exact normal quantiles
    skewed = np.random.default_rng(0).exponential(size=500)
    _, p_normal = statistics.shapiro_wilk(normal)
    _, p_skewed = statistics.shapiro_wilk(skewed)
    assert p_normal > 0.5 and p_skewed < 1e-10
    assert statistics.shapiro_wilk(skewed) == tuple(stats.shapiro(skewed))
    assert statistics.shapiro_wilk(np.zeros(50)) == (1.0, 1.0)
    assert np.isnan(statistics.shapiro_wilk(np.zeros(2))[1])


def _row(policy, scenario, success, nav, steps, coll, frozen, sim="orca", humans=3):
    return {"policy": policy, "sim": sim, "humans": humans, "family": "doorway",
            "split": "test", "scenario": scenario, "status": "ok", "success": int(success),
            "navigation_time": nav if success else None, "total_steps": steps,
            "collision_steps": coll, "wall_contact_steps": 0, "frozen_steps": frozen,
            "min_surface_distance": 0.1, "path_length": 3.0, "time_too_close": 0.0,
            "mean_path_deviation": 0.0, "decision_ms_p50": 1.0, "decision_ms_p95": 2.0}


def _rows(rng, shift):
    rows = []
    for s in range(200):
        rows.append(_row("sicnav-p", s, True, 4.0 + rng.random(), 20, 0, int(rng.random() < .2)))
        rows.append(_row("sicnav-np", s, True, 4.0 + rng.random(), 20, 0, int(rng.random() < .2)))
        ok = s % 10 != 0
        rows.append(_row("dwa", s, ok, 4.0 + shift + rng.random(), 40, 1, 10))
    return rows


def test_appendix_finds_the_shift_it_was_given_and_not_the_one_it_was_not():
    tests = statistics.appendix(_rows(np.random.default_rng(1), shift=3.0), time_limit=90.0)
    mw = {(r["policy"], r["versus"], r["metric"]): r for r in tests["mann_whitney"]}
    assert mw[("sicnav-p", "sicnav-np", "nav_time")]["p_value"] > 0.01  # same distribution
    assert mw[("sicnav-p", "dwa", "nav_time")]["p_value"] < 1e-30  # shifted by 3 s
    assert mw[("sicnav-np", "dwa", "frozen_freq")]["p_value"] < 1e-30
    # U of sicnav-p vs dwa on nav time: dwa is slower in every pair -> U = 0
    assert mw[("sicnav-p", "dwa", "nav_time")]["statistic"] == 0.0
    # a failed episode counts with the time limit
    samples = statistics.samples(_rows(np.random.default_rng(1), 3.0), 90.0)
    setting = ("doorway", "test", "orca")
    assert samples[(setting, 3, "dwa")]["nav_time"][0] == 90.0
    assert samples[(setting, 3, "dwa")]["collision_freq"][0] == pytest.approx(1 / 40)
    sw = [r for r in tests["shapiro"] if r["policy"] == "dwa" and r["metric"] == "frozen_freq"]
    assert sw[0]["p_value"] == 1.0  # constant 10/40
    text = statistics.render_markdown(tests)
    assert "Mann-Whitney U, SICNav-p vs. others" in text and "| DWA | Nav. Time |" in text
    # scipy agrees on the stored samples
    a, b = samples[(setting, 3, "sicnav-p")]["nav_time"], samples[(setting, 3, "dwa")]["nav_time"]
    assert mw[("sicnav-p", "dwa", "nav_time")]["p_value"] == stats.mannwhitneyu(a, b).pvalue


def test_tables_pool_steps_and_average_time_over_successes():
    rows = [_row("dwa", 0, True, 4.0, 10, 1, 2), _row("dwa", 1, False, None, 30, 0, 28),
            {**_row("dwa", 2, True, 9.0, 10, 0, 0), "status": "error"}]
    (s,) = summary_rows(rows)
    assert s["episodes"] == 2 and s["errors"] == 1
    assert s["success_rate"] == 0.5 and s["nav_time"] == 4.0
    assert s["nav_time_all"] is None  # needs the time limit
    (t,) = summary_rows(rows, time_limit=90.0)  # the original's: a failure at the limit
    assert t["nav_time_all"] == (4.0 + 90.0) / 2 and t["nav_time"] == 4.0
    assert s["collision_freq"] == pytest.approx(1 / 40) and s["frozen_freq"] == 30 / 40
    # the original code's definition: the mean of the episodes' own ratios
    assert s["frozen_freq_mean"] == pytest.approx((2 / 10 + 28 / 30) / 2)
    assert s["collision_freq_mean"] == pytest.approx((1 / 10 + 0 / 30) / 2)
    out = json.loads(render([s], "json"))
    assert list(out[0]) == list(JSON_KEYS)
    assert "| DWA | 3 | 2 | 0.50 | 4.00 |" in render([s], "markdown")
    assert render([s], "csv").splitlines()[0].startswith("policy,sim,humans")
    assert "\\begin{tabular}" in render([s], "latex")
    with pytest.raises(ValueError, match="format must be one of .* got 'xml'"):
        render([s], "xml")


def test_plots_are_written(tmp_path):
    from crowdnav.experiments.plots import box_plots, decision_time_plot

    rows = _rows(np.random.default_rng(2), 1.0)
    files = box_plots(rows, tmp_path, 90.0) + decision_time_plot(rows, tmp_path)
    assert sorted(p.rsplit("/", 1)[1] for p in files) == [
        "boxplots_doorway_test_orca.png", "boxplots_doorway_test_orca.svg",
        "decision_time.png", "decision_time.svg"]
    import matplotlib.image as mpimg

    image = mpimg.imread(tmp_path / "boxplots_doorway_test_orca.png")
    assert image.shape[0] > 200 and len(np.unique(image.reshape(-1, image.shape[-1]),
                                                  axis=0)) > 10
    # the same rows again give the same bytes (plots are kept in version control)
    again = box_plots(rows, tmp_path / "again", 90.0) + decision_time_plot(rows,
                                                                          tmp_path / "again")
    for first, second in zip(files, again, strict=True):
        assert Path(first).read_bytes() == Path(second).read_bytes(), first


def test_settings_are_never_pooled():
    """Rows of two families (or splits) give separate samples, tables and tests."""
    rows = [_row("dwa", s, True, 4.0, 20, 0, 1) for s in range(5)]
    rows += [{**_row("dwa", s, True, 9.0, 20, 0, 1), "family": "doorway-headon"} for s in range(5)]
    data = statistics.samples(rows, 90.0)
    assert set(data) == {(("doorway", "test", "orca"), 3, "dwa"),
                         (("doorway-headon", "test", "orca"), 3, "dwa")}
    table = summary_rows(rows)
    assert [(t["family"], t["nav_time"]) for t in table] == [("doorway", 4.0),
                                                            ("doorway-headon", 9.0)]
