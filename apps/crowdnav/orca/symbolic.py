"""CasADi versions of the ORCA half-plane maps ``(n, rho) = f(state)``.

The same case analysis as the numeric geometry (``geometry.agent_line`` and
``obstacles.obstacle_lines`` for a segment), written with ``casadi.if_else``. CasADi
evaluates both sides of every ``if_else``, so every division and square root is guarded
(``fmax`` with a tiny floor) so that no NaN or Inf reaches a value or a derivative, on the
selected branch or any other. Rows are in the paper's form ``n^T v >= rho`` with
``n = (-d_y, d_x)``, ``rho = n^T point``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca

from .geometry import RVO_INFTY

#: Floor of guarded square roots and divisions (values below it only occur on unselected
#: branches, or within 1e-12 of a case boundary).
GUARD = 1e-12

#: Below this |c| (collision case, c = v_rel - p_rel / dt) the agent row uses the unit
#: ``fallback`` direction, as the numeric geometry does at c = 0 (see agent_halfplane).
COLLISION_DIRECTION_FLOOR = 1e-9

Expr = Any  # casadi SX / MX / DM or a float


def _safe_sqrt(x: Expr) -> Expr:
    """``sqrt(x)`` for ``x > GUARD**2``; below, the line ``max(x, 0) / GUARD`` (exactly 0 at
    0, within GUARD of the root, slope 1 / GUARD): finite value and derivative everywhere."""
    g2 = GUARD * GUARD
    return ca.if_else(x > g2, ca.sqrt(ca.fmax(x, g2)), ca.fmax(x, 0.0) / GUARD)


def _safe_div(x: Expr, y: Expr) -> Expr:
    """``x / y`` for ``y >= 0`` quantities (squared lengths), floored at GUARD**2."""
    return x / ca.fmax(y, GUARD * GUARD)


def _det(ax: Expr, ay: Expr, bx: Expr, by: Expr) -> Expr:
    return ax * by - ay * bx


def _pick(cond: Expr, a: Sequence[Expr], b: Sequence[Expr]) -> list[Expr]:
    return [ca.if_else(cond, x, y) for x, y in zip(a, b, strict=True)]


def _row(px: Expr, py: Expr, dx: Expr, dy: Expr) -> tuple[Expr, Expr]:
    n = ca.vertcat(-dy, dx)
    return n, -dy * px + dx * py


def agent_halfplane(
    p_self: Expr,
    v_self: Expr,
    p_other: Expr,
    v_other: Expr,
    combined_radius: Expr,
    time_horizon: Expr,
    dt: Expr,
    fallback: tuple[float, float] = (1.0, 0.0),
) -> tuple[Expr, Expr]:
    """Agent-agent ORCA row ``n^T v >= rho`` of the agent at ``p_self`` (2-vectors).

    Cases as RVO2: cut-off circle, left/right leg, and collision (cut-off circle of time
    ``dt``); reciprocity ``point = v_self + u / 2``. ``fallback`` is the unit direction of
    ``w`` when it vanishes (coincident agents with equal velocities). Returns
    ``(n (2x1), rho)``.
    """
    rpx = p_other[0] - p_self[0]
    rpy = p_other[1] - p_self[1]
    rvx = v_self[0] - v_other[0]
    rvy = v_self[1] - v_other[1]
    r = combined_radius
    r_sq = r * r
    inv_tau = 1.0 / time_horizon
    inv_dt = 1.0 / dt
    dist_sq = rpx * rpx + rpy * rpy

    # No collision, cut-off circle.
    wx = rvx - inv_tau * rpx
    wy = rvy - inv_tau * rpy
    w_len_sq = wx * wx + wy * wy
    dot1 = wx * rpx + wy * rpy
    on_circle = ca.logic_and(dot1 < 0.0, dot1 * dot1 > r_sq * w_len_sq)
    w_len = _safe_sqrt(w_len_sq)
    uwx = wx / w_len
    uwy = wy / w_len
    circle_dir = [uwy, -uwx]
    circle_u = [(r * inv_tau - w_len) * uwx, (r * inv_tau - w_len) * uwy]

    # No collision, legs.
    leg = _safe_sqrt(dist_sq - r_sq)
    left = _det(rpx, rpy, wx, wy) > 0.0
    left_dir = [_safe_div(rpx * leg - rpy * r, dist_sq), _safe_div(rpx * r + rpy * leg, dist_sq)]
    right_dir = [-_safe_div(rpx * leg + rpy * r, dist_sq),
                 -_safe_div(-rpx * r + rpy * leg, dist_sq)]
    leg_dir = _pick(left, left_dir, right_dir)
    dot2 = rvx * leg_dir[0] + rvy * leg_dir[1]
    leg_u = [dot2 * leg_dir[0] - rvx, dot2 * leg_dir[1] - rvy]

    # Collision: cut-off circle of time dt. Where |c| < COLLISION_DIRECTION_FLOOR the
    # direction of c is rounding noise (coincident agents with nearly equal velocities) and
    # the numeric geometry's degenerate choice is used: u along the unit ``fallback``
    # (geometry.agent_line uses it at c = 0), with |c| replaced by its component along
    # ``fallback`` (equal to |c| at c = 0 and whenever c points along it). That branch is
    # linear in c, so its derivatives are bounded (no 1/|c| or 1/GUARD factors); the other
    # branch is c / |c| with |c| >= the floor.
    cx = rvx - inv_dt * rpx
    cy = rvy - inv_dt * rpy
    c_len_sq = cx * cx + cy * cy
    tiny = c_len_sq <= COLLISION_DIRECTION_FLOOR**2
    c_len = ca.sqrt(ca.fmax(c_len_sq, COLLISION_DIRECTION_FLOOR**2))
    ucx = ca.if_else(tiny, fallback[0], cx / c_len)
    ucy = ca.if_else(tiny, fallback[1], cy / c_len)
    c_true_len = ca.if_else(tiny, fallback[0] * cx + fallback[1] * cy, c_len)
    coll_dir = [ucy, -ucx]
    coll_u = [(r * inv_dt - c_true_len) * ucx, (r * inv_dt - c_true_len) * ucy]

    free = dist_sq > r_sq
    d = _pick(free, _pick(on_circle, circle_dir, leg_dir), coll_dir)
    u = _pick(free, _pick(on_circle, circle_u, leg_u), coll_u)
    return _row(v_self[0] + 0.5 * u[0], v_self[1] + 0.5 * u[1], d[0], d[1])


def segment_halfplane(
    position: Expr,
    velocity: Expr,
    radius: Expr,
    time_horizon_obst: Expr,
    a: Expr,
    b: Expr,
    max_speed: Expr | None = None,
) -> tuple[Expr, Expr, Expr]:
    """Obstacle ORCA row of an agent against the segment ``a b`` (2-vertex obstacle).

    As RVO2 for a lone two-vertex obstacle: the edge the agent is on the right of is used
    (``a -> b`` or ``b -> a``), both vertices convex, with collision, oblique-view, leg,
    foreign-leg, cut-off-circle and cut-off-line cases. Returns ``(n (2x1), rho, valid)``:
    ``valid`` is 0 where RVO2 adds no line (a foreign leg, or, when ``max_speed`` is
    given, the segment is out of the obstacle range ``tau_obst * max_speed + radius``);
    then the row is the vacuous ``0^T v >= -1``.
    """
    px, py = position[0], position[1]
    vx, vy = velocity[0], velocity[1]
    inv_tau = 1.0 / time_horizon_obst
    r = radius
    r_sq = r * r
    # Orientation: the edge with the agent strictly on its right.
    left_of_ab = (a[0] - px) * (b[1] - a[1]) - (a[1] - py) * (b[0] - a[0])
    flip = left_of_ab >= 0.0
    p1x, p1y, p2x, p2y = _pick(flip, [b[0], b[1], a[0], a[1]], [a[0], a[1], b[0], b[1]])
    ex = p2x - p1x
    ey = p2y - p1y
    e_len = _safe_sqrt(ex * ex + ey * ey)
    ux = ex / e_len  # unit direction of the edge o1 -> o2; the reverse edge has -u
    uy = ey / e_len

    r1x, r1y = p1x - px, p1y - py
    r2x, r2y = p2x - px, p2y - py
    d1 = r1x * r1x + r1y * r1y
    d2 = r2x * r2x + r2y * r2y
    s = _safe_div(-r1x * ex - r1y * ey, ex * ex + ey * ey)
    lx = -r1x - s * ex
    ly = -r1y - s * ey
    d_line = lx * lx + ly * ly

    zero = 0.0 * px
    one = 1.0 + zero
    n1 = _safe_sqrt(d1)
    n2 = _safe_sqrt(d2)
    # Collision rows (through the origin): [px, py, dx, dy, valid].
    coll_left = [zero, zero, -r1y / n1, r1x / n1, one]
    right_ok = _det(r2x, r2y, -ux, -uy) >= 0.0
    coll_right = [zero, zero, -r2y / n2, r2x / n2, ca.if_else(right_ok, one, zero)]
    coll_seg = [zero, zero, -ux, -uy, one]

    # Legs. Oblique views take both legs from one vertex.
    leg1 = _safe_sqrt(d1 - r_sq)
    leg2 = _safe_sqrt(d2 - r_sq)
    l1 = [_safe_div(r1x * leg1 - r1y * r, d1), _safe_div(r1x * r + r1y * leg1, d1)]
    rr1 = [_safe_div(r1x * leg1 + r1y * r, d1), _safe_div(-r1x * r + r1y * leg1, d1)]
    l2 = [_safe_div(r2x * leg2 - r2y * r, d2), _safe_div(r2x * r + r2y * leg2, d2)]
    rr2 = [_safe_div(r2x * leg2 + r2y * r, d2), _safe_div(-r2x * r + r2y * leg2, d2)]
    oblique1 = ca.logic_and(s < 0.0, d_line <= r_sq)
    oblique2 = ca.logic_and(s > 1.0, d_line <= r_sq)
    same = ca.logic_or(oblique1, oblique2)
    ll = _pick(oblique1, l1, _pick(oblique2, l2, l1))
    rl = _pick(oblique1, rr1, rr2)
    # Vertices o1 / o2 after the oblique substitution, and the unit directions RVO2 reads:
    # prev(o1) and o2's own edge. For a segment: unit(A)=u, unit(B)=-u, prev(A)=B, prev(B)=A.
    c1x, c1y = _pick(oblique2, [p2x, p2y], [p1x, p1y])  # o1 point
    c2x, c2y = _pick(oblique1, [p1x, p1y], [p2x, p2y])  # o2 point
    prev_o1_unit = _pick(oblique2, [ux, uy], [-ux, -uy])
    o2_unit = _pick(oblique1, [ux, uy], [-ux, -uy])
    o1_unit = _pick(oblique2, [-ux, -uy], [ux, uy])
    left_foreign = _det(ll[0], ll[1], -prev_o1_unit[0], -prev_o1_unit[1]) >= 0.0
    ll = _pick(left_foreign, [-prev_o1_unit[0], -prev_o1_unit[1]], ll)
    right_foreign = _det(rl[0], rl[1], o2_unit[0], o2_unit[1]) <= 0.0
    rl = _pick(right_foreign, o2_unit, rl)

    lcx, lcy = inv_tau * (c1x - px), inv_tau * (c1y - py)
    rcx, rcy = inv_tau * (c2x - px), inv_tau * (c2y - py)
    cvx, cvy = rcx - lcx, rcy - lcy
    t = ca.if_else(same, 0.5, _safe_div((vx - lcx) * cvx + (vy - lcy) * cvy,
                                        cvx * cvx + cvy * cvy))
    t_left = (vx - lcx) * ll[0] + (vy - lcy) * ll[1]
    t_right = (vx - rcx) * rl[0] + (vy - rcy) * rl[1]

    def cutoff_circle(cx: Expr, cy: Expr) -> list[Expr]:
        wx, wy = vx - cx, vy - cy
        wl = _safe_sqrt(wx * wx + wy * wy)
        return [cx + r * inv_tau * wx / wl, cy + r * inv_tau * wy / wl, wy / wl, -wx / wl, one]

    left_circle = ca.logic_or(ca.logic_and(t < 0.0, t_left < 0.0),
                              ca.logic_and(same, ca.logic_and(t_left < 0.0, t_right < 0.0)))
    right_circle = ca.logic_and(t > 1.0, t_right < 0.0)
    big = RVO_INFTY
    d_cut = ca.if_else(ca.logic_or(ca.logic_or(t < 0.0, t > 1.0), same), big,
                       (vx - (lcx + t * cvx)) ** 2 + (vy - (lcy + t * cvy)) ** 2)
    d_left = ca.if_else(t_left < 0.0, big,
                        (vx - (lcx + t_left * ll[0])) ** 2 + (vy - (lcy + t_left * ll[1])) ** 2)
    d_right = ca.if_else(t_right < 0.0, big,
                         (vx - (rcx + t_right * rl[0])) ** 2 + (vy - (rcy + t_right * rl[1])) ** 2)
    cut_dir = [-o1_unit[0], -o1_unit[1]]
    cut_line = [lcx - r * inv_tau * cut_dir[1], lcy + r * inv_tau * cut_dir[0], *cut_dir, one]
    left_leg = [lcx - r * inv_tau * ll[1], lcy + r * inv_tau * ll[0], ll[0], ll[1],
                ca.if_else(left_foreign, zero, one)]
    right_leg = [rcx + r * inv_tau * rl[1], rcy - r * inv_tau * rl[0], -rl[0], -rl[1],
                 ca.if_else(right_foreign, zero, one)]
    project = _pick(ca.logic_and(d_cut <= d_left, d_cut <= d_right), cut_line,
                    _pick(d_left <= d_right, left_leg, right_leg))
    no_collision = _pick(left_circle, cutoff_circle(lcx, lcy),
                         _pick(right_circle, cutoff_circle(rcx, rcy), project))
    # An oblique view is impossible here for a segment (both vertices convex), so no skip.
    result = _pick(ca.logic_and(s < 0.0, d1 <= r_sq), coll_left,
                   _pick(ca.logic_and(s > 1.0, d2 <= r_sq), coll_right,
                         _pick(ca.logic_and(ca.logic_and(s >= 0.0, s <= 1.0), d_line <= r_sq),
                               coll_seg, no_collision)))
    qx, qy, dx, dy, valid = result
    # Exactly on the segment's line: RVO2 sees neither edge.
    valid = ca.if_else(left_of_ab == 0.0, zero, valid)
    if max_speed is not None:
        reach = time_horizon_obst * max_speed + radius
        dist_sq = ca.if_else(s < 0.0, d1, ca.if_else(s > 1.0, d2, d_line))
        valid = ca.if_else(dist_sq < reach * reach, valid, zero)
    n, rho = _row(qx, qy, dx, dy)
    n = ca.if_else(valid > 0.5, n, ca.vertcat(zero, zero))
    rho = ca.if_else(valid > 0.5, rho, -one)
    return n, rho, valid
