"""The SICNav planner (SICNav-p, SICNav-np) and MPC-CVMM: observation -> (v, w) + plan.

Each call: build (or fetch from the cache) the structure for (horizon, human split, segment
count, radii, ORCA speeds), pack the parameters, compute the feasible warm start (the altered
ORCA rollout and, from the second call on, the previous plan shifted by one step), solve the
relaxed MPCC from the better of the two, and walk the fallback cascade::

    solver plan (converged, or with ``accept_unconverged`` an unconverged implicit answer;
                 feasible, certified, not worse than the warm start, in budget)
    -> ORCA warm-start plan -> shifted previous plan -> brake within the deceleration limit

where a fallback plan is used only if it keeps its clearance to the predicted humans and the
walls (`warm_start.keeps_clearance`). The returned command is always finite and inside the
input and rate limits; `PlanResult.branch` says which branch produced it. The first fallback of
an episode, and the first call whose time budget cut the solve short, are logged as warnings
(`logging`, not `warnings`: a warnings filter set to "error" would turn them into exceptions
inside the control loop, where the planner must still return a command).
"""

from __future__ import annotations

import logging
import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

import bilevel as bl
from crowdnav.robot import UnicycleLimits
from crowdnav.sim.metrics import FROZEN_SPEED
from crowdnav.sim.observation import Observation

from .config import CONFIGURATIONS, PRESETS, PlannerConfig, structure_fields
from .model import MPCModel, StructureKey, config_constants
from .scene import PlannerScene, carrot_on_route, find_doorway, human_targets, route
from .solver import MPCCNLP, SolveOutcome
from .warm_start import Rollout, certify, keeps_clearance

log = logging.getLogger(__name__)

BRANCHES = ("solver", "warm_start", "shifted", "brake")

STATIC_SPEED = 1e-3
"""A human whose preferred (and so maximum) speed is at most this (m/s) is predicted standing
still (a constant-velocity human at zero velocity): its relaxed-ORCA lower level with a speed
disc of radius ~0 has no KKT point whenever one of its rows binds."""

DEADLINE_STATUSES = ("User_Requested_Stop", "Maximum_WallTime_Exceeded", "deadline")
"""Solver statuses of a solve stopped by the time budget (IPOPT's stop callback or its own wall
time limit, the real-time iterations' deadline)."""


@dataclass
class PlanResult:
    """One planner call: the command and what produced it.

    plan: robot positions (T, 2) for t = 1..T; controls (T, 2); predictions: human positions
    (N, T, 2) for t = 1..T in observation order; branch: one of BRANCHES.
    """

    command: np.ndarray
    branch: str
    plan: np.ndarray
    controls: np.ndarray
    predictions: np.ndarray
    solve_time_s: float = 0.0
    total_time_s: float = 0.0
    converged: bool = False
    certificate: float | None = None
    certified: bool | None = None
    status: str = ""
    iterations: int = 0
    objective: float = math.nan
    warm_objective: float = math.nan
    info: dict = field(default_factory=dict)


class _Built:
    """A structure's model, rollout helper and NLP (the cache entry)."""

    def __init__(self, key: StructureKey, cfg: PlannerConfig, limits: UnicycleLimits):
        t0 = time.perf_counter()
        self.model = MPCModel(key, cfg, limits)
        self.rollout = Rollout(self.model)
        self.nlp = MPCCNLP(self.model, cfg)
        self.build_time_s = time.perf_counter() - t0


_CACHE: OrderedDict[tuple, _Built] = OrderedDict()
CACHE_SIZE = 16


def _built(key: StructureKey, cfg: PlannerConfig, limits: UnicycleLimits) -> _Built:
    build = cfg.part("solver")
    ck = (key, *(repr(sorted(v.items()) if isinstance(v, dict) else v)  # order-free dicts
                 for v in (build[f] for f in structure_fields("solver"))))
    if ck in _CACHE:
        _CACHE.move_to_end(ck)
        return _CACHE[ck]
    b = _Built(key, cfg, limits)
    _CACHE[ck] = b
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    log.info("built structure %s in %.2f s", key.digest(), b.build_time_s)
    return b


