"""The paper-style snapshot strip: panel choice, one legend, titles in words, pixels drawn."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.sim.record import EpisodeRecord
from crowdnav.viz import style
from crowdnav.viz.snapshots import (
    choose_snapshots,
    comparison_figure,
    comparison_strips,
    snapshot_figure,
    snapshot_strip,
)
from PIL import Image

from .images import distinct_colours, pixels_near
from .records import HEAD_START, synthetic_record


def test_snapshots_span_the_robot_clock_and_catch_the_closest_approach():
    rec = synthetic_record()
    assert choose_snapshots(rec, 3) == [HEAD_START, 5, rec.n_steps]  # closest approach at 5
    assert choose_snapshots(rec, 1) == [HEAD_START]
    assert choose_snapshots(rec, 50) == list(range(HEAD_START, rec.n_steps + 1))
    with pytest.raises(ValueError, match="panels must be an integer >= 1, got 0"):
        choose_snapshots(rec, 0)


def test_the_strip_has_one_legend_and_titles_in_words(tmp_path):
    rec = synthetic_record()
    fig = snapshot_figure(rec, states=[2, 4, 5, 6])
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    titles = [" ".join(ax.get_title(loc="left").split()) for ax in fig.axes]
    assert titles == ["t = 0.0 s: sets off for the goal; human 1 is in the door",
                      "t = 1.0 s: waits for human 1 at the door",
                      "t = 1.5 s: human 1 makes way at the door", "t = 2.0 s: reaches the goal"]
    suptitle = " ".join(fig._suptitle.get_text().split())
    assert suptitle == style.run_title(rec.meta, rec.n_humans)
    assert "SICNav-p" in suptitle and "Fig. 6" in suptitle
    path = snapshot_strip(rec, tmp_path / "strip.png", states=[2, 4, 5, 6])
    image = np.asarray(Image.open(path).convert("RGB"))
    for colour in (style.ROBOT, style.HUMAN, style.PLAN, style.PREDICTION, style.GOAL):
        assert pixels_near(image, colour) > 20, colour


def test_panels_fill_the_strip(tmp_path):
    """Little white space: the panels' width follows the scene's aspect ratio, so the strip is
    about as wide as its panels (plus margins), not a fixed width."""
    rec = synthetic_record()
    narrow = np.asarray(Image.open(snapshot_strip(rec, tmp_path / "a.png", states=[2, 6])))
    wide = np.asarray(Image.open(snapshot_strip(rec, tmp_path / "b.png", states=[2, 3, 4, 6])))
    per_panel = (wide.shape[1] - narrow.shape[1]) / 2
    assert narrow.shape[1] < 2 * per_panel + 150  # margins < 150 px beside two panels


def test_the_example_record_makes_a_strip(tmp_path):
    rec = EpisodeRecord.load("docs/example_episode_record.json")
    path = snapshot_strip(rec, tmp_path / "nested" / "example.png", panels=4)
    image = np.asarray(Image.open(path).convert("RGB"))
    assert distinct_colours(image) > 50
    assert pixels_near(image, style.ROBOT) > 20 and pixels_near(image, style.HUMAN) > 20


def test_states_outside_the_record_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"states must be in \[0, 6\], got 9"):
        snapshot_strip(synthetic_record(), tmp_path / "x.png", states=[2, 9])
    assert not (tmp_path / "x.png").exists()


def test_comparison_stacks_one_row_per_record_with_one_legend(tmp_path):
    rec = synthetic_record()
    other = EpisodeRecord.from_dict({**rec.to_dict(), "meta": {"policy": "mpc-cvmm",
                                                               "scenario": "doorway-blocked"}})
    fig = comparison_figure([rec, other], panels=3)
    assert len(fig.axes) == 6 and len(fig.legends) == 1
    assert [t.get_text() for t in fig.texts if t is not fig._suptitle] == [
        "(a) " + style.POLICY_TITLES["sicnav-p"], "(b) " + style.POLICY_TITLES["mpc-cvmm"]]
    # The rows share one view, so that positions compare across policies.
    assert len({ax.get_xlim() + ax.get_ylim() for ax in fig.axes}) == 1
    assert comparison_strips([rec, other], tmp_path / "both.png").stat().st_size > 0
    with pytest.raises(ValueError, match="records must hold at least one EpisodeRecord"):
        comparison_strips([], tmp_path / "none.png")
