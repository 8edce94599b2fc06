"""Planner options: one validated dataclass shared by SICNav-p, SICNav-np and MPC-CVMM."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import bilevel as bl
from crowdnav.orca.params import ORCA_RADIUS_PADDING, ORCA_TIME_HORIZON, ORCA_TIME_HORIZON_OBST

PREDICTIONS = ("orca", "cvmm")
HUMAN_PREF_RULES = ("arrive", "relax")
BACKENDS = tuple(bl.NLP_BACKENDS)  # the library's lists: one home for each choice list
STRATEGIES = tuple(bl.LOCAL_STRATEGIES)
FORCE = (None, "failure", "timeout")
SOLVE_MODES = ("mpcc", "active_set", "realtime", "implicit")
MISSING_PRIVILEGED = ("error", "estimate")
STREAK_COUNTS = ("any", "standing")
ITERATIONS = {"realtime": 8, "implicit": 1}
"""Iterations per call of the real-time and implicit modes when ``realtime_iterations`` is None
(docs/planner.md, session 7: 8 real-time iterations converge on their branch in most calls;
one implicit iteration per call, a real-time iteration in acados' sense, already meets the
quality bar and is the fastest configuration that does)."""


PARTS = ("model", "solver", "scene")
"""What each `PlannerConfig` field is about: "model" (a constant of the symbolic MPC problem),
"solver" (how it is solved), "scene" (how an observation becomes the problem's parameters:
predictions, privileged information, estimates, neighbours, the warm start's robot policy)."""


def _field(part: str, default: object, builds: bool, factory=None):
    """A dataclass field with its part and whether it keys the built (compiled) structure."""
    meta = {"part": part, "builds": builds}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def _model(default: object):
    return _field("model", default, True)  # every model constant is in the symbolic problem


def _solver(default: object = None, *, builds: bool = False, factory=None):
    return _field("solver", default, builds, factory)


def _scene(default: object):
    return _field("scene", default, False)


@dataclass(frozen=True)
class PlannerConfig:
    """Everything that parameterises the MPC (SI units, horizon in steps). Each field belongs
    to one of `PARTS` (``fields_of(part)``); the fields marked ``builds`` key the cache of
    built structures (`structure_fields`), so a change to any other field reuses the build.

    Cost ``sum_t e_t^T Q e_t + u_t^T R u_t + beta e_T^T Q e_T`` on the robot position error to
    the carrot point; soft collision constraints with penalty ``linear * s + quadratic * s^2``.
    """

    dt: float = _model(0.25)
    horizon: int = _model(4)
    q_position: float = _model(1.0)
    """Q = diag(q, q, 0, 0) on (x, y, theta, v_prev)."""
    beta: float = _model(100.0)
    r_v: float = _model(0.0)
    r_w: float = _model(0.1)
    carrot_speed: float = _scene(0.9)
    """The carrot point is at most carrot_speed * horizon * dt ahead of the robot."""
    human_margin: float = _model(0.03)
    """d_j = r_robot + r_human + human_margin."""
    obstacle_margin: float = _model(0.05)
    """Robot-segment clearance r_robot + obstacle_margin."""
    penalty_linear: float = _model(100.0)
    penalty_quadratic: float = _model(1.0e5)
    """Exact penalty ``a s + b s^2`` on the clearance slacks (why these values:
    docs/design-notes.md, "Clearance penalty")."""
    predictions: str = _scene("orca")
    """"orca": relaxed-ORCA lower levels (SICNav); "cvmm": constant velocity (MPC-CVMM)."""
    privileged: bool = _scene(True)
    """SICNav-p: true human goals and speeds (passed in); False: SICNav-np estimates."""
    missing_privileged: str = _scene("error")
    """SICNav-p called without the human goals or preferred speeds: "error" raises a
    ValueError naming what is missing; "estimate" uses SICNav-np's estimates for what is missing
    (goals ``p + goal_lookahead * v``, speed ``assumed_speed``)."""
    goal_lookahead: float = _scene(2.0)
    """SICNav-np goal estimate p + goal_lookahead * v (s); the original's 2 s (3 s before)."""
    assumed_speed: float = _scene(0.5)
    """SICNav-np preferred and maximum speed (m/s), the original's ``human_v_max_assumption``
    (1.5 before); also the speed SICNav-p uses when the true speed is unknown."""
    interactive_neighbours: int | None = _scene(None)
    """Model only the K nearest humans with ORCA lower levels, the rest with CVMM."""
    # --- human ORCA model (defaults: `crowdnav.orca.params`, as the simulated ORCA humans) ---
    orca_time_horizon: float = _model(ORCA_TIME_HORIZON)
    orca_time_horizon_obst: float = _model(ORCA_TIME_HORIZON_OBST)
    orca_radius_padding: float = _model(ORCA_RADIUS_PADDING)
    """Added to every radius in the ORCA model, as the simulated ORCA humans do."""
    human_pref_rule: str = _model("arrive")
    """How the modelled humans approach their targets (`crowd_rules.preferred_velocity`): "arrive"
    (full speed, landing on the target in one step) or "relax" (the simulated ORCA humans'
    rule in the doorway family: the offset itself once within the preferred speed)."""
    slack_penalty: float = _model(100.0)
    """Relaxed-ORCA slack penalty M of the lower levels (and of the certificate's numeric
    solve). Smaller than the ORCA module's 1e6 default: agent-row multipliers are 2 M xi, and
    with 1e6 they reach 1e5 in contact states, which wrecks the MPCC's conditioning."""
    robot_orca_time_horizon: float = _scene(1.0)
    """Time horizon of the robot's own ORCA policy in the warm start."""
    # --- solver ---
    solve_mode: str = _solver("implicit")
    """Which solve comes first (`SOLVE_MODES`). "implicit" (default since session 7): the
    library's reduced-space strategy (`bilevel.ImplicitSolver`: the humans' relaxed ORCA
    solved numerically inside each iteration and differentiated on its active sets, the states
    evaluated forward, a dense QP over the controls and clearance slacks), with
    ``accept_unconverged`` and ``unconverged_streak``, IPOPT's branch solve when its answer is
    not usable: the fastest mode that meets the quality bar of `docs/planner.md` (50 doorway
    test scenes, N = 3 and 5, against "mpcc"). "realtime": Gauss-Newton SQP iterations on the
    warm start's lower-level branch (`bilevel.MPCCSolver.solve_realtime`), re-branched up to
    ``active_set_rounds`` times, IPOPT's branch solve when they do not converge (the default
    before). "mpcc": the penalty MPCC (``strategy``), the answer plain IPOPT gives on the same
    problem, then the branch solve if it fails. "active_set": IPOPT on the branch first (a
    branch-local answer, exact complementarity), then the penalty MPCC. With
    ``fallback_solve`` the second solve runs when the first fails, before the cascade falls
    back to the warm start."""
    fallback_solve: bool = _solver(True)
    realtime_iterations: int | None = _solver(None)
    """SQP iterations per call at most in the real-time mode (per re-branching round) and the
    implicit mode; None: the mode's default, `ITERATIONS` (8 real-time iterations, which
    converge on their branch; 1 implicit one, whose answer is accepted unconverged)."""
    realtime_dual_tol: float = _solver(1e-4)
    """Scaled dual residual of a converged real-time answer (its primal residual must be within
    ``tol``): the level IPOPT accepts here as "acceptable" (``100 * tol``)."""
    accept_unconverged: bool = _solver(True)
    """Implicit mode: use the implicit iterations' answer also when they stop unconverged
    (line search stalled or ``realtime_iterations`` reached) if it is feasible (violation
    <= 1e-5, every lower level solved; its predictions are relaxed-ORCA argmins by
    construction) and passes the planner's tests (an objective no worse than the warm start's,
    the certificate); otherwise the fallback solve runs. Such answers count as not converged
    (`PlanResult.converged`)."""
    unconverged_streak: int = _solver(3)
    """With ``accept_unconverged``: after this many consecutive calls answered by unconverged
    implicit answers (default 3; 0: no limit) the next call runs longer
    (``streak_iterations``) or refuses them. An answer "no worse than the warm start" can be a
    standing plan call after call (doorway test scene 136, N = 5: 350 of 360 steps frozen
    without a limit; 28 steps, none frozen, with the default)."""
    streak_iterations: int = _solver(8)
    """What the call at the ``unconverged_streak`` limit does: k > 0 (default 8): its implicit
    iterations run up to max(k, ``iterations``) and their answer is used under the usual tests
    (IPOPT's branch solve only if it is rejected); the streak then starts again, unless that
    answer is still unconverged and standing: then the next call refuses unconverged answers.
    0: the call at the limit refuses them, so IPOPT's branch solve answers it (if
    ``fallback_solve``; with 3 iterations at N = 5, T = 8: p95 1586 against 350 ms for 8,
    docs/planner_benchmark_session7_streak.jsonl)."""
    retry_iterations: int = _solver(8)
    """Implicit mode: when the first implicit answer is not usable (the planner's tests
    reject it), run the implicit iterations once more from the same start, up to max(k,
    ``iterations``) (default 8), before IPOPT's branch solve; 0: straight to IPOPT (at N = 5,
    T = 8 IPOPT then answers 7 of 42 calls instead of 2, p95 406 against 149 ms,
    docs/planner.md, session 7)."""
    streak_counts: str = _solver("any")
    """Which accepted unconverged answers ``unconverged_streak`` counts (`STREAK_COUNTS`):
    "any", or only "standing" ones, whose command's speed is below the frozen-robot speed of
    the metrics (`crowdnav.sim.metrics.FROZEN_SPEED`): the failure the limit is for."""
    active_set_rounds: int = _solver(2)
    """Re-branching rounds after the first branch solve, in the real-time and active-set modes
    (`bilevel.ActiveSetSolver.rebranch`: biactive pairs whose fixed side's multiplier says it
    wants to grow switch sides). Without them the real-time mode froze more at N = 5 (mean
    navigation time 6.35 s against 5.63 s with 2 rounds and 5.42 s for "mpcc")."""
    strategy: str = _solver("penalty", builds=True)
    backend: str = _solver("ipopt", builds=True)
    sigma: tuple[float, ...] = _solver((1e-3,), builds=True)
    """Relaxation values tried in order (a warm-started homotopy that starts small); for
    "penalty" sigma = 1 / penalty weight on sum G_i H_i."""
    comp_tol: float = _solver(1e-3, builds=True)
    """Largest natural complementarity residual of an accepted plan (the certificate then
    checks the predictions themselves)."""
    tol: float = _solver(1e-6, builds=True)
    max_iter: int = _solver(200, builds=True)
    time_budget: float | None = _solver(None, builds=True)
    """Seconds per planner call (None: no budget). Every solve gets the call's deadline (start
    + budget) and IPOPT stops at the first iteration past it; a late answer is not used. A call
    overruns by about one solver iteration (docs/planner.md); the call that builds a structure
    is not bounded."""
    obstacle_range_cutoff: bool = _model(False)
    """Model RVO2's obstacle range (segments beyond ``tau_obst v_max + r`` add no line): exact,
    but the rows jump there. False keeps the lines (continuous, an approximation the
    certificate checks)."""
    side_slacks: bool = _solver(True, builds=True)
    """Lift the lower levels' primal sides G = -g to slacks s >= 0 (``with_side_slacks``): the
    penalty products s * lam stay nonnegative along IPOPT's path."""
    compile: bool = _solver(True, builds=True)
    """Compile the ORCA half-plane kernels' value, Jacobian and Hessian to C with gcc (once per
    (tau, dt): cached on disk, shared by every structure); falls back to CasADi's VM with a
    warning when gcc is missing or fails."""
    cache_dir: str | None = _scene(None)
    certify: bool = _solver(True)
    """Check every accepted plan against the numeric relaxed ORCA (cheap: T batched solves)."""
    certify_tol: float = _solver(1e-3)
    force: str | None = _scene(None)
    """Test hook: "failure" makes every solve fail, "timeout" makes every solve late."""
    nlp_options: dict = _solver(builds=True, factory=dict)

    def __post_init__(self) -> None:
        def bad(name: str, expected: str) -> ValueError:
            return ValueError(f"PlannerConfig.{name} must be {expected}, got "
                              f"{getattr(self, name)!r}")

        def number(v) -> bool:  # a real number, not a bool (True would read as 1)
            return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

        for name in ("dt", "q_position", "beta", "carrot_speed", "tol", "certify_tol", "comp_tol",
                     "orca_time_horizon", "orca_time_horizon_obst", "robot_orca_time_horizon",
                     "assumed_speed", "goal_lookahead", "slack_penalty", "realtime_dual_tol"):
            if not (number(getattr(self, name)) and getattr(self, name) > 0):
                raise bad(name, "a finite number > 0")
        for name in ("r_v", "r_w", "human_margin", "obstacle_margin", "penalty_linear",
                     "penalty_quadratic", "orca_radius_padding"):
            if not (number(getattr(self, name)) and getattr(self, name) >= 0):
                raise bad(name, "a finite number >= 0")
        for name, low in (("horizon", 1), ("max_iter", 1), ("active_set_rounds", 0),
                          ("unconverged_streak", 0), ("streak_iterations", 0),
                          ("retry_iterations", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise bad(name, f"an integer >= {low}")
        k = self.realtime_iterations
        if k is not None and (isinstance(k, bool) or not isinstance(k, int) or k < 1):
            raise bad("realtime_iterations", "None or an integer >= 1")
        k = self.interactive_neighbours
        if k is not None and (isinstance(k, bool) or not isinstance(k, int) or k < 0):
            raise bad("interactive_neighbours", "None or an integer >= 0")
        for name in ("privileged", "fallback_solve", "obstacle_range_cutoff", "side_slacks",
                     "compile", "certify", "accept_unconverged"):
            if not isinstance(getattr(self, name), bool):
                raise bad(name, "True or False")
        for name, choices in (("predictions", PREDICTIONS), ("human_pref_rule", HUMAN_PREF_RULES),
                              ("solve_mode", SOLVE_MODES), ("backend", BACKENDS),
                              ("strategy", STRATEGIES), ("force", FORCE),
                              ("missing_privileged", MISSING_PRIVILEGED),
                              ("streak_counts", STREAK_COUNTS)):
            if getattr(self, name) not in choices:
                raise bad(name, f"one of {choices}")
        if not (isinstance(self.sigma, tuple | list) and self.sigma
                and all(number(s) and s >= 0 for s in self.sigma)):
            raise bad("sigma", "a non-empty tuple of finite numbers >= 0")
        object.__setattr__(self, "sigma", tuple(self.sigma))  # hashable: a cache key
        if self.time_budget is not None and not (number(self.time_budget)
                                                 and self.time_budget > 0):
            raise bad("time_budget", "None or a finite number of seconds > 0")
        if self.cache_dir is not None and not isinstance(self.cache_dir, str):
            raise bad("cache_dir", "None or a path string")
        if not isinstance(self.nlp_options, dict):
            raise bad("nlp_options", "a dict of CasADi nlpsol options")

    @property
    def iterations(self) -> int:
        """The iteration limit of this configuration's first solve (``realtime_iterations``,
        or the mode's default `ITERATIONS`; 8 for the IPOPT modes, where it is unused)."""
        if self.realtime_iterations is not None:
            return self.realtime_iterations
        return ITERATIONS.get(self.solve_mode, ITERATIONS["realtime"])

    def with_(self, **changes) -> PlannerConfig:
        return replace(self, **changes)

    def part(self, name: str) -> dict:
        """The fields of part `name` (one of `PARTS`) and their values."""
        return {f: getattr(self, f) for f in fields_of(name)}


def fields_of(part: str) -> tuple[str, ...]:
    """Names of the `PlannerConfig` fields of `part` (one of `PARTS`), in declaration order."""
    if part not in PARTS:
        raise ValueError(f"part must be one of {PARTS}, got {part!r}")
    return tuple(f.name for f in fields(PlannerConfig) if f.metadata["part"] == part)


def structure_fields(part: str) -> tuple[str, ...]:
    """The fields of `part` that key the built structure (model constants, NLP build options)."""
    return tuple(f.name for f in fields(PlannerConfig)
                 if f.metadata["part"] == part and f.metadata["builds"])


def sicnav_p(**changes) -> PlannerConfig:
    """SICNav-p: ORCA predictions with the true human goals and preferred speeds."""
    return PlannerConfig(predictions="orca", privileged=True, **changes)


def sicnav_np(**changes) -> PlannerConfig:
    """SICNav-np: ORCA predictions with goals p + 2 s * v and speed 0.5 m/s (the original's)."""
    return PlannerConfig(predictions="orca", privileged=False, **changes)


def mpc_cvmm(**changes) -> PlannerConfig:
    """MPC-CVMM: the same MPC with constant-velocity predictions. Solved by the real-time
    mode: without lower levels its SQP converges on the smooth NLP in most calls and is as fast
    as the implicit mode, whose 3 unconverged iterations cost this baseline 6.6 % navigation
    time at N = 3 (50 doorway test scenes, docs/planner.md, session 7)."""
    return PlannerConfig(**{"predictions": "cvmm", "solve_mode": "realtime", **changes})


PAPER_CONFIGURATION = {
    "orca_time_horizon": 2.5, "orca_time_horizon_obst": 1.5, "human_pref_rule": "relax",
}  # fmt: skip
"""Where the original SICNav planner (``sicnav/``, the paper's code) differs from our default:
its model of the humans has tau 2.5 s and tau_obst 1.5 s (``policy.config [humans]``) and
the relax-style preferred velocity (``orca_casadi.py``). Everything else is already ours, read
from the code that runs rather than from the config file: human margin 0.03
(``rob_rad_buffer`` 0.02 + 0.01), obstacle margin 0.05 (``mpc_env.py``; ``rob_stat_buffer``
is never read), ORCA radii the observed 0.3 + 0.02, the cost 0.5 |p - p_ref|^2 per stage,
100x at the end, and 0.05 w^2 (our 0.1 relative to the position term; the config file's
q_theta, q_v_prev, ..., term_q_coeff 75 are read only by the repository's later
``sicnav_diffusion`` planner), robot limits 0.95 m/s both ways, 60 deg/s, +0.5 / -1.5 m/s^2.
Not carried over: its maximum human speed of 1.2 m/s (our model's maximum is the preferred
speed) and its slack weights."""


CONFIGURATIONS = {"default": {}, "paper": PAPER_CONFIGURATION}
"""Named field sets that any variant (`PRESETS`) can start from: ``make_planner("sicnav-p",
configuration="paper")``."""


PRESETS = {"sicnav-p": sicnav_p, "sicnav-np": sicnav_np, "mpc-cvmm": mpc_cvmm}
