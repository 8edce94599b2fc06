"""Circle-versus-segment geometry and the hard-wall move."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.sim.geometry import earliest_contact, move_with_walls, point_segment_distance

WALL = np.array([[[0.0, -1.0], [0.0, 1.0]]])  # x = 0 from y = -1 to 1


def test_point_segment_distance_interior_and_endpoints():
    pts = np.array([[0.5, 0.0], [0.0, 2.0], [-3.0, -5.0]])
    d = point_segment_distance(pts, WALL)[:, 0]
    np.testing.assert_allclose(d, [0.5, 1.0, 5.0])


def test_head_on_contact_time():
    t, k = earliest_contact(np.array([1.0, 0.0]), np.array([-2.0, 0.0]), 0.25, WALL)
    assert k == 0 and t == pytest.approx(0.375)


def test_contact_with_endpoint_cap():
    # passes below the segment end (0, -1): touches the end cap
    t, k = earliest_contact(np.array([1.0, -1.2]), np.array([-2.0, 0.0]), 0.25, WALL)
    assert k == 0
    x = 1.0 - 2.0 * t
    assert np.hypot(x, -0.2) == pytest.approx(0.25)


def test_free_move_is_untouched():
    move = move_with_walls(np.array([1.0, 0.0]), np.array([0.3, 0.2]), 0.25, WALL, slide=True)
    assert not move.cut
    np.testing.assert_allclose(move.position, [1.3, 0.2])


def test_stop_cuts_at_contact():
    move = move_with_walls(np.array([1.0, 0.0]), np.array([-2.0, 0.5]), 0.25, WALL, slide=False)
    assert move.contacts == (0,)
    assert move.position[0] == pytest.approx(0.25)
    assert point_segment_distance(move.position, WALL)[0, 0] >= 0.25


def test_slide_keeps_the_tangential_part():
    move = move_with_walls(np.array([0.5, 0.0]), np.array([-1.0, 0.4]), 0.25, WALL, slide=True)
    assert move.cut
    assert move.position[0] == pytest.approx(0.25)
    assert move.position[1] == pytest.approx(0.4)


def test_agent_in_contact_can_move_along_and_away():
    start = np.array([0.25, 0.0])
    along = move_with_walls(start, np.array([-0.01, 0.3]), 0.25, WALL, slide=True)
    assert along.position[1] == pytest.approx(0.3) and along.position[0] >= 0.25
    away = move_with_walls(start, np.array([0.2, 0.0]), 0.25, WALL, slide=False)
    assert not away.cut and away.position[0] == pytest.approx(0.45)


def test_random_moves_never_penetrate():
    rng = np.random.Generator(np.random.PCG64(7))
    segs = np.array([[[-1.0, 0.0], [-0.5, 0.0]], [[0.5, 0.0], [1.0, 0.0]], [[1.0, -4], [1.0, 4]]])
    for _ in range(2000):
        p = np.array([-1.5 + 3 * rng.random(), -1.0 + 2 * rng.random()])
        if point_segment_distance(p, segs).min() < 0.3:
            continue
        d = (rng.random(2) - 0.5) * 2.0
        for slide in (True, False):
            q = move_with_walls(p, d, 0.3, segs, slide=slide).position
            assert point_segment_distance(q, segs).min() >= 0.3 - 1e-12
            # never further than the requested move
            assert np.linalg.norm(q - p) <= np.linalg.norm(d) + 1e-12


def test_free_move_shortcuts_change_nothing(monkeypatch):
    """Skipping segments out of reach (and whole free moves) gives bit-for-bit the exact result."""
    from crowdnav.sim import geometry
    from crowdnav.sim.geometry import free_moves, move_with_walls
    from crowdnav.sim.scenarios.doorway import doorway_walls

    segments, _ = doorway_walls()
    rng = np.random.default_rng(3)
    points = np.column_stack([rng.uniform(-0.7, 0.7, 400), rng.uniform(-1.0, 1.0, 400)])
    keep = point_segment_distance(points, segments).min(axis=1) >= 0.3
    points = points[keep]
    moves = rng.uniform(-0.4, 0.4, points.shape)
    free = free_moves(points, moves, np.full(len(points), 0.3), segments)
    assert 0 < free.sum() < len(points)
    pairs = list(zip(points, moves, strict=True))
    fast = [move_with_walls(p, d, 0.3, segments, slide=True) for p, d in pairs]
    monkeypatch.setattr(geometry, "FREE_MOVE_MARGIN", 1e9)  # every segment in reach
    exact = [move_with_walls(p, d, 0.3, segments, slide=True) for p, d in pairs]
    for f, e, is_free, p, d in zip(fast, exact, free, points, moves, strict=True):
        np.testing.assert_array_equal(f.position, e.position)
        assert f.contacts == e.contacts
        if is_free:
            np.testing.assert_array_equal(f.position, p + d)
            assert not f.contacts
