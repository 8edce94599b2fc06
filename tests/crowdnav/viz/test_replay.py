"""`write_replay` without a browser: the embedded data, self-containment, bad inputs, the CLI."""

from __future__ import annotations

import json
import re

import pytest
from crowdnav.cli import main
from crowdnav.sim.record import EpisodeRecord, RecordError
from crowdnav.viz.replay import embedded_record, replay_html, write_replay

from .conftest import EXAMPLE


def test_embedded_json_round_trips_to_the_record(annotated_record, tmp_path):
    path = write_replay(annotated_record, tmp_path / "r.html")
    data = embedded_record(path.read_text())
    assert data == json.loads(annotated_record.to_json())
    assert EpisodeRecord.from_dict(data).equals(annotated_record)


def test_dict_input_gives_the_same_page_as_the_record(example_record):
    assert replay_html(example_record.to_dict()) == replay_html(example_record)


def test_page_is_self_contained(annotated_record):
    page = replay_html(annotated_record)
    assert "http://" not in page and "https://" not in page
    # no external scripts, styles, images or imports of any scheme
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<img|@import|url\(|fetch\(", page)
    assert page.count("<canvas") == 1
    for control in ('id="play"', 'id="slider"', 'id="speed"', 'id="show-plans"',
                    'id="show-predictions"', 'id="legend"', 'id="clock"'):
        assert control in page, control


def test_text_from_the_record_cannot_close_the_script_or_inject_markup(example_record):
    data = example_record.to_dict()
    data["meta"] = {"scenario": "</script><script>alert(1)</script>"}
    page = replay_html(data, title="<b>bold</b> & __DATA__")
    assert page.count("</script>") == 2  # the data block's and the program's, no third
    assert "<b>bold</b>" not in page and "&lt;b&gt;bold&lt;/b&gt; &amp; __DATA__" in page
    assert embedded_record(page)["meta"] == data["meta"]


def test_default_title_names_the_scenario(example_record):
    assert "<title>Episode replay: doorway-n3-seed1000</title>" in replay_html(example_record)


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("robot"), "missing key 'robot'"),
    (lambda d: d.update(dt=-1.0), "dt must be > 0"),
    (lambda d: d.update(extra=1), "unknown record keys"),
    (lambda d: d.update(plans=[None] * 3), "plans must have one entry per step (25), got 3"),
    (lambda d: d.update(plans=[[1.0, 2.0]] + [None] * 24), "plans[0] must be H x 2"),
    (lambda d: d.update(predictions=[[[[0.0, 0.0]]]] + [None] * 24),
     "predictions[0] must be N x H x 2 with N = 3"),
])
def test_malformed_records_raise_naming_the_problem(example_record, mutate, message, tmp_path):
    data = example_record.to_dict()
    mutate(data)
    with pytest.raises(RecordError) as info:
        write_replay(data, tmp_path / "r.html")
    assert message in str(info.value)
    assert not (tmp_path / "r.html").exists()


def test_other_inputs_are_refused(example_record, tmp_path):
    with pytest.raises(TypeError, match="EpisodeRecord or its dict form, got str"):
        write_replay(str(EXAMPLE), tmp_path / "r.html")
    with pytest.raises(TypeError, match="title must be a string or None, got int"):
        write_replay(example_record, tmp_path / "r.html", title=3)
    with pytest.raises(IsADirectoryError, match="is a directory"):
        write_replay(example_record, tmp_path)


def test_parent_folders_are_created(example_record, tmp_path):
    path = write_replay(example_record, tmp_path / "a" / "b" / "r.html")
    assert path.is_file()


def test_cli_writes_the_replay(tmp_path, capsys):
    out = tmp_path / "replay.html"
    assert main(["replay", str(EXAMPLE), "--out", str(out), "--title", "doorway"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {"file": str(out), "states": 26, "head_start_steps": 10, "plans": False,
                       "predictions": False}
    page = out.read_text()
    assert "<title>doorway</title>" in page
    assert embedded_record(page) == json.loads(EXAMPLE.read_text())
