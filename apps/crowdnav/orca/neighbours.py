"""Agent neighbour selection with RVO2 semantics (``neighborDist``, ``maxNeighbors``)."""

from __future__ import annotations

import numpy as np

from ._jit import jit


@jit
def agent_neighbours(
    i: int,
    positions: np.ndarray,
    range_sq: float,
    max_neighbors: int,
    out_index: np.ndarray,
    out_dist: np.ndarray,
) -> int:
    """The ``max_neighbors`` agents nearest to agent ``i`` with squared distance below
    ``range_sq``, nearest first (ties in index order); returns their count.

    Same rule as RVO2's sorted insertion: once the list is full, the search radius shrinks
    to the furthest kept neighbour.
    """
    count = 0
    if max_neighbors <= 0:
        return 0
    r = range_sq
    px = positions[i, 0]
    py = positions[i, 1]
    for j in range(positions.shape[0]):
        if j == i:
            continue
        dx = px - positions[j, 0]
        dy = py - positions[j, 1]
        d = dx * dx + dy * dy
        if d < r:
            if count < max_neighbors:
                count += 1
            k = count - 1
            while k != 0 and d < out_dist[k - 1]:
                out_dist[k] = out_dist[k - 1]
                out_index[k] = out_index[k - 1]
                k -= 1
            out_dist[k] = d
            out_index[k] = j
            if count == max_neighbors:
                r = out_dist[count - 1]
    return count
