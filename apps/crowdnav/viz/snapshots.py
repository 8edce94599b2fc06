"""The paper-style snapshot strip (Figs. 5 and 6): a few panels along one episode, side by
side, each titled with what happens (`story.describe_state`), one legend for the strip."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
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


def snapshot_figure(record: EpisodeRecord, *, panels: int = 5, states: list[int] | None = None,
                    title: str | None = None):
    """The strip of `record` at `states` (default `choose_snapshots(record, panels)`) as a
    matplotlib `Figure`; the title defaults to policy and scenario in the user's words."""
    states = choose_snapshots(record, panels) if states is None else list(states)
    title = title or style.run_title(record.meta, record.n_humans)
    return _rows_figure([(record, states, None)], title, view_limits(record))


def snapshot_strip(record: EpisodeRecord, path: str | Path, *, panels: int = 5,
                   states: list[int] | None = None, title: str | None = None,
                   dpi: int = 110) -> Path:
    """Write `snapshot_figure` to `path` (PNG, or any format matplotlib writes)."""
    return _save(snapshot_figure(record, panels=panels, states=states, title=title), path, dpi)


def comparison_figure(records: Sequence[EpisodeRecord], *, panels: int = 5,
                      title: str | None = None):
    """One strip per record, stacked (like the paper's Figs. 5 and 6: (a) SICNav-p,
    (b) MPC-CVMM on the same scene), with one view and one legend, as a matplotlib `Figure`;
    each row is labelled with its policy and the title defaults to the first record's
    scenario."""
    records = list(records)
    if not records:
        raise ValueError("records must hold at least one EpisodeRecord, got none")
    limits = np.array([view_limits(r) for r in records])
    union = (limits[:, 0].min(), limits[:, 1].max(), limits[:, 2].min(), limits[:, 3].max())
    rows = [(r, choose_snapshots(r, panels), f"({chr(ord('a') + i)}) {style.policy_title(r.meta)}")
            for i, r in enumerate(records)]
    title = title or style.scenario_title(records[0].meta, records[0].n_humans)
    return _rows_figure(rows, title[:1].upper() + title[1:], union)


def comparison_strips(records: Sequence[EpisodeRecord], path: str | Path, *, panels: int = 5,
                      title: str | None = None, dpi: int = 110) -> Path:
    """Write `comparison_figure` to `path`."""
    return _save(comparison_figure(records, panels=panels, title=title), path, dpi)


def _save(fig, path: str | Path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def _rows_figure(rows, title: str, limits):
    """Rows of (record, states, row label or None) side-by-side panels; a `Figure` made
    without pyplot (no global state, no backend switch)."""
    from matplotlib.figure import Figure

    for record, states, _ in rows:
        if not states:
            raise ValueError("states must name at least one state index, got []")
        for k in states:
            if not 0 <= k <= record.n_steps:
                raise ValueError(f"states must be in [0, {record.n_steps}], got {k}")
    width = PANEL_HEIGHT * (limits[1] - limits[0]) / (limits[3] - limits[2])
    n = max(len(states) for _, states, _ in rows)
    # Inches: y label left; per row, its label and the panel captions on top and the x labels
    # below; the title on top and the legend at the bottom of the figure.
    left, right, gap, legend, xlabels, captions = 0.6, 0.15, 0.12, 0.75, 0.55, 0.62
    label = 0.3 if rows[0][2] else 0.0
    fig_w = left + n * width + (n - 1) * gap + right
    title = textwrap.fill(title, int((fig_w - left) * 72 / (0.62 * style.TITLE_FONT_SIZE)))
    head = 0.25 + 0.22 * (title.count("\n") + 1)
    row_h = label + captions + PANEL_HEIGHT + xlabels
    fig_h = head + len(rows) * row_h + legend
    fig = Figure(figsize=(fig_w, fig_h))
    chars = max(14, int(width * 72 / (0.55 * style.CAPTION_FONT_SIZE)))
    for r, (record, states, row_label) in enumerate(rows):
        bottom = fig_h - head - (r + 1) * row_h + xlabels
        if row_label:
            fig.text(left / fig_w, (bottom + PANEL_HEIGHT + captions + label * 0.3) / fig_h,
                     row_label, fontsize=style.TITLE_FONT_SIZE - 1, fontweight="bold")
        for i, k in enumerate(states):
            ax = fig.add_axes(((left + i * (width + gap)) / fig_w, bottom / fig_h,
                               width / fig_w, PANEL_HEIGHT / fig_h))
            show_state(draw_scene(ax, record, limits, axis_labels=False), k)
            ax.set_xlabel("x (m)")
            if i == 0:
                ax.set_ylabel("y (m)")
            else:
                ax.tick_params(labelleft=False)
            ax.set_title(textwrap.fill(describe_state(record, k), chars),
                         fontsize=style.CAPTION_FONT_SIZE, loc="left")
    fig.suptitle(title, fontsize=style.TITLE_FONT_SIZE, fontweight="bold", x=left / fig_w,
                 ha="left", y=1 - 0.12 / fig_h, va="top")
    handles = max((legend_handles(record) for record, _, _ in rows), key=len)
    columns = min(len(handles), max(2, int(fig_w / 2.4)))
    fig.legend(handles=handles, loc="lower center", ncol=columns,
               fontsize=style.LEGEND_FONT_SIZE, frameon=False, bbox_to_anchor=(0.5, 0.0))
    return fig
