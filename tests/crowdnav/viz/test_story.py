"""Panel titles and captions say what happens, in words, from the record alone."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.sim.record import EpisodeRecord
from crowdnav.viz.story import activity, clock, describe_state, find_doors, format_time

from .records import STORY, synthetic_record


def test_every_state_of_the_synthetic_episode_is_told():
    rec = synthetic_record()
    assert [describe_state(rec, k) for k in range(rec.n_steps + 1)] == STORY


def test_the_head_start_is_named_as_such_with_negative_times():
    rec = synthetic_record()
    assert clock(rec, 0) == "humans' head start, t = -1.0 s"
    assert clock(rec, 2) == "t = 0.0 s"
    assert "clock starts" in activity(rec, 1)
    assert [format_time(t) for t in (2.0, 2.25, -1.5, 0.0)] == ["2.0", "2.25", "-1.5", "0.0"]


def test_no_solver_internals_in_the_words():
    rec = EpisodeRecord.load("docs/example_episode_record.json")
    for k in range(rec.n_steps + 1):
        text = describe_state(rec, k)
        assert text.startswith(("t = ", "humans' head start, t = -")), text
        for internal in ("solver", "branch", "fallback", "warm_start"):
            assert internal not in text


def test_the_doorway_door_is_found_from_its_walls():
    rec = EpisodeRecord.load("docs/example_episode_record.json")
    (centre, normal), = find_doors(rec.obstacles)
    np.testing.assert_allclose(centre, [0.0, 0.0])
    assert abs(normal @ [1.0, 0.0]) < 1e-12
    # Parallel side walls are not a door; no walls, no door.
    assert find_doors(rec.obstacles[:2]) == []
    assert find_doors(np.zeros((0, 2, 2))) == []


def test_a_state_outside_the_record_is_refused():
    with pytest.raises(IndexError, match=r"state index must be in \[0, 6\], got -1"):
        describe_state(synthetic_record(), -1)


def test_a_record_without_humans_is_told_and_drawn(tmp_path):
    from crowdnav.viz import snapshot_strip, write_gif

    data = synthetic_record().to_dict()
    data["humans"] = {"radii": [], "positions": [[] for _ in range(7)],
                      "velocities": [[] for _ in range(7)]}
    data.pop("predictions")
    rec = EpisodeRecord.from_dict(data)
    assert describe_state(rec, 4) == "t = 1.0 s: stands still at the door"
    assert describe_state(rec, 6) == "t = 2.0 s: reaches the goal"
    assert snapshot_strip(rec, tmp_path / "s.png").stat().st_size > 0
    assert write_gif(rec, tmp_path / "a.gif").stat().st_size > 0
