"""Drawing one state of an `EpisodeRecord` on matplotlib axes; shared by the animations
(`animation`) and the snapshot strips (`snapshots`).

`draw_scene` draws what does not move (walls, goal) and creates the moving artists once;
`show_state` moves them to state k. Everything drawn comes from the record: positions, radii,
headings, plans, predictions, obstacles, goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crowdnav.sim.metrics import collision_mask
from crowdnav.sim.record import EpisodeRecord

from . import style


@dataclass
class SceneArtists:
    """The moving artists of one axes (matplotlib objects, updated by `show_state`)."""

    record: EpisodeRecord
    goal: object
    robot: object
    heading: object
    robot_trail: object
    humans: list
    ids: list
    human_trails: list
    plan: object
    predictions: list
    collisions: np.ndarray

    def moving(self) -> list:
        """The artists `show_state` changes (and the goal drawn over them), in drawing order:
        what an animation redraws on a cached background."""
        artists = [self.goal, self.robot, self.heading, self.robot_trail, self.plan,
                   *self.humans, *self.ids, *self.human_trails, *self.predictions]
        return sorted(artists, key=lambda a: a.get_zorder())


def view_limits(record: EpisodeRecord, context: float = style.VIEW_CONTEXT,
                pad: float = style.VIEW_PAD) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax): the robot's path, plans and goal widened by `context` metres
    and by the humans that come within `context` of that box on the robot's clock; cut to the
    extent of everything recorded (walls, humans), plus `pad`."""
    focus = [record.robot_positions, record.robot_goal[None, :]]
    focus += [p for p in (record.plans or []) if p is not None]
    focus = np.vstack(focus)
    lo, hi = focus.min(0) - context, focus.max(0) + context
    humans = record.human_positions[record.head_start_steps:].reshape(-1, 2)
    near = humans[np.all((humans >= lo - context) & (humans <= hi + context), axis=1)]
    if near.size:
        lo, hi = np.minimum(lo, near.min(0) - 0.5), np.maximum(hi, near.max(0) + 0.5)
    everything = np.vstack([focus, record.obstacles.reshape(-1, 2),
                            record.human_positions.reshape(-1, 2)])
    lo = np.maximum(lo, everything.min(0)) - pad
    hi = np.minimum(hi, everything.max(0)) + pad
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def plan_horizon(record: EpisodeRecord) -> float | None:
    """The plans' horizon in seconds (steps x dt), None when the record has no plan."""
    steps = [p.shape[0] for p in (record.plans or []) if p is not None]
    return max(steps) * record.dt if steps else None


def draw_scene(ax, record: EpisodeRecord, limits=None, *, axis_labels: bool = True
               ) -> SceneArtists:
    """Draw walls and goal on `ax`, set the view (`view_limits` unless given) and return the
    moving artists, empty until `show_state`."""
    from matplotlib.patches import Circle

    for segment in record.obstacles:
        ax.plot(segment[:, 0], segment[:, 1], color=style.WALL, lw=style.WALL_WIDTH,
                solid_capstyle="butt", zorder=2)
    goal = ax.plot(*record.robot_goal, marker="*", color=style.GOAL, ms=style.GOAL_SIZE, ls="",
            markeredgecolor="#1b5e20", zorder=6.5)[0]
    x0, x1, y0, y1 = limits if limits is not None else view_limits(record)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    if axis_labels:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    line = lambda **kw: ax.plot([], [], **kw)[0]
    robot_trail = line(color=style.ROBOT_TRAIL, lw=style.TRAIL_WIDTH, ls="--", zorder=3)
    human_trails = [line(color=style.HUMAN_TRAIL, lw=style.TRAIL_WIDTH, ls="--", alpha=0.8,
                         zorder=3) for _ in range(record.n_humans)]
    predictions = [line(color=style.PREDICTION, lw=style.PREDICTION_WIDTH, ls="--", marker="s",
                        ms=3.5, zorder=6.6) for _ in range(record.n_humans)]
    plan = line(color=style.PLAN, lw=style.PLAN_WIDTH, marker="o", ms=4, zorder=7.5)
    humans, ids = [], []
    for j, radius in enumerate(record.human_radii):
        disc = Circle((np.nan, np.nan), radius, facecolor=style.HUMAN, edgecolor=style.HUMAN_EDGE,
                      lw=1.2, alpha=0.8, zorder=6)
        humans.append(ax.add_patch(disc))
        ids.append(ax.text(np.nan, np.nan, style.human_label(j), ha="center", va="center",
                           fontsize=style.ID_FONT_SIZE, fontweight="bold", color=style.HUMAN_ID,
                           zorder=10, clip_on=True))
    robot = ax.add_patch(Circle((np.nan, np.nan), record.robot_radius, facecolor=style.ROBOT,
                                edgecolor=style.ROBOT_EDGE, lw=1.5, zorder=8))
    heading = line(color=style.ROBOT_EDGE, lw=2.5, solid_capstyle="round", zorder=9)
    return SceneArtists(record, goal, robot, heading, robot_trail, humans, ids, human_trails, plan,
                        predictions, collision_mask(record))


