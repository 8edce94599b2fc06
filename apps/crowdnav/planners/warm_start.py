"""Feasible warm start (paper section V-A) and the numeric certificate of a plan.

- :func:`robot_orca_command`: the robot's *altered* ORCA policy. The robot is an ORCA agent
  (time horizon ``robot_orca_time_horizon``) with four extra hard pseudo-constraints that
  under-approximate its unicycle limits: two lines through the origin of velocity space bound
  the direction change to +-0.99 w_max dt around the current heading, two lines perpendicular
  to the heading bound the speed change to the per-step acceleration and deceleration. The
  holonomic answer is mapped to (v, w) exactly: w = heading change / dt, v = speed along it.
- :func:`rollout`: sequential rollout of the robot policy (or given controls) and the humans'
  relaxed ORCA on the MPC's own lower-level rows, returning a point of the MPCC that satisfies
  every hard constraint (lower levels solved to machine precision, with their multipliers).
- :func:`certify`: re-solve every predicted human velocity with the numeric relaxed ORCA
  (``crowdnav.orca.relaxed_velocities``, RVO2's own line construction) at the predicted states.
"""

from __future__ import annotations

import math

import numpy as np

import bilevel as bl
from crowdnav.crowd_rules import preferred_velocity
from crowdnav.orca import (
    RelaxedRows,
    orca_lines,
    relaxed_velocities,
    solve_lines,
    solve_relaxed_rows,
)
from crowdnav.robot import UnicycleLimits, holonomic_to_unicycle

from .model import MPCModel, rows_function
from .scene import PlannerScene

HEADING_FRACTION = 0.99


