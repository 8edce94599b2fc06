"""The `crowdnav` command line (simulator subcommands)."""

from __future__ import annotations

import json

from crowdnav.cli import main


def test_export_then_metrics_round_trip(tmp_path, capsys):
    out = tmp_path / "episode.json"
    assert main(["export", str(out), "--humans", "3", "--scenario", "2"]) == 0
    exported = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert exported["steps"] > 0 and out.exists()
    assert main(["metrics", str(out), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert metrics["total_steps"] == exported["steps"]
    assert isinstance(metrics["success"], bool)


def test_scenarios_list_and_save(tmp_path, capsys):
    assert main(["scenarios", "list"]) == 0
    names = capsys.readouterr().out.split()
    assert names
    out = tmp_path / "set.json"
    assert main(["scenarios", "save", names[0], str(out)]) == 0
    assert json.loads(out.read_text())


def test_bad_input_exits_2(tmp_path, capsys):
    assert main(["metrics", str(tmp_path / "missing.json")]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["scenarios", "save"]) == 2
