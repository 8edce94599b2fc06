"""Circle-versus-segment geometry: distances, swept contact, and the hard-wall move.

Segments are (m, 2, 2) arrays: segment k goes from ``segments[k, 0]`` to ``segments[k, 1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CONTACT_EPS = 1e-9
"""Distance (m) below which an agent counts as touching a wall."""
MAX_SLIDE_ITERATIONS = 3
"""How many contacts one move may slide along before it stops."""
FREE_MOVE_MARGIN = 1e-6
"""A move whose length is this much (m) shorter than the agent's clearance to a segment cannot
touch that segment: the exact contact test is skipped for it (same result, much cheaper)."""


def point_segment_closest(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Closest points (n, m, 2) on each of m segments (m, 2, 2) to each of n points (n, 2)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    a = segments[:, 0]  # (m, 2)
    ab = segments[:, 1] - a
    denom = np.einsum("md,md->m", ab, ab)
    rel = points[:, None, :] - a[None, :, :]  # (n, m, 2)
    u = np.clip(np.einsum("nmd,md->nm", rel, ab) / denom[None, :], 0.0, 1.0)
    return a[None, :, :] + u[..., None] * ab[None, :, :]


def free_moves(
    points: np.ndarray, displacements: np.ndarray, radii: np.ndarray, segments: np.ndarray
) -> np.ndarray:
    """Which of n circles (n,) cannot touch any segment while moving by their displacements:
    for them `move_with_walls` returns ``point + displacement`` without contacts."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if segments.shape[0] == 0:
        return np.ones(points.shape[0], dtype=bool)
    lengths = np.hypot(displacements[:, 0], displacements[:, 1])
    clearance = point_segment_distance(points, segments).min(axis=1)
    return clearance > np.asarray(radii) + lengths + FREE_MOVE_MARGIN


def point_segment_distance(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distances (n, m) from n points (n, 2) to m segments (m, 2, 2)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    closest = point_segment_closest(points, segments)
    return np.linalg.norm(points[:, None, :] - closest, axis=-1)


def _earliest_contact_one(
    p0: np.ndarray, d: np.ndarray, radius: float, a: np.ndarray, b: np.ndarray
) -> float:
    """Earliest t in [0, 1] at which a circle moving p0 -> p0 + d touches segment a-b, else inf."""
    ab = b - a
    length = math.hypot(ab[0], ab[1])
    tangent = ab / length
    normal = np.array([-tangent[1], tangent[0]])
    rel = p0 - a
    u0 = float(rel @ tangent)
    s0 = float(rel @ normal)
    closest = a + min(max(u0, 0.0), length) * tangent
    gap = p0 - closest
    dist0 = math.hypot(gap[0], gap[1])
    if dist0 <= radius + CONTACT_EPS:
        # Already touching: blocked only if moving inwards.
        return 0.0 if float(gap @ d) < 0.0 else math.inf
    best = math.inf
    nd = float(normal @ d)
    if nd != 0.0 and abs(s0) >= radius:
        side = math.copysign(radius, s0)
        t = (side - s0) / nd
        if 0.0 <= t <= 1.0:
            u = u0 + t * float(tangent @ d)
            if 0.0 <= u <= length:
                best = t
    dd = float(d @ d)
    if dd > 0.0:
        for end in (a, b):
            f = p0 - end
            bq = float(f @ d)
            c = float(f @ f) - radius * radius
            disc = bq * bq - dd * c
            if disc >= 0.0:
                t = (-bq - math.sqrt(disc)) / dd
                if 0.0 <= t <= 1.0 and t < best:
                    best = t
    return best


def earliest_contact(
    p0: np.ndarray, displacement: np.ndarray, radius: float, segments: np.ndarray
) -> tuple[float, int]:
    """Earliest fraction t in [0, 1] of `displacement` at which the circle touches a segment.

    Returns (t, k) with k the segment index, or (1.0, -1) when the move is free.
    """
    best_t, best_k = math.inf, -1
    reach = radius + math.hypot(displacement[0], displacement[1]) + FREE_MOVE_MARGIN
    near = np.flatnonzero(point_segment_distance(p0, segments)[0] <= reach)
    for k in near.tolist():  # the others are out of reach of this move
        t = _earliest_contact_one(p0, displacement, radius, segments[k, 0], segments[k, 1])
        if t < best_t:
            best_t, best_k = t, k
    if best_k < 0:
        return 1.0, -1
    return best_t, best_k


def _push_out(p: np.ndarray, radius: float, segments: np.ndarray) -> np.ndarray:
    """Move p to distance >= radius from every segment (corrects rounding at contact)."""
    for _ in range(MAX_SLIDE_ITERATIONS):
        closest = point_segment_closest(p, segments)[0]
        gaps = p[None, :] - closest
        dists = np.linalg.norm(gaps, axis=1)
        k = int(np.argmin(dists))
        if dists[k] >= radius:
            return p
        if dists[k] == 0.0:
            raise RuntimeError("agent centre lies on a wall segment; cannot resolve contact")
        p = closest[k] + gaps[k] * (radius / dists[k])
    return p


@dataclass(frozen=True)
class WallMove:
    """Outcome of a move against hard walls: final position and the segments touched."""

    position: np.ndarray
    contacts: tuple[int, ...]

    @property
    def cut(self) -> bool:
        return len(self.contacts) > 0


def move_with_walls(
    p0: np.ndarray,
    displacement: np.ndarray,
    radius: float,
    segments: np.ndarray,
    *,
    slide: bool,
) -> WallMove:
    """Move a circle by `displacement`, cutting the move where it would penetrate a segment.

    With `slide`, the remainder of a cut move continues along the wall (its inward component
    removed), which keeps agents from sticking to walls they graze; without it the agent stops
    at contact (used for the non-holonomic robot, which cannot move sideways).
    """
    p = np.asarray(p0, dtype=np.float64).copy()
    remaining = np.asarray(displacement, dtype=np.float64).copy()
    if segments.shape[0] == 0:
        return WallMove(p + remaining, ())
    length = math.hypot(remaining[0], remaining[1])
    if point_segment_distance(p, segments).min() > radius + length + FREE_MOVE_MARGIN:
        return WallMove(p + remaining, ())  # out of reach of every segment: a free move
    contacts: list[int] = []
    for _ in range(MAX_SLIDE_ITERATIONS):
        t, k = earliest_contact(p, remaining, radius, segments)
        if k < 0:
            p = p + remaining
            break
        contacts.append(k)
        p = _push_out(p + t * remaining, radius, segments)
        remaining = (1.0 - t) * remaining
        if not slide:
            break
        closest = point_segment_closest(p, segments[k : k + 1])[0, 0]
        gap = p - closest
        normal = gap / np.linalg.norm(gap)
        inward = float(remaining @ normal)
        if inward < 0.0:
            remaining = remaining - inward * normal
        if float(remaining @ remaining) == 0.0:
            break
    return WallMove(_push_out(p, radius, segments), tuple(sorted(set(contacts))))
