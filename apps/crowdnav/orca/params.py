"""ORCA's parameters, defined once: the simulated ORCA humans, the ORCA robot policy, the
relaxed-ORCA lower levels and the planner's model of the humans all default to these."""

from __future__ import annotations

from dataclasses import dataclass

from .validation import non_negative_scalar, positive_scalar

ORCA_TIME_HORIZON = 2.0
ORCA_TIME_HORIZON_OBST = 0.5
ORCA_NEIGHBOR_DIST = 10.0
ORCA_MAX_NEIGHBORS = 10
ORCA_RADIUS_PADDING = 0.02
"""Added to every radius inside ORCA, as the paper's simulator does (CrowdNav+ ``orca_plus``:
0.01 plus a safety space of 0.01)."""


@dataclass(frozen=True)
class ORCAParams:
    """ORCA parameters (defaults: the paper's / CrowdNav's). An invalid field raises
    ValueError naming it."""

    time_horizon: float = ORCA_TIME_HORIZON
    time_horizon_obst: float = ORCA_TIME_HORIZON_OBST
    neighbor_dist: float = ORCA_NEIGHBOR_DIST
    max_neighbors: int = ORCA_MAX_NEIGHBORS
    radius_padding: float = ORCA_RADIUS_PADDING

    def __post_init__(self) -> None:
        positive_scalar("time_horizon", self.time_horizon)
        positive_scalar("time_horizon_obst", self.time_horizon_obst)
        positive_scalar("neighbor_dist", self.neighbor_dist)
        positive_scalar("max_neighbors", self.max_neighbors)
        non_negative_scalar("radius_padding", self.radius_padding)
