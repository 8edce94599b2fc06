"""RVO2's incremental 2-D linear programs over ORCA lines (linearProgram1/2/3).

``lines`` are given as ``pts (L, 2)`` and ``dirs (L, 2)`` with ``count`` rows in use;
a velocity ``v`` satisfies line ``i`` when ``det(d_i, p_i - v) <= 0``.
LP2 finds the velocity closest to the optimisation velocity inside the speed disc and all
lines (Seidel-style, adding one line at a time); when it fails, LP3 minimises the largest
violation of the agent lines while keeping the first ``n_obstacle`` (obstacle) lines hard.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .geometry import RVO_EPSILON, det2


@jit
def linear_program1(
    pts: np.ndarray,
    dirs: np.ndarray,
    line_no: int,
    radius: float,
    opt_x: float,
    opt_y: float,
    direction_opt: bool,
) -> tuple[bool, float, float]:
    """Optimum on line ``line_no`` subject to the earlier lines and the speed disc.

    Returns ``(ok, x, y)``; ``ok`` is False when that 1-D problem is infeasible.
    """
    px = pts[line_no, 0]
    py = pts[line_no, 1]
    dx = dirs[line_no, 0]
    dy = dirs[line_no, 1]
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    if disc < 0.0:
        return False, 0.0, 0.0  # the speed disc excludes the whole line
    sq = math.sqrt(disc)
    t_left = -dot - sq
    t_right = -dot + sq
    for i in range(line_no):
        denom = det2(dx, dy, dirs[i, 0], dirs[i, 1])
        numer = det2(dirs[i, 0], dirs[i, 1], px - pts[i, 0], py - pts[i, 1])
        if abs(denom) <= RVO_EPSILON:
            # (Almost) parallel lines.
            if numer < 0.0:
                return False, 0.0, 0.0
            continue
        t = numer / denom
        if denom >= 0.0:
            t_right = min(t_right, t)  # line i bounds line_no on the right
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return False, 0.0, 0.0
    if direction_opt:
        if opt_x * dx + opt_y * dy > 0.0:
            t = t_right
        else:
            t = t_left
    else:
        t = dx * (opt_x - px) + dy * (opt_y - py)
        if t < t_left:
            t = t_left
        elif t > t_right:
            t = t_right
    return True, px + t * dx, py + t * dy


@jit
def linear_program2(
    pts: np.ndarray,
    dirs: np.ndarray,
    count: int,
    radius: float,
    opt_x: float,
    opt_y: float,
    direction_opt: bool,
) -> tuple[int, float, float]:
    """Closest point to ``opt`` (or furthest along it) in the disc and all lines.

    Returns ``(fail, x, y)``: ``fail == count`` on success, else the index of the first
    line that made the problem infeasible, with the result found before it.
    """
    if direction_opt:
        rx = opt_x * radius
        ry = opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        n = math.sqrt(opt_x * opt_x + opt_y * opt_y)
        rx = opt_x / n * radius
        ry = opt_y / n * radius
    else:
        rx = opt_x
        ry = opt_y
    for i in range(count):
        if det2(dirs[i, 0], dirs[i, 1], pts[i, 0] - rx, pts[i, 1] - ry) > 0.0:
            ok, nx, ny = linear_program1(pts, dirs, i, radius, opt_x, opt_y, direction_opt)
            if not ok:
                return i, rx, ry
            rx = nx
            ry = ny
    return count, rx, ry


@jit
def linear_program3(
    pts: np.ndarray,
    dirs: np.ndarray,
    count: int,
    n_obstacle: int,
    begin_line: int,
    radius: float,
    rx: float,
    ry: float,
    proj_pts: np.ndarray,
    proj_dirs: np.ndarray,
) -> tuple[float, float]:
    """Minimise the largest violation of lines ``n_obstacle..count`` (obstacles hard).

    For each line still violated by more than the current distance, project the earlier
    agent lines onto it (their bisectors) and maximise progress along its normal with LP2.
    ``proj_pts`` / ``proj_dirs`` are scratch arrays with at least ``count`` rows.
    """
    distance = 0.0
    for i in range(begin_line, count):
        if det2(dirs[i, 0], dirs[i, 1], pts[i, 0] - rx, pts[i, 1] - ry) > distance:
            m = 0
            for j in range(n_obstacle):
                proj_pts[m, 0] = pts[j, 0]
                proj_pts[m, 1] = pts[j, 1]
                proj_dirs[m, 0] = dirs[j, 0]
                proj_dirs[m, 1] = dirs[j, 1]
                m += 1
            for j in range(n_obstacle, i):
                determinant = det2(dirs[i, 0], dirs[i, 1], dirs[j, 0], dirs[j, 1])
                if abs(determinant) <= RVO_EPSILON:
                    # Parallel lines: same direction adds nothing; opposite ones meet halfway.
                    if dirs[i, 0] * dirs[j, 0] + dirs[i, 1] * dirs[j, 1] > 0.0:
                        continue
                    qx = 0.5 * (pts[i, 0] + pts[j, 0])
                    qy = 0.5 * (pts[i, 1] + pts[j, 1])
                else:
                    s = det2(dirs[j, 0], dirs[j, 1], pts[i, 0] - pts[j, 0],
                             pts[i, 1] - pts[j, 1]) / determinant
                    qx = pts[i, 0] + s * dirs[i, 0]
                    qy = pts[i, 1] + s * dirs[i, 1]
                bx = dirs[j, 0] - dirs[i, 0]
                by = dirs[j, 1] - dirs[i, 1]
                bn = math.sqrt(bx * bx + by * by)
                proj_pts[m, 0] = qx
                proj_pts[m, 1] = qy
                proj_dirs[m, 0] = bx / bn
                proj_dirs[m, 1] = by / bn
                m += 1
            fail, nx, ny = linear_program2(proj_pts, proj_dirs, m, radius,
                                           -dirs[i, 1], dirs[i, 0], True)
            if fail >= m:
                # Otherwise keep the previous result (floating-point failure, as RVO2).
                rx = nx
                ry = ny
            distance = det2(dirs[i, 0], dirs[i, 1], pts[i, 0] - rx, pts[i, 1] - ry)
    return rx, ry
