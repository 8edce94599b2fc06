"""Test-only: RVO2 (pyrvo) behind `crowdnav.orca.compute_velocities`' signature, as an oracle."""

from __future__ import annotations

import numpy as np
import pyrvo


def rvo2_velocities(
    positions, velocities, pref_velocities, radii, max_speeds, obstacles, *,
    time_horizon, time_horizon_obst, dt, neighbor_dist=10.0, max_neighbors=10,
) -> np.ndarray:  # fmt: skip
    """New velocities (n, 2) as one RVO2 doStep computes them (positions are discarded)."""
    n = len(positions)
    radii = np.broadcast_to(np.asarray(radii, dtype=float), (n,))
    max_speeds = np.broadcast_to(np.asarray(max_speeds, dtype=float), (n,))
    sim = pyrvo.RVOSimulator()
    sim.set_time_step(float(dt))
    for i in range(n):
        sim.add_agent(
            (float(positions[i][0]), float(positions[i][1])), float(neighbor_dist),
            int(max_neighbors), float(time_horizon), float(time_horizon_obst),
            float(radii[i]), float(max_speeds[i]),
            (float(velocities[i][0]), float(velocities[i][1])),
        )  # fmt: skip
        sim.set_agent_pref_velocity(i, (float(pref_velocities[i][0]), float(pref_velocities[i][1])))
    for verts in obstacles or []:
        sim.add_obstacle([(float(x), float(y)) for x, y in np.asarray(verts)])
    sim.process_obstacles()
    sim.do_step()
    out = np.empty((n, 2))
    for i in range(n):
        v = sim.get_agent_velocity(i)
        out[i] = (v.x, v.y) if hasattr(v, "x") else (v[0], v[1])
    return out
