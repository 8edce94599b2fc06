"""`crowdnav demo --quick` end to end: the runs, their files, the table, the progress lines."""

from __future__ import annotations

import io

import numpy as np
import pytest
from crowdnav.cli import main
from crowdnav.experiments import demo
from crowdnav.sim.record import EpisodeRecord
from crowdnav.viz import style
from PIL import Image

from ..viz.images import pixels_near


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    progress = io.StringIO()
    result = demo.run_demo(out, quick=True, progress=progress)
    return out, result, progress.getvalue()


def test_quick_demo_runs_both_planners_on_the_fig6_scene(quick):
    out, result, _ = quick
    runs = result.runs
    assert [(r.policy, r.scenario) for r in runs] == [
        ("sicnav-p", "doorway-blocked"), ("mpc-cvmm", "doorway-blocked")]
    for run in runs:
        assert 1 <= run.record.robot_steps <= demo.QUICK_MAX_STEPS
        assert run.record.meta["policy"] == run.policy
        assert run.record.meta["scenario"] == "doorway-blocked"
        assert run.record.plans is not None and run.record.predictions is not None


def test_quick_demo_writes_every_file_of_every_run(quick):
    out, result, _ = quick
    assert result.comparisons == {"doorway-blocked": out / "doorway-blocked_comparison.png"}
    both = np.asarray(Image.open(result.comparisons["doorway-blocked"]).convert("RGB"))
    one = np.asarray(Image.open(result.runs[0].files["snapshots"]).convert("RGB"))
    assert both.shape[0] > 1.7 * one.shape[0]  # two rows of panels
    for run in result.runs:
        stem = out / f"doorway-blocked_{run.policy}"
        expected = {"record": stem.with_suffix(".json"), "gif": stem.with_suffix(".gif"),
                    "snapshots": out / f"{stem.name}_snapshots.png",
                    "replay": stem.with_suffix(".html")}
        for kind, path in expected.items():
            assert run.files[kind] == path and path.stat().st_size > 0, kind
        assert set(run.files) - set(expected) <= {"mp4"}
        assert ("mp4" in run.files) == demo_mp4_available()
        assert "<canvas" in run.files["replay"].read_text()
        saved = EpisodeRecord.load(run.files["record"])
        assert saved.equals(run.record)
        gif = Image.open(run.files["gif"])
        assert gif.n_frames == saved.n_steps + 1
        gif.seek(gif.n_frames // 2)
        frame = np.asarray(gif.convert("RGB"))
        assert pixels_near(frame, style.ROBOT) > 50 and pixels_near(frame, style.HUMAN) > 50
        strip = np.asarray(Image.open(run.files["snapshots"]).convert("RGB"))
        assert pixels_near(strip, style.PLAN) > 50 and pixels_near(strip, style.PREDICTION) > 50


def demo_mp4_available() -> bool:
    from crowdnav.viz.animation import mp4_available

    return mp4_available()


def test_progress_lines_name_the_compile_before_the_first_planner_run(quick):
    _, _, text = quick
    lines = text.splitlines()
    assert lines[0] == f"[1/2] sicnav-p on doorway-blocked: {demo.COMPILE_NOTE}"
    assert lines[1].startswith("[1/2] sicnav-p on doorway-blocked: running")
    assert any(line.startswith("[2/2] mpc-cvmm on doorway-blocked: wrote") for line in lines)
    assert sum(demo.COMPILE_NOTE in line for line in lines) == 1


def test_metrics_table_has_a_row_per_run(quick):
    _, result, _ = quick
    runs = result.runs
    table = demo.metrics_table(runs).splitlines()
    assert "success" in table[0] and "min. dist." in table[0] and "decision" in table[0]
    rows = table[2:]
    assert [r.split()[0] for r in rows] == ["sicnav-p", "mpc-cvmm"]
    for row, run in zip(rows, runs, strict=True):
        cells = row.split()
        assert cells[2] == ("yes" if run.metrics.success else "no")
        assert cells[4] == str(run.metrics.collision_steps)
        assert float(cells[6]) == pytest.approx(run.median_decision_ms, abs=0.05)


def test_cli_demo_one_planner_and_the_old_gif_flag(tmp_path, capsys):
    code = main(["demo", "--quick", "--planner", "mpc-cvmm", "--max-steps", "5", "--gif",
                 "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "--gif is no longer needed" in captured.err
    assert "mpc-cvmm  doorway-blocked" in captured.out
    assert "MPC-CVMM (constant-velocity predictions)" in captured.out
    record = EpisodeRecord.load(tmp_path / "doorway-blocked_mpc-cvmm.json")
    assert record.robot_steps == 5
    assert Image.open(tmp_path / "doorway-blocked_mpc-cvmm.gif").n_frames == record.n_steps + 1
    assert not list(tmp_path.glob("*sicnav*"))
    assert not list(tmp_path.glob("*comparison*"))  # one policy: nothing to compare


@pytest.mark.parametrize("kwargs, message", [
    ({"policies": ["fly"]}, "policy must be one of"),
    ({"scenarios": ["999"]}, r"index must be in \[0, 500\)"),
    ({"scenarios": ["nope"]}, "unknown scenario set 'nope'"),
    ({"scenarios": [3]}, "scenario must be a scenario set name or a doorway test index"),
    ({"max_steps": 0}, "max_steps must be an integer >= 1, got 0"),
    ({"panels": 0}, "panels must be an integer >= 1, got 0"),
])
def test_bad_arguments_are_refused_before_anything_is_written(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        demo.run_demo(tmp_path / "out", progress=None, **kwargs)
    assert not (tmp_path / "out").exists()
