"""Symbolic (CasADi) and numeric ORCA half-planes agree; their derivatives are finite.

States come from hypothesis, drawing coordinates from a coarse grid as well as from
continuous ranges, so that exact case boundaries (touching discs, w parallel to the
relative position, coincident agents, agents on a segment's line, s = 0 or 1) occur.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from crowdnav.orca import symbolic as S
from crowdnav.orca.geometry import agent_line
from crowdnav.orca.obstacles import build_obstacles, obstacle_lines, obstacle_neighbours
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

GRID = [x * 0.25 for x in range(-8, 9)]
coord = st.one_of(st.sampled_from(GRID), st.floats(-2.0, 2.0).map(lambda x: round(x, 6)))
SETTINGS = settings(max_examples=1500, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def agent_fn() -> ca.Function:
    x = ca.SX.sym("x", 11)  # p_self, v_self, p_other, v_other, R, tau, dt
    n, rho = S.agent_halfplane(x[0:2], x[2:4], x[4:6], x[6:8], x[8], x[9], x[10])
    out = ca.vertcat(n, rho)
    return ca.Function("agent", [x], [out, ca.jacobian(out, x)])


@pytest.fixture(scope="module")
def segment_fn() -> ca.Function:
    y = ca.SX.sym("y", 11)  # p, v, r, tau_obst, a, b, v_max
    n, rho, valid = S.segment_halfplane(y[0:2], y[2:4], y[4], y[5], y[6:8], y[8:10], y[10])
    out = ca.vertcat(n, rho)
    return ca.Function("segment", [y], [out, valid, ca.jacobian(out, y)])


def _numeric_agent(z: np.ndarray) -> np.ndarray:
    qx, qy, dx, dy = agent_line(z[4] - z[0], z[5] - z[1], z[2] - z[6], z[3] - z[7], z[2], z[3],
                                z[8], 1.0 / z[9], 1.0 / z[10], 1.0, 0.0)
    return np.array([-dy, dx, -dy * qx + dx * qy])


def _numeric_segment(z: np.ndarray) -> np.ndarray | None:
    obst = build_obstacles([z[6:10].reshape(2, 2)])
    idx = np.zeros(obst.n_vertices, np.int64)
    dist = np.zeros(obst.n_vertices)
    reach = z[5] * z[10] + z[4]
    k = obstacle_neighbours(z[0], z[1], reach * reach, obst.points, obst.next_index,
                            obst.tree_vertex, obst.tree_left, obst.tree_right, idx, dist)
    pts = np.zeros((2, 2))
    dirs = np.zeros((2, 2))
    c = obstacle_lines(z[0], z[1], z[2], z[3], z[4], 1.0 / z[5], idx, k, obst.points,
                       obst.unit_dirs, obst.convex, obst.next_index, obst.prev_index, pts, dirs)
    if c == 0:
        return None
    assert c == 1
    d = dirs[0]
    return np.array([-d[1], d[0], -d[1] * pts[0, 0] + d[0] * pts[0, 1]])


def _rotated(z: np.ndarray, about: slice, angle: float, centre: slice | None = None):
    """z with the velocity z[about] (relative to z[centre] if given) rotated by `angle`."""
    z2 = z.copy()
    base = z[centre] if centre is not None else np.zeros(2)
    d = z[about] - base
    c, s = np.cos(angle), np.sin(angle)
    z2[about] = base + np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
    return z2


def _agrees_or_is_a_one_sided_limit(value, reference, numeric, z, about, centre=None) -> None:
    """value == reference (1e-9); else z must be a tie of the ORCA construction (a velocity
    exactly along a cone leg or a vertex direction, where the row jumps): then value must be
    the numeric row on one side of it (the velocity rotated by +-1e-9 rad), and the two sides
    must differ (a genuine discontinuity, not a disagreement)."""
    def same(x, y, atol):
        return (x is None and y is None) or (
            x is not None and y is not None and np.allclose(x, y, rtol=0, atol=atol))

    if same(value, reference, 1e-9):
        return
    sides = [numeric(_rotated(z, about, a, centre)) for a in (1e-9, -1e-9)]
    assert not same(*sides, 1e-6), f"not a tie: symbolic {value} != numeric {reference} at {z}"
    assert any(same(value, side, 1e-6) for side in sides), (value, sides, z)


@SETTINGS
@given(p=st.tuples(coord, coord), v=st.tuples(coord, coord), q=st.tuples(coord, coord),
       w=st.tuples(coord, coord), radius=st.sampled_from([0.25, 0.5, 0.75, 1.0]) | st.floats(
           0.1, 1.5), tau=st.sampled_from([1.0, 2.0, 4.0]) | st.floats(0.5, 5.0))
def test_agent_rows_agree(agent_fn, p, v, q, w, radius, tau) -> None:
    z = np.array([*p, *v, *q, *w, radius, tau, 0.25])
    out, jac = agent_fn(z)
    _agrees_or_is_a_one_sided_limit(np.array(out).ravel(), _numeric_agent(z), _numeric_agent, z,
                                    about=slice(2, 4), centre=slice(6, 8))
    assert np.all(np.isfinite(np.array(jac)))


def test_agent_boundary_states(agent_fn) -> None:
    """Hand-made exact boundaries: touching discs, w parallel to p, coincident agents."""
    states = [
        [0, 0, 0, 0, 1.0, 0, 0, 0, 1.0, 2.0, 0.25],  # touching, at rest
        [0, 0, 1, 0, 2.0, 0, 0, 0, 1.0, 2.0, 0.25],  # touching, approaching
        [0, 0, 1, 0, 2.0, 0, -1, 0, 0.5, 2.0, 0.25],  # w parallel to the relative position
        [0, 0, 0.5, 0.5, 0, 0, 0.5, 0.5, 0.5, 2.0, 0.25],  # coincident, equal velocities
        [0, 0, 0, 0, 0, 0, 0, 0, 0.5, 2.0, 0.25],  # coincident at rest
        [0, 0, 0, 0, 3.0, 0, 0, 0, 1.0, 2.0, 0.25],  # far, zero relative velocity
    ]
    for z in map(np.array, states):
        out, jac = agent_fn(z)
        np.testing.assert_allclose(np.array(out).ravel(), _numeric_agent(z), atol=1e-9)
        assert np.all(np.isfinite(np.array(jac)))


@SETTINGS
@given(p=st.tuples(coord, coord), v=st.tuples(coord, coord), a=st.tuples(coord, coord),
       b=st.tuples(coord, coord), radius=st.sampled_from([0.25, 0.5]) | st.floats(0.1, 1.0),
       tau=st.sampled_from([1.0, 2.0]) | st.floats(0.5, 4.0),
       vmax=st.sampled_from([1.0, 2.0]) | st.floats(0.5, 2.0))
def test_segment_rows_agree(segment_fn, p, v, a, b, radius, tau, vmax) -> None:
    if np.hypot(a[0] - b[0], a[1] - b[1]) < 1e-3:
        return  # (near) zero-length segments: rejected or meaningless (test_orca_validation)
    z = np.array([*p, *v, radius, tau, *a, *b, vmax])
    out, valid, jac = segment_fn(z)
    row = np.array(out).ravel()
    if float(valid) == 0.0:
        np.testing.assert_array_equal(row, [0.0, 0.0, -1.0])  # the "no row" placeholder
    _agrees_or_is_a_one_sided_limit(row if float(valid) == 1.0 else None, _numeric_segment(z),
                                    _numeric_segment, z, about=slice(2, 4))
    assert np.all(np.isfinite(np.array(jac)))


def test_many_random_states_vectorised(agent_fn, segment_fn) -> None:
    """Thousands of seeded states through ``Function.map`` (cheap bulk agreement)."""
    rng = np.random.default_rng(7)
    n = 4000
    z = np.column_stack([rng.uniform(-2, 2, (n, 8)), rng.uniform(0.1, 1.5, n),
                         rng.uniform(0.5, 5, n), np.full(n, 0.25)])
    out, jac = agent_fn.map(n)(z.T)
    ref = np.array([_numeric_agent(row) for row in z]).T
    np.testing.assert_allclose(np.array(out), ref, atol=1e-9)
    assert np.all(np.isfinite(np.array(jac)))


@pytest.mark.parametrize("fallback", [(1.0, 0.0), (-1.0, 0.0)])
@pytest.mark.parametrize("state", [
    [0, 0, 0.3, 0.1, 0, 0, 0.3, 0.1, 0.6, 2.0, 0.25],    # coincident, equal velocities
    [0, 0, 1e-13, 0, 0, 0, 0, 0, 0.6, 2.0, 0.25],       # coincident, |w| = 1e-13
    [0, 0, -1e-13, 0, 0, 0, 0, 0, 0.6, 2.0, 0.25],      # ... pointing against fallback
    [0, 0, 0, 1e-13, 0, 0, 0, 0, 0.6, 2.0, 0.25],       # ... perpendicular to it
    [0, 0, 1.2, 0, 0.3, 0, 0, 0, 0.6, 2.0, 0.25],       # overlapping, w = v_rel - p/dt = 0
    [0, 0, 1.2 + 1e-13, 0, 0.3, 0, 0, 0, 0.6, 2.0, 0.25],  # ... |w| = 1e-13
])
def test_agent_collision_degenerate_w(state, fallback) -> None:
    """Collision case with |w| below the floor (coincident agents with nearly equal
    velocities): a unit normal along the numeric geometry's fallback choice, the value of
    the numeric row where the direction of w agrees with the fallback (w = 0 or along it),
    and bounded first and second derivatives (they used to reach 1e16 and 8e12)."""
    x = ca.SX.sym("x", 11)
    n, rho = S.agent_halfplane(x[0:2], x[2:4], x[4:6], x[6:8], x[8], x[9], x[10],
                               fallback=fallback)
    out = ca.vertcat(n, rho)
    f = ca.Function("f", [x], [out, ca.jacobian(out, x), ca.hessian(rho, x)[0]])
    z = np.array(state, float)
    o, jac, hess = (np.array(a) for a in f(z))
    o = o.ravel()
    assert abs(np.hypot(o[0], o[1]) - 1.0) < 1e-15  # unit normal
    np.testing.assert_allclose(o[:2], fallback, atol=0)  # n = (-d_y, d_x) = (u_x, u_y)
    w = np.array([z[2] - z[6], z[3] - z[7]]) - (z[4:6] - z[0:2]) / z[10]
    qx, qy, dx, dy = agent_line(z[4] - z[0], z[5] - z[1], z[2] - z[6], z[3] - z[7], z[2], z[3],
                                z[8], 1.0 / z[9], 1.0 / z[10], fallback[0], fallback[1])
    numeric = np.array([-dy, dx, -dy * qx + dx * qy])
    if np.linalg.norm(w) == 0.0 or np.dot(w, fallback) == np.linalg.norm(w):
        np.testing.assert_allclose(o, numeric, rtol=0, atol=1e-12)
    else:  # the numeric direction of a 1e-13 vector is rounding noise; rho still close
        assert abs(o[2] - numeric[2]) < 1e-3 + 2 * 0.6 / 0.25
    assert np.all(np.isfinite(jac)) and np.abs(jac).max() < 1e8
    assert np.all(np.isfinite(hess)) and np.abs(hess).max() < 1e8
