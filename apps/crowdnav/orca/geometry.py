"""Agent-agent ORCA half-planes (RVO2 2.0.3 semantics) and line conventions.

A half-plane is stored as RVO2 does: a ``point`` on its boundary and a unit ``direction``;
the permitted velocities lie to the left of the directed line, i.e. ``det(d, p - v) <= 0``.
The paper writes the same constraint as ``n^T v >= rho`` with ``n = (-d_y, d_x)`` (the left
normal) and ``rho = n^T p``; :func:`lines_to_halfplanes` converts.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit

#: RVO2's ``RVO_EPSILON``: the tolerance of its parallel-line and coverage tests.
RVO_EPSILON = 1e-5
#: RVO2's ``RVO_INFTY``: "no projection" marker distance in the obstacle procedure.
RVO_INFTY = 9.0e9


@jit
def det2(ax: float, ay: float, bx: float, by: float) -> float:
    """2-D cross product ``a x b`` (RVO2's ``det``)."""
    return ax * by - ay * bx


@jit
def agent_line(
    rel_px: float,
    rel_py: float,
    rel_vx: float,
    rel_vy: float,
    vel_x: float,
    vel_y: float,
    combined_radius: float,
    inv_time_horizon: float,
    inv_dt: float,
    fallback_x: float,
    fallback_y: float,
) -> tuple[float, float, float, float]:
    """ORCA line of an agent with velocity ``vel`` against one neighbour.

    ``rel_p = p_other - p_self``, ``rel_v = v_self - v_other``. Returns
    ``(point_x, point_y, dir_x, dir_y)``. Cases as RVO2: projection on the cut-off circle,
    on the left or right leg of the truncated cone, and, when the discs already overlap, on
    the cut-off circle of time ``dt``. Reciprocity: ``point = v + u / 2``.

    ``fallback`` is the unit direction used for ``w`` when it has zero length (coincident
    agents with equal velocities), where RVO2 itself would produce NaN.
    """
    dist_sq = rel_px * rel_px + rel_py * rel_py
    r = combined_radius
    r_sq = r * r
    if dist_sq > r_sq:
        # No collision: w is the vector from the cut-off centre to the relative velocity.
        wx = rel_vx - inv_time_horizon * rel_px
        wy = rel_vy - inv_time_horizon * rel_py
        w_len_sq = wx * wx + wy * wy
        dot1 = wx * rel_px + wy * rel_py
        if dot1 < 0.0 and dot1 * dot1 > r_sq * w_len_sq:
            # Project on the cut-off circle.
            w_len = math.sqrt(w_len_sq)
            ux_w = wx / w_len
            uy_w = wy / w_len
            dx = uy_w
            dy = -ux_w
            scale = r * inv_time_horizon - w_len
            ux = scale * ux_w
            uy = scale * uy_w
        else:
            # Project on the legs.
            leg = math.sqrt(dist_sq - r_sq)
            if det2(rel_px, rel_py, wx, wy) > 0.0:
                dx = (rel_px * leg - rel_py * r) / dist_sq
                dy = (rel_px * r + rel_py * leg) / dist_sq
            else:
                dx = -(rel_px * leg + rel_py * r) / dist_sq
                dy = -(-rel_px * r + rel_py * leg) / dist_sq
            dot2 = rel_vx * dx + rel_vy * dy
            ux = dot2 * dx - rel_vx
            uy = dot2 * dy - rel_vy
    else:
        # Collision: project on the cut-off circle of time dt.
        wx = rel_vx - inv_dt * rel_px
        wy = rel_vy - inv_dt * rel_py
        w_len = math.sqrt(wx * wx + wy * wy)
        if w_len > 0.0:
            ux_w = wx / w_len
            uy_w = wy / w_len
        else:
            ux_w = fallback_x
            uy_w = fallback_y
        dx = uy_w
        dy = -ux_w
        scale = r * inv_dt - w_len
        ux = scale * ux_w
        uy = scale * uy_w
    return vel_x + 0.5 * ux, vel_y + 0.5 * uy, dx, dy


def lines_to_halfplanes(
    points: np.ndarray, directions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Convert RVO2 lines ``(point, direction)`` of shape (m, 2) to ``n^T v >= rho`` rows.

    Returns ``(normals (m, 2), rho (m,))`` with ``n = (-d_y, d_x)`` and ``rho = n . p``.
    """
    points = np.asarray(points, dtype=np.float64)
    directions = np.asarray(directions, dtype=np.float64)
    normals = np.stack([-directions[..., 1], directions[..., 0]], axis=-1)
    rho = np.einsum("...i,...i->...", normals, points)
    return normals, rho
