"""The README snippet runs, and the shipped example record is valid and current."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
from crowdnav.experiments import export_episode
from crowdnav.sim import EpisodeRecord, episode_metrics

REPO = Path(__file__).resolve().parents[3]


def test_readme_simulator_snippet_runs():
    text = (REPO / "README.md").read_text()
    section = text[text.index("## Simulator") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["terminated"] and not namespace["truncated"]


def test_example_record_loads_and_is_reproduced(tmp_path):
    path = REPO / "docs" / "example_episode_record.json"
    data = json.loads(path.read_text())
    assert {"dt", "robot", "humans", "obstacles"} <= set(data)
    shipped = EpisodeRecord.from_dict(data)
    metrics = episode_metrics(shipped)
    assert metrics.success and metrics.total_steps == shipped.robot_steps
    meta = shipped.meta
    fresh = export_episode(
        tmp_path / "again.json", family=meta["family"], humans=shipped.n_humans,
        human_model=meta["human_model"], split=meta["split"], scenario=meta["scenario_index"],
        policy="go_straight",
    )  # fmt: skip
    np.testing.assert_array_equal(fresh.robot_positions, shipped.robot_positions)
    np.testing.assert_array_equal(fresh.human_positions, shipped.human_positions)
