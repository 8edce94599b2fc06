"""Seeded random ORCA scenes and the RVO2 (pyrvo) oracle for the ORCA tests."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

KINDS = ("random", "crossing", "head_on", "dense", "overlapping")


@dataclass
class Scene:
    positions: np.ndarray
    velocities: np.ndarray
    pref_velocities: np.ndarray
    radii: np.ndarray
    max_speeds: np.ndarray
    obstacles: list[np.ndarray] = field(default_factory=list)
    time_horizon: float = 2.0
    time_horizon_obst: float = 2.0
    dt: float = 0.25
    neighbor_dist: float = 10.0
    max_neighbors: int = 10

    def kwargs(self) -> dict:
        return dict(time_horizon=self.time_horizon, time_horizon_obst=self.time_horizon_obst,
                    dt=self.dt, neighbor_dist=self.neighbor_dist,
                    max_neighbors=self.max_neighbors)

    def args(self) -> tuple:
        return (self.positions, self.velocities, self.pref_velocities, self.radii,
                self.max_speeds, self.obstacles)


def f32(x: np.ndarray) -> np.ndarray:
    """Round to float32 and back, so RVO2 (float32) and we see the same inputs."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


def _segments_straddle(segments: list[np.ndarray], eps: float = 1e-5) -> bool:
    """True when some segment crosses the supporting line of another (RVO2 would split it)."""
    for i, a in enumerate(segments):
        for j, b in enumerate(segments):
            if i == j:
                continue
            d = a[1] - a[0]
            s = [(a[0][0] - q[0]) * d[1] - (a[0][1] - q[1]) * d[0] for q in b]
            if not ((s[0] >= -eps and s[1] >= -eps) or (s[0] <= eps and s[1] <= eps)):
                return True
    return False


def _edges(obstacles: list[np.ndarray]) -> list[np.ndarray]:
    out = []
    for o in obstacles:
        k = len(o)
        out += [np.array([o[j], o[(j + 1) % k]]) for j in range(k if k > 2 else 1)]
    return out


def random_obstacles(rng: np.random.Generator, count: int, extent: float,
                     polygon: bool, splits: bool = True) -> list[np.ndarray]:
    """``count`` random segments (plus a box if ``polygon``); with ``splits=False`` none
    crosses another's supporting line, so RVO2's obstacle tree splits no edge."""
    for _ in range(500):
        obs = []
        for _ in range(count):
            centre = rng.uniform(-extent, extent, 2)
            angle = rng.uniform(0, np.pi)
            half = rng.uniform(0.3, 2.0)
            d = half * np.array([np.cos(angle), np.sin(angle)])
            obs.append(f32(np.array([centre - d, centre + d])))
        if polygon:
            c = rng.uniform(-3, 3, 2)
            w, h = rng.uniform(0.5, 2.0, 2)
            obs.append(f32(c + np.array([[-w, -h], [w, -h], [w, h], [-w, h]])))
        if splits or not _segments_straddle(_edges(obs)):
            return obs
    raise RuntimeError("could not draw obstacles without splits")


