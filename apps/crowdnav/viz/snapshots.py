"""The paper-style snapshot strip (Figs. 5 and 6): a few panels along one episode, side by
side, each titled with what happens (`story.describe_state`), one legend for the strip."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from crowdnav.sim.record import EpisodeRecord

from . import style
from .scene import draw_scene, legend_handles, show_state, view_limits
from .story import describe_state

PANEL_HEIGHT = 5.0
"""Inches of scene per panel (the width follows from the scene's aspect ratio)."""


def choose_snapshots(record: EpisodeRecord, panels: int = 5) -> list[int]:
    """State indices to show: evenly spread over the robot's clock (first and last state
    included), the interior one nearest to the robot's closest approach to a human moved there.
    Fewer when the episode has fewer states."""
    if isinstance(panels, bool) or not isinstance(panels, int) or panels < 1:
        raise ValueError(f"panels must be an integer >= 1, got {panels!r}")
    first, last = record.head_start_steps, record.n_steps
    picks = sorted({int(round(x)) for x in np.linspace(first, last, panels)})
    if len(picks) > 2 and record.n_humans:
        gaps = (np.linalg.norm(record.human_positions - record.robot_positions[:, None], axis=2)
                - record.robot_radius - record.human_radii[None, :]).min(axis=1)
        closest = first + int(np.argmin(gaps[first:]))
        if closest not in picks:
            inner = min(range(1, len(picks) - 1), key=lambda i: abs(picks[i] - closest))
            picks[inner] = closest
            picks = sorted(set(picks))
    return picks


def snapshot_strip(record: EpisodeRecord, path: str | Path, *, panels: int = 5,
                   states: list[int] | None = None, title: str | None = None,
                   dpi: int = 110) -> Path:
    """Write the strip of `record` at `states` (default `choose_snapshots(record, panels)`)
    to `path` (PNG, or any format matplotlib writes); the title defaults to policy and scenario
    in the user's words."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    states = choose_snapshots(record, panels) if states is None else list(states)
    if not states:
        raise ValueError("states must name at least one state index, got []")
    for k in states:
        if not 0 <= k <= record.n_steps:
            raise ValueError(f"states must be in [0, {record.n_steps}], got {k}")
    limits = view_limits(record)
    aspect = (limits[1] - limits[0]) / (limits[3] - limits[2])
    width = PANEL_HEIGHT * aspect
    n = len(states)
    # Margins in inches: y label left, panel captions and the title on top, x labels and the
    # legend below.
    left, right, gap, bottom = 0.6, 0.15, 0.12, 1.35
    fig_w = left + n * width + (n - 1) * gap + right
    title = textwrap.fill(title or style.run_title(record.meta, record.n_humans),
                          int((fig_w - left) * 72 / (0.62 * style.TITLE_FONT_SIZE)))
    top = 0.8 + 0.22 * (title.count("\n") + 1)
    fig_h = bottom + PANEL_HEIGHT + top
    fig = plt.figure(figsize=(fig_w, fig_h))
    chars = max(14, int(width * 72 / (0.55 * style.CAPTION_FONT_SIZE)))
    for i, k in enumerate(states):
        ax = fig.add_axes(((left + i * (width + gap)) / fig_w, bottom / fig_h,
                           width / fig_w, PANEL_HEIGHT / fig_h))
        artists = draw_scene(ax, record, limits, axis_labels=False)
        show_state(artists, k)
        ax.set_xlabel("x (m)")
        if i == 0:
            ax.set_ylabel("y (m)")
        else:
            ax.tick_params(labelleft=False)
        ax.set_title(textwrap.fill(describe_state(record, k), chars),
                     fontsize=style.CAPTION_FONT_SIZE, loc="left")
    fig.suptitle(title,
                 fontsize=style.TITLE_FONT_SIZE, fontweight="bold", x=left / fig_w, ha="left",
                 y=1 - 0.12 / fig_h, va="top")
    handles = legend_handles(record)
    columns = min(len(handles), max(2, int(fig_w / 2.4)))
    fig.legend(handles=handles, loc="lower center", ncol=columns,
               fontsize=style.LEGEND_FONT_SIZE, frameon=False, bbox_to_anchor=(0.5, 0.0))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