def _line_from_halfplane(n: np.ndarray, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """RVO2 line (point, direction) whose left side is ``n^T v >= rho`` (n unit)."""
    return rho * n, np.array([n[1], -n[0]])


def pseudo_lines(theta: float, v_prev: float, limits: UnicycleLimits, dt: float):
    """The four pseudo-constraint lines (points (4, 2), directions (4, 2))."""
    a = HEADING_FRACTION * limits.w_max * dt
    h = np.array([math.cos(theta), math.sin(theta)])
    lo = np.array([math.cos(theta - a), math.sin(theta - a)])
    hi = np.array([math.cos(theta + a), math.sin(theta + a)])
    v_hi = min(limits.v_max, v_prev + limits.acceleration * dt) * math.cos(a)
    v_lo = max(limits.v_min, v_prev - limits.deceleration * dt)
    rows = [
        (np.array([-lo[1], lo[0]]), 0.0),  # left of the direction theta - a
        (np.array([hi[1], -hi[0]]), 0.0),  # right of the direction theta + a
        (-h, -v_hi),  # h^T v <= v_hi
        (h, v_lo),  # h^T v >= v_lo
    ]
    pts, dirs = zip(*(_line_from_halfplane(n, r) for n, r in rows), strict=True)
    return np.array(pts), np.array(dirs)


def robot_orca_command(robot_pos, theta, v_prev, robot_vel, target, human_pos, human_vel,
                       human_radii, segments, limits: UnicycleLimits, cfg) -> tuple[float, float]:
    """One step of the altered ORCA robot policy (see the module docstring)."""
    lo, hi = limits.velocity_bounds(v_prev, cfg.dt)
    if hi <= 0.0:  # reversing and unable to stop this step: brake as hard as allowed
        return hi, 0.0
    pos = np.vstack([np.reshape(robot_pos, (1, 2)), np.reshape(human_pos, (-1, 2))])
    vel = np.vstack([np.reshape(robot_vel, (1, 2)), np.reshape(human_vel, (-1, 2))])
    radii = np.concatenate([[limits.radius + cfg.human_margin],
                            np.asarray(human_radii, float) + cfg.orca_radius_padding])
    obstacles = [np.asarray(s, float).reshape(2, 2) for s in segments]
    lines = orca_lines(pos, vel, radii, limits.v_max, obstacles,
                       time_horizon=cfg.robot_orca_time_horizon,
                       time_horizon_obst=cfg.orca_time_horizon_obst, dt=cfg.dt,
                       neighbor_dist=1e3, max_neighbors=max(pos.shape[0] - 1, 1))
    pts, dirs, n_obst = lines.agent(0)
    pp, pd = pseudo_lines(theta, max(v_prev, 0.0), limits, cfg.dt)
    pts = np.vstack([pts[:n_obst], pp, pts[n_obst:]])
    dirs = np.vstack([dirs[:n_obst], pd, dirs[n_obst:]])
    pref = preferred_velocity(np.reshape(robot_pos, (1, 2)), np.reshape(target, (1, 2)),
                              np.array([limits.v_max]), cfg.dt)[0]
    vel_new, _ = solve_lines(pts, dirs, n_obst + 4, pref, limits.v_max)
    if not np.all(np.isfinite(vel_new)):
        vel_new = np.zeros(2)
    return holonomic_to_unicycle(vel_new, theta, v_prev, limits, cfg.dt)


class Rollout:
    """Sequential rollouts on one model's lower-level rows."""

    def __init__(self, model: MPCModel):
        self.model = model
        key = model.key
        self.n_lin = key.n_orca + key.n_cv + key.n_segments
        self._rows = {}
        for row in model.handles:
            ll = row[0].lower_level
            if id(ll) not in self._rows:
                self._rows[id(ll)] = bl.BufferedFunction(rows_function(ll, self.n_lin))
        self._ll_of = [row[0].lower_level for row in model.handles]

    def run(self, p: np.ndarray, scene: PlannerScene,
            controls: np.ndarray | None = None) -> np.ndarray:
        """A feasible w: robot by `controls` (T, 2) where given (rows may be NaN: use the ORCA
        policy there), else the altered ORCA policy; humans by relaxed ORCA."""
        m, key, cfg, lim = self.model, self.model.key, self.model.cfg, self.model.limits
        T, No = key.horizon, key.n_orca
        dt = cfg.dt
        w = np.zeros(m.n_w)
        lay = m.layout
        rpos, theta, v_prev = lay.robot_state(p)[0:2].copy(), *map(float, lay.robot_state(p)[2:4])
        rvel = lay.robot_velocity(p).copy()
        N = No + key.n_cv
        hp = np.array(scene.human_p, float).reshape(N, 2).copy()
        hv = np.array(scene.human_v, float).reshape(N, 2).copy()
        for t in range(T):
            # humans' relaxed ORCA at the state of step t (rows from the MPC's own model)
            if No:
                m.fill_lifted(w, p, step=t)  # states at t and the half-planes there
                qs = m.lower_level_parameters(w, p, step=t)
                normals = np.zeros((No, self.n_lin, 2))
                rho = np.zeros((No, self.n_lin))
                agent = np.zeros((No, self.n_lin), bool)
                for j in range(No):
                    nj, rj, aj = self._rows[id(self._ll_of[j])](qs[:, j])
                    normals[j] = nj.reshape(self.n_lin, 2, order="F")
                    rho[j] = rj
                    agent[j] = aj > 0.5
                rows = RelaxedRows(normals, rho, agent, np.ones_like(agent))
                pref = qs[0:2, :].T  # the "orca_rows" model: p = [v_pref, rows, v_max]
                sol = solve_relaxed_rows(rows, pref, np.asarray(scene.speeds, float),
                                         cfg.slack_penalty)
            # the robot
            target = lay.goal(p)
            if controls is not None and t < len(controls) and np.all(np.isfinite(controls[t])):
                lo, hi = lim.velocity_bounds(v_prev, dt)
                v = min(max(float(controls[t, 0]), lo), hi)
                wv = min(max(float(controls[t, 1]), -lim.w_max), lim.w_max)
            else:
                v, wv = robot_orca_command(rpos, theta, v_prev, rvel, target, hp, hv,
                                           scene.human_r, scene.segments, lim, cfg)
            w[m.u_index[2 * t]], w[m.u_index[2 * t + 1]] = v, wv
            theta = theta + dt * wv
            rvel = v * np.array([math.cos(theta), math.sin(theta)])
            rpos = rpos + dt * rvel
            v_prev = v
            if No:
                for j in range(No):
                    w[m.velocity_index[j][t]] = sol.velocities[j]
                    w[m.ll_slack_index[j][t]] = sol.slacks[j]
                    w[m.multiplier_index[j][t]] = np.concatenate(
                        [sol.row_multipliers[j, :self.n_lin],
                         [sol.speed_multipliers[j], sol.slack_multipliers[j]]])
                hv[:No] = sol.velocities
            hp = hp + dt * hv
        m.fill_lifted(w, p, passes=T, step=T)  # the states to T (no half-planes at T)
        fill_slacks(m, w, p)
        return w


def fill_slacks(m: MPCModel, w: np.ndarray, p: np.ndarray) -> None:
    """Set the soft-constraint slacks to the smallest feasible values (in place)."""
    key, cfg = m.key, m.cfg
    T, N = key.horizon, key.n_orca + key.n_cv
    _, X, H = m.unpack(w, p)
    idx = np.asarray(m.slack_index, dtype=np.int64)  # s_h (t, j), then s_o (t, i), as declared
    hr = np.asarray(key.human_radii, float)
    d = key.robot_radius + hr + cfg.human_margin  # (N,)
    diff = X[1:, None, :2] - np.swapaxes(H[:, 1:], 0, 1)  # (T, N, 2)
    dist2 = diff[..., 0] ** 2 + diff[..., 1] ** 2
    w[idx[:T * N]] = np.maximum(0.0, (d * d)[None, :] - dist2).ravel()
    if key.n_segments:
        clear = key.robot_radius + cfg.obstacle_margin
        dist = segment_distances(X[1:, :2], m.layout.segments(p))  # (T, S)
        w[idx[T * N:]] = np.maximum(0.0, clear * clear - dist ** 2).ravel()


def segment_distances(point: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distances from a point (2,) to each segment (S, 2, 2), as the MPC's clearance rows
    measure them (closest point, degenerate segments as points): (S,); for points (K, 2),
    (K, S)."""
    segs = np.asarray(segments, float).reshape(-1, 2, 2)
    a, e = segs[:, 0], segs[:, 1] - segs[:, 0]
    q = np.asarray(point, float)[..., None, :] - a  # (..., S, 2)
    ee = np.maximum(e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1], 1e-12)
    lam = np.clip((q[..., 0] * e[:, 0] + q[..., 1] * e[:, 1]) / ee, 0.0, 1.0)
    r = q - lam[..., None] * e
    return np.sqrt(r[..., 0] ** 2 + r[..., 1] ** 2)


def keeps_clearance(U: np.ndarray, X: np.ndarray, H: np.ndarray, human_radii: np.ndarray,
                    segments: np.ndarray, robot_radius: float, margin: float,
                    limits: UnicycleLimits, dt: float) -> bool:
    """Is a fallback plan safe to start? Its first step, and braking at the deceleration limit
    from there (w = 0) until it stops or the horizon ends, must keep ``robot_radius + r_j +
    margin`` to each predicted human ``H[j, t]`` and ``robot_radius + margin`` to each segment
    at every step; a step that does not bring the robot closer (it stands, or backs off) passes
    where the clearance is already lost.

    U (T, 2), X (T + 1, 3) and H (N, T + 1, 2) are the plan's controls, robot states and
    predicted human positions (`MPCModel.unpack`). Braking from the first step checks that the
    robot will still be able to stop in time if the next call has to brake.
    """
    T = U.shape[0]
    need_h = robot_radius + np.asarray(human_radii, float) + margin
    need_o = robot_radius + margin
    pos, theta, v = X[0, :2].copy(), float(X[0, 2]), 0.0
    for t in range(T):
        if t == 0:
            theta += dt * float(U[0, 1])
            v = float(U[0, 0])
        else:
            lo, hi = limits.velocity_bounds(v, dt)
            v = min(max(0.0, lo), hi)
        new = pos + dt * v * np.array([math.cos(theta), math.sin(theta)])
        if t and v == 0.0:
            return True  # stopped, and every earlier step kept its clearance
        for before, after, need in (
                (np.linalg.norm(H[:, t + 1] - pos, axis=1),
                 np.linalg.norm(H[:, t + 1] - new, axis=1), need_h),
                (segment_distances(pos, segments), segment_distances(new, segments), need_o)):
            if np.any((after < need) & (after < before - 1e-9)):
                return False
        pos = new
    return True


def certify(m: MPCModel, w: np.ndarray, p: np.ndarray, scene: PlannerScene) -> float:
    """Largest |predicted - numeric relaxed-ORCA| human velocity over the plan (m/s); 0 when no
    human is ORCA-modelled."""
    key, cfg = m.key, m.cfg
    T, No, N = key.horizon, key.n_orca, key.n_orca + key.n_cv
    if No == 0:
        return 0.0
    U, X, H = m.unpack(w, p)
    segments = [np.asarray(s, float).reshape(2, 2) for s in scene.segments]
    radii = np.concatenate([np.asarray(scene.human_r, float),
                            [key.robot_radius]]) + cfg.orca_radius_padding
    targets = np.asarray(scene.targets, float).reshape(No, 2)
    speeds = np.asarray(scene.speeds, float).reshape(No)
    vmax = np.concatenate([np.asarray(scene.speeds, float), np.ones(N - No + 1)])
    hv = np.asarray(scene.human_v, float).reshape(N, 2).copy()
    rv = m.layout.robot_velocity(p).copy()
    worst = 0.0
    for t in range(T):
        pos = np.vstack([H[:, t], X[t, :2][None]])
        vel = np.vstack([hv, rv[None]])
        pref = np.zeros((N + 1, 2))
        pref[:No] = preferred_velocity(H[:No, t], targets, speeds, cfg.dt, cfg.human_pref_rule)
        sol = relaxed_velocities(pos, vel, pref, radii, vmax, segments,
                                 time_horizon=cfg.orca_time_horizon,
                                 time_horizon_obst=cfg.orca_time_horizon_obst, dt=cfg.dt,
                                 neighbor_dist=1e3, max_neighbors=N,
                                 slack_penalty=cfg.slack_penalty)
        pred = (H[:No, t + 1] - H[:No, t]) / cfg.dt
        worst = max(worst, float(np.max(np.abs(pred - sol.velocities[:No]))))
        hv[:No] = pred
        rv = U[t, 0] * np.array([math.cos(X[t + 1, 2]), math.sin(X[t + 1, 2])])
    return worst
