"""The shared drawing helpers put every artist where the record says (artist data checked)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from crowdnav.sim.record import EpisodeRecord  # noqa: E402
from crowdnav.viz import style  # noqa: E402
from crowdnav.viz.scene import (  # noqa: E402
    draw_scene,
    legend_handles,
    plan_horizon,
    show_state,
    view_limits,
)

from .records import HEAD_START, HORIZON, synthetic_record  # noqa: E402

EXAMPLE = "docs/example_episode_record.json"


@pytest.fixture
def axes():
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


def _xy(line):
    return np.column_stack(line.get_data())


def test_every_state_is_drawn_where_the_record_says(axes):
    rec = synthetic_record()
    art = draw_scene(axes, rec)
    assert art.robot.get_radius() == rec.robot_radius
    assert [d.get_radius() for d in art.humans] == list(rec.human_radii)
    assert [t.get_text() for t in art.ids] == ["1", "2"]
    for k in range(rec.n_steps + 1):
        show_state(art, k)
        robot = rec.robot_positions[k]
        np.testing.assert_allclose(art.robot.get_center(), robot)
        tip = robot + rec.robot_radius * np.array([math.cos(rec.robot_headings[k]),
                                                   math.sin(rec.robot_headings[k])])
        np.testing.assert_allclose(_xy(art.heading), [robot, tip])
        for j in range(rec.n_humans):
            np.testing.assert_allclose(art.humans[j].get_center(), rec.human_positions[k, j])
            np.testing.assert_allclose(art.ids[j].get_position(), rec.human_positions[k, j])
            np.testing.assert_allclose(_xy(art.human_trails[j]), rec.human_positions[:k + 1, j])
        # The robot's path starts with its clock (it stands still during the head start).
        first = min(k, HEAD_START)
        np.testing.assert_allclose(_xy(art.robot_trail), rec.robot_positions[first:k + 1])
        if HEAD_START <= k < rec.n_steps:
            np.testing.assert_allclose(_xy(art.plan), np.vstack([robot, rec.plans[k]]))
            for j in range(rec.n_humans):
                np.testing.assert_allclose(
                    _xy(art.predictions[j]),
                    np.vstack([rec.human_positions[k, j], rec.predictions[k][j]]))
        else:  # head start (no decision) and the last state (no plan made there)
            assert _xy(art.plan).size == 0
            assert all(_xy(line).size == 0 for line in art.predictions)


def test_walls_and_goal_come_from_the_record(axes):
    rec = synthetic_record()
    art = draw_scene(axes, rec)
    walls = [np.column_stack(line.get_data()) for line in axes.lines
             if line.get_linewidth() == style.WALL_WIDTH]
    np.testing.assert_allclose(walls, rec.obstacles)
    np.testing.assert_allclose(_xy(art.goal), [rec.robot_goal])


def test_a_collision_is_marked_on_the_robot(axes):
    rec = synthetic_record()
    data = rec.to_dict()
    data["humans"]["positions"][3][1] = (rec.robot_positions[3] + [0.3, 0.0]).tolist()
    art = draw_scene(axes, EpisodeRecord.from_dict(data))
    show_state(art, 3)
    assert matplotlib.colors.same_color(art.robot.get_edgecolor(), style.COLLISION)
    show_state(art, 4)
    assert matplotlib.colors.same_color(art.robot.get_edgecolor(), style.ROBOT_EDGE)


def test_show_state_refuses_a_state_outside_the_record(axes):
    rec = synthetic_record()
    art = draw_scene(axes, rec)
    with pytest.raises(IndexError, match=r"state index must be in \[0, 6\], got 7"):
        show_state(art, rec.n_steps + 1)


def test_view_holds_the_robot_path_goal_and_plans_within_the_recorded_extent():
    rec = synthetic_record()
    x0, x1, y0, y1 = view_limits(rec, pad=0.0)
    inside = np.vstack([rec.robot_positions, rec.robot_goal[None], *rec.plans[HEAD_START:]])
    assert np.all(inside >= [x0, y0]) and np.all(inside <= [x1, y1])
    everything = np.vstack([inside, rec.obstacles.reshape(-1, 2),
                            rec.human_positions.reshape(-1, 2)])
    assert (x0, y0) >= tuple(everything.min(0)) and (x1, y1) <= tuple(everything.max(0))


def test_legend_names_the_plan_horizon_from_the_record_and_the_human_colour():
    rec = synthetic_record()
    assert plan_horizon(rec) == HORIZON * rec.dt == 1.5
    labels = [h.get_label() for h in legend_handles(rec)]
    assert "robot's MPC plan (next 1.5 s)" in labels
    assert "predicted human trajectories" in labels
    assert any(label.startswith("human (grey disc") for label in labels)
    assert "wall" in labels
    open_floor = EpisodeRecord.from_dict({**rec.to_dict(), "obstacles": []})
    assert "wall" not in [h.get_label() for h in legend_handles(open_floor)]
    # A record without plans (the shipped example: a trivial policy) has no plan entries.
    example = EpisodeRecord.load(EXAMPLE)
    labels = [h.get_label() for h in legend_handles(example)]
    assert plan_horizon(example) is None
    assert not any("plan" in label or "predicted" in label for label in labels)


def test_the_example_record_draws_at_every_state(axes):
    rec = EpisodeRecord.load(EXAMPLE)
    art = draw_scene(axes, rec)
    for k in range(rec.n_steps + 1):
        show_state(art, k)
        np.testing.assert_allclose(art.robot.get_center(), rec.robot_positions[k])
        assert _xy(art.plan).size == 0
