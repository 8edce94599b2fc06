"""Animations: one GIF frame per recorded state, real-time durations, content drawn, the
humans' head start shown as such."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.sim.record import EpisodeRecord
from crowdnav.viz import animation, style
from PIL import Image

from .images import distinct_colours, pixels_near
from .records import DT, HEAD_START, synthetic_record


def _gif_frames(path):
    image = Image.open(path)
    frames, durations = [], []
    for k in range(image.n_frames):
        image.seek(k)
        durations.append(image.info["duration"])
        frames.append(np.asarray(image.convert("RGB")))
    return frames, durations


def test_gif_has_one_frame_per_state_at_the_record_dt(tmp_path):
    rec = synthetic_record()
    path = animation.write_gif(rec, tmp_path / "a.gif")
    frames, durations = _gif_frames(path)
    assert len(frames) == rec.n_steps + 1
    assert durations[:-1] == [DT * 1000] * rec.n_steps
    assert durations[-1] == animation.HOLD_LAST * 1000
    for k, frame in enumerate(frames):
        assert distinct_colours(frame) > 30, k
        assert pixels_near(frame, style.ROBOT) > 50, k
        assert pixels_near(frame, style.HUMAN) > 50, k
    # Plans and predictions appear exactly where the record has them (counted beyond the
    # first frame's, a head-start frame whose only blue and green are the legend's).
    for colour in (style.PLAN, style.PREDICTION):
        legend = pixels_near(frames[0], colour)
        drawn = [pixels_near(f, colour) - legend > 10 for f in frames]
        assert drawn == [HEAD_START <= k < rec.n_steps for k in range(len(frames))], colour
    # The head start is marked (its own text colour) before the robot's clock starts.
    marked = [pixels_near(f, style.HEAD_START, 30) > 30 for f in frames]
    assert marked == [k < HEAD_START for k in range(len(frames))]
    assert all(np.any(a != b) for a, b in zip(frames, frames[1:], strict=False))


def test_the_example_record_animates(tmp_path):
    rec = EpisodeRecord.load("docs/example_episode_record.json")
    frames, durations = _gif_frames(animation.write_gif(rec, tmp_path / "example.gif"))
    assert len(frames) == rec.n_steps + 1 == 26
    assert durations[0] == rec.dt * 1000
    assert pixels_near(frames[-1], style.ROBOT) > 50


def test_mp4_is_skipped_without_imageio_ffmpeg(tmp_path, monkeypatch):
    monkeypatch.setattr(animation, "mp4_available", lambda: False)
    assert animation.write_mp4(synthetic_record(), tmp_path / "a.mp4") is None
    assert not (tmp_path / "a.mp4").exists()


def test_mp4_where_imageio_ffmpeg_is_installed(tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg is optional (MP4 only)")
    path = animation.write_mp4(synthetic_record(), tmp_path / "a.mp4")
    assert path.stat().st_size > 1000