def random_scene(seed: int, kind: str | None = None, n_agents: int | None = None,
                 n_segments: int | None = None, polygon: bool = False,
                 splits: bool = True) -> Scene:
    """A seeded random scene of 2-20 agents of one of :data:`KINDS`, with optional segments."""
    rng = np.random.default_rng(seed)
    kind = kind or KINDS[seed % len(KINDS)]
    n = n_agents or int(rng.integers(2, 21))
    radii = rng.uniform(0.2, 0.5, n)
    max_speeds = rng.uniform(0.8, 2.0, n)
    if kind == "random":
        pos = rng.uniform(-5, 5, (n, 2))
        vel = rng.uniform(-1.5, 1.5, (n, 2))
        goal = rng.uniform(-5, 5, (n, 2))
    elif kind == "crossing":
        ang = rng.uniform(0, 2 * np.pi, n)
        r = rng.uniform(2.0, 5.0, n)
        pos = np.stack([r * np.cos(ang), r * np.sin(ang)], 1)
        goal = -pos + rng.normal(0, 0.3, (n, 2))
        vel = (goal - pos) / np.linalg.norm(goal - pos, axis=1, keepdims=True)
        vel *= rng.uniform(0.3, 1.2, (n, 1))
    elif kind == "head_on":
        side = np.where(np.arange(n) % 2 == 0, -1.0, 1.0)
        pos = np.stack([side * rng.uniform(0.8, 4.0, n), rng.normal(0, 0.4, n)], 1)
        goal = np.stack([-side * 5.0, pos[:, 1]], 1)
        vel = np.stack([-side * rng.uniform(0.5, 1.2, n), rng.normal(0, 0.05, n)], 1)
    elif kind == "dense":
        side = np.sqrt(n) * 0.9
        pos = rng.uniform(-side / 2, side / 2, (n, 2))
        vel = rng.uniform(-1.0, 1.0, (n, 2))
        goal = rng.uniform(-5, 5, (n, 2))
    elif kind == "overlapping":
        pos = rng.uniform(-1.2, 1.2, (n, 2))
        vel = rng.uniform(-1.0, 1.0, (n, 2))
        goal = rng.uniform(-5, 5, (n, 2))
    else:
        raise ValueError(kind)
    pref = goal - pos
    norm = np.linalg.norm(pref, axis=1, keepdims=True)
    pref = np.where(norm > 1.0, pref / np.maximum(norm, 1e-12), pref) * max_speeds[:, None]
    k = int(rng.integers(0, 4)) if n_segments is None else n_segments
    obstacles = random_obstacles(rng, k, 5.0, polygon, splits) if (k or polygon) else []
    return Scene(f32(pos), f32(vel), f32(pref), f32(radii), f32(max_speeds), obstacles,
                 time_horizon=float(f32(rng.uniform(1.0, 5.0))),
                 time_horizon_obst=float(f32(rng.uniform(1.0, 5.0))),
                 dt=0.25, neighbor_dist=float(f32(rng.uniform(2.0, 10.0))),
                 max_neighbors=int(rng.integers(1, 12)))


@dataclass
class OracleStep:
    velocities: np.ndarray
    lines: list[np.ndarray]  # per agent (m, 4): direction x, y, point x, y
    n_obstacle_vertices: int


def rvo2_step(scene: Scene) -> OracleStep:
    """One pyrvo ``do_step`` on ``scene``: new velocities and every agent's ORCA lines."""
    import pyrvo

    sim = pyrvo.RVOSimulator(scene.dt, scene.neighbor_dist, scene.max_neighbors,
                             scene.time_horizon, scene.time_horizon_obst, 0.3, 1.0)
    for i in range(scene.positions.shape[0]):
        sim.add_agent(tuple(scene.positions[i]), scene.neighbor_dist, scene.max_neighbors,
                      scene.time_horizon, scene.time_horizon_obst, float(scene.radii[i]),
                      float(scene.max_speeds[i]), tuple(scene.velocities[i]))
        sim.set_agent_pref_velocity(i, tuple(scene.pref_velocities[i]))
    for obstacle in scene.obstacles:
        sim.add_obstacle([tuple(map(float, v)) for v in obstacle])
    sim.process_obstacles()
    sim.do_step()
    n = scene.positions.shape[0]
    vel = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(n)])
    lines = []
    for i in range(n):
        rows = [sim.get_agent_orca_line(i, j) for j in range(sim.get_agent_num_orca_lines(i))]
        lines.append(np.array([[*d, *p] for d, p in rows]).reshape(-1, 4))
    return OracleStep(vel, lines, sim.get_num_obstacle_vertices())


def match_line_sets(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest component error of the best one-to-one matching of two (m, 4) line sets.

    Returns inf when the sets have different sizes.
    """
    if ours.shape != theirs.shape:
        return float("inf")
    if ours.shape[0] == 0:
        return 0.0
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(ours[:, None, :] - theirs[None, :, :]).max(axis=2)
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())
