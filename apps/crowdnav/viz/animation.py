"""Animations of an `EpisodeRecord`: one frame per recorded state (the humans' head start
included, shown as such), written as a GIF (Pillow, which matplotlib ships with) and as an MP4
where `imageio-ffmpeg` is installed."""

from __future__ import annotations

import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from crowdnav.sim.record import EpisodeRecord

from . import style
from .scene import draw_scene, legend_handles, show_state, view_limits
from .story import activity, format_time

SCENE_HEIGHT = 5.6
"""Inches of scene (the width follows from the scene's aspect ratio)."""
SIDE_WIDTH = 3.3
"""Inches of the column right of the scene: title, clock, caption, legend."""
HOLD_LAST = 2.0
"""Seconds the last frame stays up before the animation loops."""


def animation_frames(record: EpisodeRecord, *, dpi: int = 100) -> Iterator[np.ndarray]:
    """RGB frames (H, W, 3) uint8, one per recorded state 0..T-1."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    limits = view_limits(record)
    width = SCENE_HEIGHT * (limits[1] - limits[0]) / (limits[3] - limits[2])
    left, gap, top, bottom = 0.6, 0.25, 0.2, 0.5
    fig_w, fig_h = left + width + gap + SIDE_WIDTH, bottom + SCENE_HEIGHT + top
    fig = Figure(figsize=(fig_w, fig_h), dpi=dpi)  # without pyplot: no global state
    FigureCanvasAgg(fig)
    ax = fig.add_axes((left / fig_w, bottom / fig_h, width / fig_w, SCENE_HEIGHT / fig_h))
    artists = draw_scene(ax, record, limits)
    x_side = (left + width + gap) / fig_w
    wrap = lambda text, size: textwrap.fill(text, int(SIDE_WIDTH * 72 / (0.62 * size)))
    fig.text(x_side, 1 - top / fig_h, wrap(style.policy_title(record.meta),
                                            style.TITLE_FONT_SIZE),
             fontsize=style.TITLE_FONT_SIZE, fontweight="bold", va="top")
    fig.text(x_side, 1 - (top + 0.75) / fig_h,
             wrap(style.scenario_title(record.meta, record.n_humans), style.CAPTION_FONT_SIZE),
             fontsize=style.CAPTION_FONT_SIZE, va="top")
    clock_text = fig.text(x_side, 1 - (top + 1.5) / fig_h, "", fontsize=15, fontweight="bold",
                          va="top", family="monospace")
    caption = fig.text(x_side, 1 - (top + 2.4) / fig_h, "", fontsize=style.CAPTION_FONT_SIZE + 1,
                       va="top")
    status = fig.text(x_side, 1 - (top + 3.1) / fig_h, "", fontsize=style.LEGEND_FONT_SIZE + 1,
                      va="top", color="#424242")
    fig.legend(handles=legend_handles(record), loc="lower left", fontsize=style.LEGEND_FONT_SIZE,
               bbox_to_anchor=(x_side - 0.01, bottom / fig_h), frameon=False, borderaxespad=0)
    # Blitting: the still parts (walls, axes, titles, legend) are drawn once; each frame
    # redraws only the moving artists on that background (text drawing dominates otherwise).
    moving = [*artists.moving(), clock_text, caption, status]
    for artist in moving:
        artist.set_animated(True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    for k in range(record.n_steps + 1):
        show_state(artists, k)
        head_start = k < record.head_start_steps
        t = f"t = {format_time(float(record.times[k]))} s"
        clock_text.set_text(f"humans' head start\n{t}" if head_start else t)
        clock_text.set_color(style.HEAD_START if head_start else "black")
        caption.set_text(wrap(activity(record, k), style.CAPTION_FONT_SIZE + 1))
        caption.set_color(style.HEAD_START if head_start else "black")
        status.set_text(_status(record, k))
        fig.canvas.restore_region(background)
        for artist in moving:
            fig.draw_artist(artist)
        yield np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _status(record: EpisodeRecord, k: int) -> str:
    """Robot speed and the nearest human's surface distance at state k."""
    speed = float(np.linalg.norm(record.robot_velocities[k]))
    text = f"robot speed {speed:.2f} m/s"
    if record.n_humans:
        gaps = (np.linalg.norm(record.human_positions[k] - record.robot_positions[k], axis=1)
                - record.robot_radius - record.human_radii)
        j = int(np.argmin(gaps))
        text += f"\nnearest human: {style.human_label(j)}, {gaps[j]:.2f} m apart"
    return text


def write_gif(record: EpisodeRecord, path: str | Path, *, dpi: int = 100) -> Path:
    """Write the animation as a looping GIF at real time (one frame per state, `dt` apart;
    the last held `HOLD_LAST` s)."""
    from PIL import Image

    # Octree quantisation per frame: fast, and exact for the few flat colours drawn.
    frames = [Image.fromarray(f).quantize(colors=255, method=Image.Quantize.FASTOCTREE)
              for f in animation_frames(record, dpi=dpi)]
    step_ms = int(round(record.dt * 1000))
    durations = [step_ms] * (len(frames) - 1) + [int(HOLD_LAST * 1000)]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=durations, loop=0)
    return path


def mp4_available() -> bool:
    """Whether `write_mp4` can write (the optional `imageio-ffmpeg` is importable)."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def write_mp4(record: EpisodeRecord, path: str | Path, *, dpi: int = 100) -> Path | None:
    """Write the animation as an H.264 MP4 at real time (the last frame held `HOLD_LAST` s);
    None, writing nothing, when `imageio-ffmpeg` is not installed."""
    if not mp4_available():
        return None
    import imageio_ffmpeg

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fps = 1.0 / record.dt
    writer = None
    last = None
    try:
        for frame in animation_frames(record, dpi=dpi):
            frame = _pad_to_blocks(frame)
            if writer is None:
                writer = imageio_ffmpeg.write_frames(str(path), (frame.shape[1], frame.shape[0]),
                                                     fps=fps, macro_block_size=16)
                writer.send(None)
            writer.send(np.ascontiguousarray(frame))
            last = frame
        for _ in range(int(round(HOLD_LAST * fps))):
            writer.send(np.ascontiguousarray(last))
    finally:
        if writer is not None:
            writer.close()
    return path


def _pad_to_blocks(frame: np.ndarray, block: int = 16) -> np.ndarray:
    """White-pad a frame to multiples of `block` pixels (what H.264 encoders want)."""
    h, w = frame.shape[:2]
    return np.pad(frame, ((0, -h % block), (0, -w % block), (0, 0)), constant_values=255)