def show_state(artists: SceneArtists, k: int) -> None:
    """Move the artists to state k of their record: robot and humans where they are, the
    paths so far (the robot's from its clock's start), and the plan and predictions the
    policy made at state k (none during the head start or at the last state)."""
    rec = artists.record
    if not 0 <= k <= rec.n_steps:
        raise IndexError(f"state index must be in [0, {rec.n_steps}], got {k}")
    robot = rec.robot_positions[k]
    artists.robot.set_center(robot)
    edge = style.COLLISION if artists.collisions[k] else style.ROBOT_EDGE
    artists.robot.set_edgecolor(edge)
    tip = robot + rec.robot_radius * np.array([np.cos(rec.robot_headings[k]),
                                               np.sin(rec.robot_headings[k])])
    artists.heading.set_data([robot[0], tip[0]], [robot[1], tip[1]])
    first = min(rec.head_start_steps, k)
    artists.robot_trail.set_data(rec.robot_positions[first:k + 1, 0],
                                 rec.robot_positions[first:k + 1, 1])
    for j, (disc, label, trail) in enumerate(zip(artists.humans, artists.ids,
                                                  artists.human_trails, strict=True)):
        disc.set_center(rec.human_positions[k, j])
        label.set_position(rec.human_positions[k, j])
        trail.set_data(rec.human_positions[:k + 1, j, 0], rec.human_positions[:k + 1, j, 1])
    plan = rec.plans[k] if rec.plans is not None and k < rec.n_steps else None
    if plan is None:
        artists.plan.set_data([], [])
    else:
        path = np.vstack([robot, plan])
        artists.plan.set_data(path[:, 0], path[:, 1])
    predictions = (rec.predictions[k] if rec.predictions is not None and k < rec.n_steps
                   else None)
    for j, line in enumerate(artists.predictions):
        if predictions is None:
            line.set_data([], [])
        else:
            path = np.vstack([rec.human_positions[k, j], predictions[j]])
            line.set_data(path[:, 0], path[:, 1])


def legend_handles(record: EpisodeRecord) -> list:
    """Legend entries for what `draw_scene` draws (walls, plan and predictions only if
    recorded)."""
    from matplotlib.lines import Line2D

    marker = lambda **kw: Line2D([], [], ls="", **kw)
    handles = [
        marker(marker="o", ms=14, markerfacecolor=style.ROBOT, markeredgecolor=style.ROBOT_EDGE,
               label="robot (dark line: heading)"),
        marker(marker="o", ms=14, markerfacecolor=style.HUMAN, markeredgecolor=style.HUMAN_EDGE,
               label="human (grey disc, number: id)"),
        marker(marker="*", ms=style.GOAL_SIZE, color=style.GOAL, markeredgecolor="#1b5e20",
               label="robot goal"),
    ]
    if record.obstacles.shape[0]:
        handles.append(Line2D([], [], color=style.WALL, lw=style.WALL_WIDTH, label="wall"))
    horizon = plan_horizon(record)
    if horizon is not None:
        handles.append(Line2D([], [], color=style.PLAN, lw=style.PLAN_WIDTH, marker="o", ms=4,
                              label=f"robot's MPC plan (next {horizon:g} s)"))
    if record.predictions is not None and any(p is not None for p in record.predictions):
        handles.append(Line2D([], [], color=style.PREDICTION, lw=style.PREDICTION_WIDTH, ls="--",
                              marker="s", ms=3.5, label="predicted human trajectories"))
    handles.append(Line2D([], [], color=style.HUMAN_TRAIL, lw=style.TRAIL_WIDTH, ls="--",
                          label="paths so far (robot: yellow)"))
    return handles
