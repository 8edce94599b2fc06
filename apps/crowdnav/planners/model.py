"""The SICNav MPC as a `bilevel.BilevelProblem` (built once per structure).

Upper level (paper section IV): unicycle robot with inputs u_t = (v_t, w_t), single-shooting
rollout with the simulator's discretisation (``crowdnav.robot``), stage cost on the position
error to a carrot point, terminal weight beta, input and rate bounds, soft robot-human and
robot-segment clearance constraints (slack s >= 0, penalty ``a s + b s^2``).

Lower levels: for every ORCA-modelled human j and step t = 0..T-1, one instance of the
registered relaxed-ORCA model ``"orca"`` whose parameters are the predicted joint state at t:
the human's position and velocity, its preferred velocity towards its target (a function of
the predicted position), the other humans, the robot (position and Cartesian velocity
``v_{t-1} (cos theta_t, sin theta_t)``) and the segments. Human positions advance with the
lower-level velocities, ``p_{t+1} = p_t + dt v_t``. CVMM humans move at constant velocity.
The KKT system is derived by the library; nothing here writes it.

Parameter vector (see :class:`ParameterLayout`)::

    [x, y, theta, v_prev, vr_x, vr_y, goal (2),
     per ORCA human: p (2), v (2), target (2), speed (1),
     per CVMM human: p (2), v (2),
     per segment: a (2), b (2)]
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from types import SimpleNamespace

import casadi as ca
import numpy as np

import bilevel as bl
import crowdnav.orca.lower_level  # noqa: F401  (registers the "orca_rows" lower-level model)
from crowdnav.crowd_rules import preferred_velocity
from crowdnav.orca.lower_level import agent_row_kernel, segment_row_kernel
from crowdnav.robot import UnicycleLimits

from .config import PlannerConfig, structure_fields


@dataclass(frozen=True)
class StructureKey:
    """What fixes the symbolic problem: horizon, human split, segment count, radii and the
    cost/limit constants (human goals and speeds are parameters)."""

    horizon: int
    n_orca: int
    n_cv: int
    n_segments: int
    robot_radius: float
    human_radii: tuple[float, ...]
    config: tuple
    limits: tuple

    def digest(self) -> str:
        blob = json.dumps(asdict(self), sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


def config_constants(cfg: PlannerConfig) -> tuple:
    """The model constants that enter the symbolic problem (`structure_fields("model")`; the
    horizon is a `StructureKey` field of its own)."""
    return tuple(getattr(cfg, f) for f in structure_fields("model") if f != "horizon")


@dataclass(frozen=True)
class ParameterLayout:
    n_orca: int
    n_cv: int
    n_segments: int

    @property
    def size(self) -> int:
        return 8 + 7 * self.n_orca + 4 * self.n_cv + 4 * self.n_segments

    def pack(self, robot_state, robot_velocity, goal, orca_p, orca_v, orca_target, orca_speed,
             cv_p, cv_v, segments) -> np.ndarray:
        parts = [np.ravel(robot_state), np.ravel(robot_velocity), np.ravel(goal)]
        for j in range(self.n_orca):
            parts += [orca_p[j], orca_v[j], orca_target[j], [orca_speed[j]]]
        for j in range(self.n_cv):
            parts += [cv_p[j], cv_v[j]]
        parts += [np.ravel(segments)]
        out = np.concatenate([np.asarray(x, float).ravel() for x in parts])
        assert out.size == self.size
        return out

    def robot_state(self, p: np.ndarray) -> np.ndarray:
        """(x, y, theta, v_prev) of a packed vector."""
        return p[0:4]

    def robot_velocity(self, p: np.ndarray) -> np.ndarray:
        return p[4:6]

    def goal(self, p: np.ndarray) -> np.ndarray:
        return p[6:8]

    def segments(self, p: np.ndarray) -> np.ndarray:
        """(n_segments, 2, 2) segment end points of a packed vector."""
        return p[self.size - 4 * self.n_segments:].reshape(self.n_segments, 2, 2)


@lru_cache(maxsize=64)
def _orca_rows_model(n_agent_rows: int, n_segment_rows: int, slack_penalty: float):
    return bl.registry.create("orca_rows", n_agent_rows=n_agent_rows,
                              n_segment_rows=n_segment_rows, slack_penalty=slack_penalty)


class MPCModel:
    """The declared bilevel problem of one structure plus index maps and helper functions.

    Attributes: ``problem`` (BilevelProblem), ``handles[j][t]`` (lower-level handles),
    ``layout`` (ParameterLayout), functions ``outputs(w, p) -> (controls (T,2), robot states
    (T+1,3), human positions (N,T+1,2))``.
    """

    def __init__(self, key: StructureKey, cfg: PlannerConfig, limits: UnicycleLimits):
        self.key, self.cfg, self.limits = key, cfg, limits
        self.layout = ParameterLayout(key.n_orca, key.n_cv, key.n_segments)
        self.problem = bl.BilevelProblem(name=f"sicnav_{key.digest()}")
        # the phases declare in this order (variables, robot, humans, costs): the decision
        # vector and the constraint rows keep one layout
        par = self._parameters()
        var = self._variables()
        robot = self._robot(par, var)
        humans = self._humans(par, var, robot)
        self.objective = self._costs(par, var, robot, humans)
        self.problem.minimize(self.objective)
        self._index_maps(var)
        self._helpers(par, var, robot, humans)

    # --- the declared problem ------------------------------------------------------------------
    def _parameters(self) -> SimpleNamespace:
        """Named slices of the one parameter vector P (layout: `ParameterLayout`)."""
        No, Nc, S = self.key.n_orca, self.key.n_cv, self.key.n_segments
        P = self.problem.parameter("P", self.layout.size)
        par = SimpleNamespace(P=P, x0=P[0:4], vr0=P[4:6], goal=P[6:8], h_p=[], h_v=[],
                              h_tgt=[], h_spd=[], c_p=[], c_v=[])
        off = 8
        for _ in range(No):
            par.h_p.append(P[off:off + 2])
            par.h_v.append(P[off + 2:off + 4])
            par.h_tgt.append(P[off + 4:off + 6])
            par.h_spd.append(P[off + 6])
            off += 7
        for _ in range(Nc):
            par.c_p.append(P[off:off + 2])
            par.c_v.append(P[off + 2:off + 4])
            off += 4
        par.segs = [P[off + 4 * i: off + 4 * i + 4] for i in range(S)]
        return par

    def _variables(self) -> SimpleNamespace:
        """Controls, clearance slacks and the lifted states. Multiple shooting: robot state,
        robot velocity and ORCA-human positions at t = 1..T are variables tied by equality
        rows, so every ORCA half-plane's arguments are a few variables (the half-planes are
        `bilevel` kernels)."""
        prob, lim, key = self.problem, self.limits, self.key
        T, No, S = key.horizon, key.n_orca, key.n_segments
        N = No + key.n_cv
        u = prob.variable("u", 2 * T, lb=[lim.v_min, -lim.w_max] * T,
                          ub=[lim.v_max, lim.w_max] * T)
        self.u = u
        return SimpleNamespace(
            u=u,
            s_h=prob.variable("s_h", N * T, lb=0.0) if N * T else None,
            s_o=prob.variable("s_o", S * T, lb=0.0) if S else None,
            X_l=prob.variable("x_robot", 3 * T),
            V_l=prob.variable("v_robot", 2 * T),
            P_l=prob.variable("p_humans", 2 * No * T) if No else None,
            lifted_vars=[], lifted_exprs=[],  # var == expr(w, p): how warm starts fill them
        )

    def _robot(self, par: SimpleNamespace, var: SimpleNamespace) -> SimpleNamespace:
        """Unicycle dynamics (shooting rows), Cartesian velocities, the speed-rate bounds."""
        prob, lim, dt, T = self.problem, self.limits, self.cfg.dt, self.key.horizon
        u, x0 = var.u, par.x0
        xs, ys, ths = [x0[0]], [x0[1]], [x0[2]]
        vr = [par.vr0]
        for t in range(T):
            v, w = u[2 * t], u[2 * t + 1]
            th = ths[-1] + dt * w
            nxt = ca.vertcat(xs[-1] + dt * v * ca.cos(th), ys[-1] + dt * v * ca.sin(th), th)
            xt, vt = var.X_l[3 * t:3 * t + 3], var.V_l[2 * t:2 * t + 2]
            vel_expr = v * ca.vertcat(ca.cos(xt[2]), ca.sin(xt[2]))
            # explicit definitions: for every solve but the implicit one exactly the equality
            # rows xt - nxt = 0 and vt - vel_expr = 0 (same rows, same order)
            prob.define(xt, nxt, name=f"dynamics_t{t + 1}")
            prob.define(vt, vel_expr, name=f"robot_velocity_t{t + 1}")
            var.lifted_vars += [xt, vt]
            # (the fill uses the new heading, so one pass sets both)
            var.lifted_exprs += [nxt, v * ca.vertcat(ca.cos(nxt[2]), ca.sin(nxt[2]))]
            xs.append(xt[0])
            ys.append(xt[1])
            ths.append(xt[2])
            vr.append(vt)
        v_seq = ca.vertcat(x0[3], u[0::2])
        prob.subject_to(v_seq[1:] - v_seq[:-1], lb=-lim.deceleration * dt,
                        ub=lim.acceleration * dt, name="rate")
        return SimpleNamespace(xs=xs, ys=ys, ths=ths, vr=vr,
                               pr=[ca.vertcat(xs[t], ys[t]) for t in range(T + 1)])

    def _humans(self, par: SimpleNamespace, var: SimpleNamespace,
                robot: SimpleNamespace) -> SimpleNamespace:
        """ORCA humans: a relaxed-ORCA lower level per human and step whose argmin velocity
        moves it; constant-velocity humans: positions as parameters' functions."""
        prob, cfg, key = self.problem, self.cfg, self.key
        T, No, Nc, S = key.horizon, key.n_orca, key.n_cv, key.n_segments
        N, dt = No + Nc, cfg.dt
        pad = cfg.orca_radius_padding
        hr = np.asarray(key.human_radii, float)
        pos = ([[par.h_p[j]] for j in range(No)]
               + [[par.c_p[j] + t * dt * par.c_v[j] for t in range(T + 1)] for j in range(Nc)])
        vel = [[par.h_v[j]] for j in range(No)] + [[par.c_v[j]] * (T + 1) for j in range(Nc)]
        self.handles: list[list[bl.LowerLevelHandle]] = [[] for _ in range(No)]
        agent_k = agent_row_kernel(cfg.orca_time_horizon, dt)
        seg_k = segment_row_kernel(cfg.orca_time_horizon_obst, cfg.obstacle_range_cutoff)
        ll = _orca_rows_model(N, S, cfg.slack_penalty)
        pr, vr = robot.pr, robot.vr
        for t in range(T):
            if No:
                # the half-planes of every ORCA human at step t: agent rows (other humans,
                # then the robot), then segment rows
                agent_args, seg_args = [], []
                for j in range(No):
                    for i in (i for i in range(N) if i != j):
                        agent_args.append(ca.vertcat(pos[j][t], vel[j][t], pos[i][t], vel[i][t],
                                                     hr[j] + hr[i] + 2 * pad))
                    agent_args.append(ca.vertcat(pos[j][t], vel[j][t], pr[t], vr[t],
                                                 hr[j] + key.robot_radius + 2 * pad))
                    for i in range(S):
                        seg_args.append(ca.vertcat(pos[j][t], vel[j][t], par.segs[i],
                                                   hr[j] + pad, par.h_spd[j]))
                if t == 0:  # the current state: parameters only, nothing to differentiate
                    a_rows = [agent_k(a) for a in agent_args]
                    s_rows = [seg_k(a) for a in seg_args]
                else:
                    a_rows = prob.kernel(agent_k, agent_args, name=f"agent_rows_t{t}")
                    s_rows = prob.kernel(seg_k, seg_args, name=f"segment_rows_t{t}") if S else []
            for j in range(No):
                vpref = preferred_velocity(pos[j][t], par.h_tgt[j], par.h_spd[j], dt,
                                           cfg.human_pref_rule, xp=ca)
                q = ca.vertcat(vpref, *a_rows[N * j:N * (j + 1)], *s_rows[S * j:S * (j + 1)],
                               par.h_spd[j])
                self.handles[j].append(prob.add_lower_level(ll, parameters=q, name=f"h{j}_t{t}"))
            for j in range(No):
                h = self.handles[j][t]
                pj = var.P_l[2 * (No * t + j): 2 * (No * t + j) + 2]
                prob.define(pj, pos[j][t] + dt * h.y[0:2], name=f"human{j}_motion_t{t + 1}")
                var.lifted_vars.append(pj)
                var.lifted_exprs.append(pos[j][t] + dt * h.y[0:2])
                pos[j].append(pj)
                vel[j].append(h.y[0:2])
        return SimpleNamespace(pos=pos, vel=vel, radii=hr)

    def _costs(self, par: SimpleNamespace, var: SimpleNamespace, robot: SimpleNamespace,
               humans: SimpleNamespace):
        """Tracking cost to the carrot, control effort, and the soft clearance constraints
        (human discs, wall segments) with their exact penalties."""
        prob, cfg, key = self.problem, self.cfg, self.key
        T, S, N = key.horizon, key.n_segments, key.n_orca + key.n_cv
        u, pr, goal = var.u, robot.pr, par.goal
        qp = cfg.q_position
        cost = 0
        for t in range(T):
            e = pr[t] - goal
            cost += qp * ca.sumsqr(e) + cfg.r_v * u[2 * t] ** 2 + cfg.r_w * u[2 * t + 1] ** 2
        cost += cfg.beta * qp * ca.sumsqr(pr[T] - goal)
        a, b = cfg.penalty_linear, cfg.penalty_quadratic
        k = 0
        for t in range(1, T + 1):
            for j in range(N):
                d = key.robot_radius + humans.radii[j] + cfg.human_margin
                s = var.s_h[k]
                prob.subject_to(ca.sumsqr(pr[t] - humans.pos[j][t]) + s, lb=d * d, ub=np.inf,
                                name=f"human{j}_t{t}")
                cost += a * s + b * s * s
                k += 1
        clear = key.robot_radius + cfg.obstacle_margin
        k = 0
        for t in range(1, T + 1):
            for i in range(S):
                A, B = par.segs[i][0:2], par.segs[i][2:4]
                e = B - A
                lam = ca.fmin(ca.fmax(ca.dot(pr[t] - A, e) / ca.fmax(ca.sumsqr(e), 1e-12), 0), 1)
                s = var.s_o[k]
                prob.subject_to(ca.sumsqr(pr[t] - (A + lam * e)) + s, lb=clear * clear,
                                ub=np.inf, name=f"segment{i}_t{t}")
                cost += a * s + b * s * s
                k += 1
        return cost

    # --- index maps and helper functions --------------------------------------------------------
    def _index_maps(self, var: SimpleNamespace) -> None:
        """Positions in w of what the warm start writes (the library's index API)."""
        prob, key = self.problem, self.key
        T, S, N = key.horizon, key.n_segments, key.n_orca + key.n_cv
        self.n_u = 2 * T
        self.n_sh = N * T
        self.n_so = S * T
        self.n_x = int(prob.x.numel())
        self.n_w = int(prob.decision_vector().numel())
        self.u_index = prob.index_of(var.u)
        slacks = [s for s in (var.s_h, var.s_o) if s is not None]
        self.slack_index = (prob.index_of(ca.vertcat(*slacks)) if slacks
                            else np.zeros(0, dtype=int))
        self.velocity_index = [[prob.index_of(h.y[0:2]) for h in row] for row in self.handles]
        self.ll_slack_index = [[prob.index_of(h.y[2]) for h in row] for row in self.handles]
        self.multiplier_index = [[prob.index_of(h.lam) for h in row] for row in self.handles]

    def _helpers(self, par: SimpleNamespace, var: SimpleNamespace, robot: SimpleNamespace,
                 humans: SimpleNamespace) -> None:
        """Compiled functions of (w, p): lifted-variable fills, outputs, lower-level rows."""
        prob, key = self.problem, self.key
        T, N = key.horizon, key.n_orca + key.n_cv
        w, P = prob.decision_vector(), par.P
        # how a warm start fills the lifted variables: states (one step per pass) and kernel
        # outputs (the half-planes at the current states)
        self._state_index = prob.index_of(ca.vertcat(*var.lifted_vars))
        self._state_fun = bl.BufferedFunction(ca.Function(
            "lift_states", [w, P], [ca.densify(ca.vertcat(*var.lifted_exprs))]))
        # per step t: the kernel blocks of that step (names end in "_t{t}"), so a rollout
        # evaluates each step's half-planes once instead of all of them at every step
        self._kernel_steps: dict[int | None, tuple[np.ndarray, ca.Function]] = {}
        for t in [None, *range(1, T)]:
            blocks = [kb for kb in prob.kernels if t is None or kb.name.endswith(f"_t{t}")]
            idx = np.concatenate([kb.outputs for kb in blocks]) if blocks else np.zeros(0, int)
            expr = [kb.values() for kb in blocks]
            self._kernel_steps[t] = (idx, bl.BufferedFunction(ca.Function(
                f"lift_kernels_{t}", [w, P],
                [ca.densify(ca.vertcat(*expr)) if expr else ca.SX(0, 1)])))
        pos = humans.pos
        human_pos = ca.horzcat(*[ca.horzcat(*pos[j]) for j in range(N)]) if N else ca.SX(2, 0)
        self.outputs = ca.Function(
            "outputs", [w, P],
            [ca.reshape(var.u, 2, T),
             ca.vertcat(ca.horzcat(*robot.xs), ca.horzcat(*robot.ys), ca.horzcat(*robot.ths)),
             human_pos],
        )
        self._outputs = bl.BufferedFunction(ca.Function(
            "outputs_dense", [w, P], [ca.densify(e) for e in self.outputs.call([w, P])]))
        # the rows (n, rho) of each lower level from its parameters (warm start, certificate)
        self._ll_params = {
            t: bl.BufferedFunction(ca.Function(
                f"ll_params_{t}", [w, P],
                [ca.densify(ca.horzcat(*[h.parameters for h in hs]))] if hs else [ca.SX(0, 0)]))
            for t, hs in [(None, prob.lower_levels)]
            + [(t, [row[t] for row in self.handles]) for t in range(T)]
        }
        self._ll_shape = {t: (f.fun.size1_out(0), f.fun.size2_out(0))
                          for t, f in self._ll_params.items()}

    def fill_lifted(self, w: np.ndarray, p: np.ndarray, passes: int = 1,
                    step: int | None = None) -> np.ndarray:
        """Set the lifted variables of w (in place) from its controls and lower-level
        velocities: ``passes`` sweeps of the state equations (each fixes one more step of the
        chain), then the half-plane kernels at those states: all of them (``step=None``) or
        step ``step``'s (none for a step without kernels, e.g. 0 or T). Returns w."""
        for _ in range(passes):
            w[self._state_index] = self._state_fun(w, p)[0]
        idx, fun = self._kernel_steps.get(step, (np.zeros(0, int), None))
        if idx.size:
            w[idx] = fun(w, p)[0]
        return w

    def lower_level_parameters(self, w: np.ndarray, p: np.ndarray,
                               step: int | None = None) -> np.ndarray:
        """(n_p, n) parameters at (w, p) of every instance in handle order, or of step
        ``step``'s instances (human order)."""
        return self._ll_params[step](w, p)[0].reshape(self._ll_shape[step], order="F").copy()

    def unpack(self, w: np.ndarray, p: np.ndarray):
        """controls (T, 2), robot states (T+1, 3), human positions (N, T+1, 2)."""
        U, X, H = self._outputs(w, p)
        T = self.key.horizon
        N = self.key.n_orca + self.key.n_cv
        U = U.reshape(2, T, order="F").T.copy()
        X = X.reshape(3, T + 1, order="F").T.copy()
        H = (H.reshape(2, N * (T + 1), order="F").reshape(2, N, T + 1).transpose(1, 2, 0).copy()
             if N else np.zeros((0, T + 1, 2)))
        return U, X, H


def rows_function(ll: bl.ConvexLowerLevel, n_linear: int) -> ca.Function:
    """(q) -> (normals (n_linear, 2), rho (n_linear,)) of a relaxed-ORCA model's linear rows
    ``rho - n^T v (- xi) <= 0`` (the first n_linear inequalities)."""
    g = ll.g[:n_linear]
    J = ca.jacobian(g, ll.y)
    zero = ca.DM.zeros(ll.n_y)
    normals = -ca.substitute(J[:, 0:2], ll.y, zero)
    rho = ca.substitute(g, ll.y, zero)
    agent = -ca.substitute(J[:, 2], ll.y, zero)
    return ca.Function("rows", [ll.p], [ca.densify(normals), ca.densify(rho), ca.densify(agent)])