def built_structures() -> list[str]:
    """Digests of the structures built in this process (most recently used last). A structure
    is built once per (horizon, human split, segment count, radii, model and NLP-build
    options) and reused by every planner with those; at most `CACHE_SIZE` are kept."""
    return [key[0].digest() for key in _CACHE]


def clear_built_structures() -> None:
    """Forget the built structures (the next call rebuilds; compiled kernels stay on disk)."""
    _CACHE.clear()


def brake_command(v_prev: float, limits: UnicycleLimits, dt: float) -> np.ndarray:
    """Slow down towards 0 as fast as the rate limits allow, no turning."""
    lo, hi = limits.velocity_bounds(v_prev, dt)
    return np.array([min(max(0.0, lo), hi), 0.0])


class SICNavPlanner:
    """A policy: ``planner(obs, info) -> (v, w)``; ``planner.plan(obs, ...) -> PlanResult``.

    SICNav-p needs the human goals and preferred speeds (``info["human_goals"]``,
    ``info["human_preferred_speeds"]`` from the simulator, or the ``human_goals`` /
    ``human_speeds`` arguments of :meth:`plan`): without them it raises a ValueError, unless
    ``missing_privileged="estimate"``. SICNav-np and MPC-CVMM need neither.
    """

    def __init__(self, config: PlannerConfig | str | None = None,
                 limits: UnicycleLimits | None = None, configuration: str = "default",
                 **changes):
        name = config if isinstance(config, str) else "sicnav"
        if isinstance(config, str):
            if config not in PRESETS:
                raise ValueError(f"unknown planner {config!r}; known: {sorted(PRESETS)}")
            if configuration not in CONFIGURATIONS:
                raise ValueError(f"unknown configuration {configuration!r}; known: "
                                 f"{sorted(CONFIGURATIONS)}")
            config = PRESETS[config](**{**CONFIGURATIONS[configuration], **changes})
        elif configuration != "default":
            raise ValueError(f"configuration={configuration!r} needs a planner name "
                             f"(e.g. 'sicnav-p'), not a PlannerConfig")
        elif config is None:
            config = PlannerConfig(**changes)
        elif changes:
            config = config.with_(**changes)
        self.config = config
        self.limits = limits or UnicycleLimits()
        self.name = name  # the preset's name, or "sicnav" for a PlannerConfig
        # this planner's real-time options (passed per call: the cached structure is shared
        # by planners whose options differ)
        self._realtime_options = bl.RealTimeOptions(
            max_iter=config.iterations, tol=config.tol,
            dual_tol=config.realtime_dual_tol, rebranch_rounds=config.active_set_rounds)
        # the second-order reduced Hessian: with Gauss-Newton's the unicycle rollout's
        # curvature is lost and the iterations converge linearly (N = 3, T = 4: 30 iterations
        # where the second-order model needs 3-6, docs/realtime-plan.md)
        self._implicit_options = bl.ImplicitOptions(
            max_iter=config.iterations, tol=config.tol,
            dual_tol=config.realtime_dual_tol, hessian="second_order")
        self.reset()

    def reset(self) -> None:
        """Forget the previous plan (call between episodes)."""
        self._prev_controls: np.ndarray | None = None
        self._unconverged_streak = 0  # consecutive calls on accepted unconverged answers
        self._refuse_next = False  # the next call refuses unconverged answers (see _streak)
        self._prev_key: StructureKey | None = None
        self.last: PlanResult | None = None
        self._warned: set[str] = set()  # the warnings given this episode (once each)

    def __call__(self, obs, info: dict | None = None) -> np.ndarray:
        info = info or {}
        res = self.plan(obs, info.get("human_goals"), info.get("human_preferred_speeds"))
        return res.command

    # --- the `crowdnav.policies.Policy` protocol ---------------------------------------------
    def act(self, obs, privileged: dict | None = None) -> tuple[float, float]:
        """The command (v, w) for `obs`; `privileged` is the env's info (SICNav-p reads the
        human goals and preferred speeds from it)."""
        v, w = self(obs, privileged)
        return float(v), float(w)

    def annotations(self) -> dict:
        """The last call's plan, predictions and solver statistics, for the episode record."""
        res = self.last
        if res is None:
            return {}
        stats = {"branch": str(res.branch), "converged": bool(res.converged),
                 "certified": None if res.certified is None else bool(res.certified),
                 "iterations": int(res.iterations)}  # wall times: the record's decision_times
        return {"plan": res.plan, "predictions": res.predictions, "policy_stats": stats}

    # --- scene -------------------------------------------------------------------------------
    def _privileged(self, n: int, goals, speeds):
        """The human goals (n, 2) and preferred speeds (n,) SICNav-p plans with, checked; None
        for what the planner does not use or (``missing_privileged="estimate"``) estimates."""
        cfg = self.config
        if not (cfg.privileged and cfg.predictions == "orca" and n > 0
                and cfg.interactive_neighbours != 0):
            return None, None
        missing = [name for name, v in (("human goals (info['human_goals'])", goals),
                                        ("preferred speeds (info['human_preferred_speeds'])",
                                         speeds)) if v is None]
        if missing and cfg.missing_privileged == "error":
            raise ValueError(
                f"sicnav-p (privileged=True) needs the humans' goals and preferred speeds; "
                f"missing: {' and '.join(missing)}. Call planner(obs, info) with the simulator's "
                f"info, or plan(obs, human_goals, human_speeds); or set "
                f"missing_privileged='estimate' to estimate them as SICNav-np does")
        if goals is not None:
            g = np.asarray(goals, float)
            if g.shape not in ((n, 2), (2 * n,)) or not np.all(np.isfinite(g)):
                raise ValueError(f"human_goals must be {n} finite (x, y) points, one per human, "
                                 f"got {goals!r}")
            goals = g.reshape(n, 2)
        if speeds is not None:
            v = np.asarray(speeds, float)
            if v.shape not in ((n,), (n, 1)) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"human_speeds (preferred speeds) must be {n} finite numbers "
                                 f">= 0, one per human, got {speeds!r}")
            speeds = v.reshape(n)
        return goals, speeds

    def _scene(self, o: Observation, goals, speeds):
        cfg, lim = self.config, self.limits
        N = o.n_humans
        hp, hv = o.human_positions.reshape(N, 2), o.human_velocities.reshape(N, 2)
        door = find_doorway(o.obstacles)
        targets = hp + cfg.goal_lookahead * hv if goals is None else human_targets(hp, goals,
                                                                                  door)
        spd = np.full(N, cfg.assumed_speed) if speeds is None else speeds
        static = spd <= STATIC_SPEED
        if static.any():  # standing humans: constant (zero) velocity
            hv = np.where(static[:, None], 0.0, hv)
        movers = [j for j in range(N) if not static[j]]
        if cfg.predictions == "cvmm":
            orca = []
        elif cfg.interactive_neighbours is not None and cfg.interactive_neighbours < len(movers):
            d = np.linalg.norm(hp[movers] - o.robot_position[None], axis=1)
            near = np.argsort(d, kind="stable")[: cfg.interactive_neighbours]
            orca = sorted(movers[i] for i in near)
        else:
            orca = movers
        cv = [j for j in range(N) if j not in orca]
        order = orca + cv
        reach = cfg.carrot_speed * cfg.horizon * cfg.dt
        goal_pt = carrot_on_route(o.robot_position, route(o.robot_position, o.robot_goal, door),
                                  reach)
        key = StructureKey(
            horizon=cfg.horizon, n_orca=len(orca), n_cv=len(cv),
            n_segments=int(o.obstacles.reshape(-1, 2, 2).shape[0]),
            robot_radius=float(o.robot_radius),
            human_radii=tuple(round(float(r), 6) for r in o.human_radii[order]),
            config=config_constants(cfg), limits=(lim.v_min, lim.v_max, lim.w_max,
                                                  lim.acceleration, lim.deceleration),
        )
        v_prev = float(o.robot_command[0])
        robot_state = np.array([*o.robot_position, o.robot_heading, v_prev])
        segs = o.obstacles.reshape(-1, 2, 2)
        scene = PlannerScene(
            human_p=hp[order], human_v=hv[order], human_r=o.human_radii[order], segments=segs,
            targets=targets[orca].reshape(-1, 2), speeds=spd[orca], order=tuple(order),
            goal=goal_pt)
        return key, robot_state, scene

    # --- planning ----------------------------------------------------------------------------
    def plan(self, obs, human_goals=None, human_speeds=None) -> PlanResult:
        t_start = time.perf_counter()
        cfg, lim = self.config, self.limits
        o = obs if isinstance(obs, Observation) else Observation.from_dict(obs)
        goals, speeds = self._privileged(o.n_humans, human_goals, human_speeds)  # the caller's
        v_prev = float(o.robot_command[0])
        try:
            key, robot_state, scene = self._scene(o, goals, speeds)
            b = _built(key, cfg, lim)
            res = self._plan_built(b, o, key, robot_state, scene, t_start)
        except Exception as exc:  # the last resort: never leave the caller without a command
            log.exception("planner failed; braking")
            res = self._brake_result(o, f"error: {exc}")
            res.info["reason"] = f"error: {type(exc).__name__}"
        res.command = self._safe(res.command, v_prev)
        res.total_time_s = time.perf_counter() - t_start
        self._report(o, res)
        self.last = res
        return res

    def _report(self, o: Observation, res: PlanResult) -> None:
        """Warn once per episode that the planner runs on its fallback, and that the time
        budget cut a solve short (`reset` re-arms both)."""
        cfg = self.config
        if res.branch != "solver" and "fallback" not in self._warned:
            self._warned.add("fallback")
            reason = res.info.get("reason") or f"the solve was not accepted ({res.status})"
            log.warning("SICNav planner at t = %.2f s runs on its fallback %r: %s; "
                        "PlanResult.branch tells each call's branch (warned once per episode)",
                        o.time, res.branch, reason)
        if res.info.get("budget_hit") and "budget" not in self._warned:
            self._warned.add("budget")
            what = ("no time was left to start a solve" if "not started" in res.status
                    else f"{res.status} after {1e3 * res.solve_time_s:.1f} ms of solving")
            log.warning("SICNav planner at t = %.2f s: time_budget = %g s is below the solve "
                        "time this call needed (%s); it used the %r branch (warned once per "
                        "episode)", o.time, cfg.time_budget, what, res.branch)

    def _plan_built(self, b: _Built, o, key, robot_state, scene, t_start) -> PlanResult:
        cfg = self.config
        m, nlp = b.model, b.nlp
        lay = m.layout
        No = key.n_orca
        p = lay.pack(robot_state, o.robot_velocity, scene.goal, scene.human_p[:No],
                     scene.human_v[:No], scene.targets, scene.speeds,
                     scene.human_p[No:], scene.human_v[No:], scene.segments)
        deadline = None if cfg.time_budget is None else t_start + cfg.time_budget
        # warm starts: the ORCA rollout, and the previous plan shifted by one step; the cheaper
        # feasible one starts the solve (in every mode: starting the real-time mode from the
        # shifted plan alone raised the collision frequency 5x, docs/planner.md)
        w_orca = b.rollout.run(p, scene)
        candidates = [("warm_start", w_orca, *nlp.evaluate(w_orca, p))]
        if self._prev_controls is not None and self._prev_key == key:
            shifted = np.vstack([self._prev_controls[1:], np.full((1, 2), np.nan)])
            w_sh = b.rollout.run(p, scene, controls=shifted)
            candidates.append(("shifted", w_sh, *nlp.evaluate(w_sh, p)))
        feasible = [c for c in candidates if c[3] <= 1e-5 and c[4] <= 1e-5]
        start = min(feasible or candidates, key=lambda c: c[2])
        # solve
        t_solve = time.perf_counter()
        realtime_stats: dict = {}
        if cfg.force == "failure":
            out = SolveOutcome(start[1], False, "forced_failure", 0, math.inf, math.inf,
                               math.inf, 0.0)
        else:
            # the streak limit (a standing plan can be "no worse" call after call): this
            # call runs longer implicit iterations, or refuses unconverged answers
            at_limit = self._at_streak_limit()
            longer = at_limit and cfg.streak_iterations > 0 and not self._refuse_next
            refuse = at_limit and not longer
            max_iter = max(cfg.iterations, cfg.streak_iterations) if longer else None

            def usable(o: SolveOutcome) -> bool:
                # an unconverged answer (accept_unconverged) must pass the planner's tests
                # here, so that a rejected one still leaves the fallback solve its turn
                if refuse:
                    return False
                if not o.objective <= start[2] + 1e-6 * (1.0 + abs(start[2])):
                    return False
                if cfg.certify:
                    o.certificate = certify(m, o.w, p, scene)
                    return o.certificate <= cfg.certify_tol
                return True

            out, realtime_stats = self._solve(nlp, p, start[1], deadline, usable, max_iter)
            if cfg.force == "timeout":
                out.status, out.success, out.converged = "forced_timeout", False, False
        solve_time = time.perf_counter() - t_solve
        late = deadline is not None and time.perf_counter() > deadline
        budget_hit = late or any(s in out.status for s in DEADLINE_STATUSES)
        cert_dev = None
        accepted = out.success and not late and out.objective <= start[2] + 1e-6 * (
            1.0 + abs(start[2]))
        if accepted and cfg.certify:
            cert_dev = out.certificate if out.certificate is not None else certify(
                m, out.w, p, scene)
            accepted = cert_dev <= cfg.certify_tol
        branch, w_use, UXH, unclear, turn = None, None, None, [], 0.0
        if accepted:
            branch, w_use = "solver", out.w
            UXH = m.unpack(w_use, p)
        else:  # the feasible fallback plans in cascade order, if they keep their clearance
            for c in sorted(feasible, key=lambda c: BRANCHES.index(c[0])):
                U, X, H = m.unpack(c[1], p)
                # the clearance the ORCA warm-start robot plans for (its radius is r +
                # human_margin, to humans and walls alike; the MPC's soft obstacle_margin,
                # which the rollout does not know, froze the robot at door panels)
                if keeps_clearance(U, X, H, scene.human_r, scene.segments,
                                   key.robot_radius, cfg.human_margin, self.limits, cfg.dt):
                    branch, w_use, UXH = c[0], c[1], (U, X, H)
                    break
                if not unclear:
                    turn = float(U[0, 1])
                unclear.append(c[0])
        if w_use is None:
            why = (f"{' and '.join(unclear)} plan would lose clearance" if unclear
                   else "no feasible plan")
            self._streak(False, False)
            res = self._brake_result(o, out.status, turn)
            res.info.update(reason=why, late=late, budget_hit=budget_hit, unclear=unclear)
            res.iterations, res.solve_time_s = out.iterations, solve_time
            return res
        U, X, H = UXH
        unconverged = branch == "solver" and not out.is_converged
        self._streak(unconverged, abs(float(U[0, 0])) < FROZEN_SPEED)
        preds = np.zeros((o.n_humans, key.horizon, 2))
        preds[list(scene.order)] = H[:, 1:]
        self._prev_controls, self._prev_key = U.copy(), key
        res = PlanResult(
            command=U[0].copy(), branch=branch, plan=X[1:, :2].copy(), controls=U,
            predictions=preds, solve_time_s=solve_time, converged=out.is_converged,
            certificate=cert_dev, certified=None if cert_dev is None else bool(
                cert_dev <= cfg.certify_tol), status=out.status, iterations=out.iterations,
            objective=out.objective, warm_objective=start[2],
            info={"start": start[0], "late": late, "budget_hit": budget_hit,
                  "deadline": deadline, "call_start": t_start, "unclear": unclear,
                  "structure": key.digest(), "build_time_s": b.build_time_s,
                  "instance": (b, p, start[1]), "solve_stats": out.stats or {},
                  # the real-time iterations' own stats whenever they ran (also when a
                  # fallback solve answered)
                  "realtime_stats": realtime_stats,
                  "w": w_use, "scene": scene},
        )
        return res

    def _at_streak_limit(self) -> bool:
        return 0 < self.config.unconverged_streak <= self._unconverged_streak

    def _streak(self, unconverged: bool, standing: bool) -> None:
        """Count this call towards the streak limit (`PlannerConfig.unconverged_streak`): calls
        answered by accepted unconverged answers in a row ("standing" ones only, with
        ``streak_counts="standing"``); any other call ends the run. The call at the limit
        (longer iterations) starts it again, unless its answer is still unconverged and
        standing: then the next call refuses unconverged answers (IPOPT's branch solve), so a
        standing plan cannot repeat forever."""
        cfg = self.config
        counted = unconverged and (standing or cfg.streak_counts == "any")
        if self._at_streak_limit() and not self._refuse_next and cfg.streak_iterations > 0:
            self._refuse_next = unconverged and standing
            self._unconverged_streak = self._unconverged_streak if self._refuse_next else 0
            return
        self._refuse_next = False
        self._unconverged_streak = self._unconverged_streak + 1 if counted else 0

    def _solve(self, nlp, p: np.ndarray, w0: np.ndarray, deadline: float | None,
               usable: Callable[[SolveOutcome], bool] | None = None,
               implicit_iterations: int | None = None) -> tuple[SolveOutcome, dict]:
        """The configured solve order (see `PlannerConfig.solve_mode`) and the real-time
        iterations' stats when they ran ({} otherwise). Every solve gets the call's deadline
        (it stops there, `MPCCNLP`); none starts past it. An unconverged success
        (`PlannerConfig.accept_unconverged`) ends the order only if `usable` says so."""
        cfg = self.config
        tries = {"mpcc": ["mpcc", "active_set"], "active_set": ["active_set", "mpcc"],
                 "realtime": ["realtime", "active_set", "mpcc"],
                 "implicit": ["implicit", "active_set", "mpcc"]}[cfg.solve_mode]
        if not nlp.has_active_set_solve:  # e.g. side_slacks=False (the real-time iterations
            tries = [t for t in tries if t != "active_set"]  # add their side slacks themselves)
        if not cfg.fallback_solve:
            tries = tries[:1]
        elif cfg.solve_mode in ("realtime", "implicit"):
            tries = tries[:2]  # the penalty MPCC only when there is no faster fallback
        if cfg.solve_mode == "implicit" and cfg.retry_iterations > 0 and (
                implicit_iterations is None):
            tries.insert(1, "implicit_retry")  # longer implicit iterations before IPOPT
        if deadline is not None and not nlp.prepared:
            # the library builds some solvers on their first use (the real-time iterations'
            # QP, the exact branch NLP): build them here, in the call that builds the structure
            # and is over budget anyway, rather than in a later, budgeted call
            nlp.prepared = True
            for kind in tries:
                self._run(kind, nlp, p, w0, None)
        out, iters, realtime_stats = None, 0, {}
        for kind in tries:
            if deadline is not None and time.perf_counter() > deadline:
                if out is None:  # the warm start used the whole budget: no solve at all
                    out = SolveOutcome(w0, False, "deadline: not started", 0, math.inf,
                                       math.inf, math.inf, 0.0)
                break
            out = self._run(kind, nlp, p, w0, deadline, implicit_iterations)
            if kind in ("realtime", "implicit", "implicit_retry"):
                realtime_stats = out.stats or {}
            iters += out.iterations
            out.iterations = iters
            out.status = f"{kind}: {out.status}"
            if out.success and (out.is_converged or usable is None or usable(out)):
                break
            out.success = False
        return out, realtime_stats

    def _run(self, kind: str, nlp, p, w0, deadline,
             implicit_iterations: int | None = None) -> SolveOutcome:
        if kind == "mpcc":
            return nlp.solve(p, w0, deadline)
        if kind == "realtime":
            return nlp.solve_realtime(p, w0, self._realtime_options, deadline)
        if kind in ("implicit", "implicit_retry"):
            options = self._implicit_options
            if kind == "implicit_retry":
                implicit_iterations = max(self.config.iterations, self.config.retry_iterations)
            if implicit_iterations is not None:
                options = replace(options, max_iter=implicit_iterations)
            return nlp.solve_implicit(p, w0, options, deadline,
                                      self.config.accept_unconverged)
        return nlp.solve_active_set(p, w0, self.config.active_set_rounds, deadline)

    def _brake_result(self, o: Observation, status: str, turn: float = 0.0) -> PlanResult:
        """Brake; where the robot stands still after this step it turns by `turn` (rad/s, in
        place, so the clearance is kept: towards the heading the warm start wants, from where
        the next call may find a clear plan)."""
        cfg = self.config
        v_prev = float(o.robot_command[0])
        cmd = brake_command(v_prev, self.limits, cfg.dt)
        if cmd[0] == 0.0 and math.isfinite(turn):
            cmd[1] = min(max(turn, -self.limits.w_max), self.limits.w_max)
        T = cfg.horizon
        controls = np.zeros((T, 2))
        state = np.array([*o.robot_position, o.robot_heading])
        plan = np.zeros((T, 2))
        v = v_prev
        for t in range(T):
            controls[t] = cmd if t == 0 else brake_command(v, self.limits, cfg.dt)
            v = controls[t, 0]
            state[2] += cfg.dt * controls[t, 1]
            state = state + cfg.dt * np.array([v * math.cos(state[2]), v * math.sin(state[2]), 0])
            plan[t] = state[:2]
        preds = (o.human_positions.reshape(-1, 1, 2)
                 + cfg.dt * np.arange(1, T + 1)[None, :, None]
                 * o.human_velocities.reshape(-1, 1, 2))
        self._prev_controls = None
        return PlanResult(command=cmd, branch="brake", plan=plan, controls=controls,
                          predictions=preds, status=status)

    def _safe(self, cmd, v_prev: float) -> np.ndarray:
        """Finite and inside the input and rate limits, whatever happened."""
        lim = self.limits
        cmd = np.asarray(cmd, float).ravel()
        if cmd.size != 2 or not np.all(np.isfinite(cmd)):
            cmd = brake_command(v_prev, lim, self.config.dt)
        lo, hi = lim.velocity_bounds(v_prev, self.config.dt)
        return np.array([min(max(cmd[0], lo), hi), min(max(cmd[1], -lim.w_max), lim.w_max)])


def make_planner(name: str = "sicnav-p", configuration: str = "default",
                 **changes) -> SICNavPlanner:
    """"sicnav-p", "sicnav-np" or "mpc-cvmm", from a named configuration ("default" or
    "paper", `CONFIGURATIONS`) with field changes."""
    return SICNavPlanner(name, configuration=configuration, **changes)
