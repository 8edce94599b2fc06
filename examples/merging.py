"""Bilevel MPC example: an autonomous car merges in front of a human-driven car.

The autonomous ("ego") car drives on an on-ramp beside the human's lane and plans its
longitudinal acceleration a and its lateral rate u (lane fractions per second, lateral position
l in [0, 1], 1 = merged). The human reacts to it: at every step its acceleration is the argmin of
a convex QP that trades comfort against the gap it expects to the ego a look-ahead tau from
now, weighted by how far the ego has moved over (a driver ignores a car that stays on the ramp),

    a_h = argmin_a  w_comfort a^2 + w_gap l (gap_ahead(a) - gap_ref)^2   s.t.  a_min <= a <= a_max,
    gap_ahead(a) = gap + tau (v_e - v_h) + tau^2 / 2 (a_e - a),

so by moving over the ego makes the human brake. The ego's planner knows this response over its
horizon T: a bilevel MPC with one lower level per step. Merged means in front with a safe gap:
gap >= d_safe l - big_m (1 - l) (no constraint on the ramp, gap >= d_safe once in the lane).

Stage t holds the ego's inputs (a_t, u_t), the states after the step (x_{t+1}) and the human's
response at t (its acceleration and multipliers); the current state x_0 is a parameter, so every
stage has the same size and the library can shift a solution one stage as the next warm start.

    python examples/merging.py --steps 50 --mode realtime --plot merging.png
    python examples/merging.py --steps 50 --mode implicit   # the implicit strategy instead

prints a JSON summary of the closed loop (per-call times, iterations, converged fraction, final
gap). Only names exported by `bilevel/__init__.py` are used.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np

import bilevel as bl

MODES = ("realtime", "implicit", "ipopt")
STATE = ("s_ego", "v_ego", "lateral", "s_human", "v_human")  # x = (s_e, v_e, l, s_h, v_h)


@dataclass(frozen=True)
class MergeConfig:
    """Horizon, vehicle limits, the human's QP and the ego's objective (SI units)."""

    horizon: int = 10
    dt: float = 0.2
    ego_accel: tuple[float, float] = (-4.0, 2.5)
    lateral_rate: float = 0.6  # |u| <= this, lane fractions per second
    human_accel: tuple[float, float] = (-4.0, 2.0)
    w_comfort: float = 1.0
    w_gap: float = 0.5
    lookahead: float = 1.0  # tau: the human judges the gap it expects in tau seconds
    gap_ref: float = 12.0  # the gap the human wants to the car it lets in
    d_safe: float = 8.0  # required gap once merged (front to front; car length 5 m)
    big_m: float = 40.0
    v_ref: float = 27.0  # the ego's desired speed
    q_lateral: float = 4.0
    q_speed: float = 0.2
    r_accel: float = 0.1
    r_lateral: float = 1.0
    start: tuple[float, ...] = (0.0, 25.0, 0.0, 3.0, 25.0)  # ego 3 m behind, both at 25 m/s


def human_response(cfg: MergeConfig, state: np.ndarray, a_ego: float) -> float:
    """The human's acceleration: the QP's argmin in closed form (1-D, strictly convex: the
    stationary point clipped to the bounds)."""
    s_e, v_e, lat, s_h, v_h = (float(v) for v in state)
    tau = cfg.lookahead
    k = 0.5 * tau**2
    c = s_e - s_h + tau * (v_e - v_h) + k * a_ego - cfg.gap_ref
    a = cfg.w_gap * lat * k * c / (cfg.w_comfort + cfg.w_gap * lat * k**2)
    return float(np.clip(a, *cfg.human_accel))


def step(cfg: MergeConfig, state: np.ndarray, a_ego: float, u: float, a_human: float
         ) -> np.ndarray:
    """The state after one step of both cars (constant accelerations over dt)."""
    s_e, v_e, lat, s_h, v_h = (float(v) for v in state)
    dt = cfg.dt
    return np.array([s_e + dt * v_e + 0.5 * dt**2 * a_ego, v_e + dt * a_ego,
                     min(max(lat + dt * u, 0.0), 1.0),
                     s_h + dt * v_h + 0.5 * dt**2 * a_human, v_h + dt * a_human])


def human_lower_level(cfg: MergeConfig) -> bl.ConvexLowerLevel:
    """The human's QP as a parametric lower level: parameters (gap, v_e - v_h, a_e, l)."""
    a = ca.SX.sym("a_h")
    q = ca.SX.sym("q", 4)
    gap, dv, a_e, lat = q[0], q[1], q[2], q[3]
    tau = cfg.lookahead
    gap_ahead = gap + tau * dv + 0.5 * tau**2 * (a_e - a)
    lo, hi = cfg.human_accel
    return bl.ConvexLowerLevel(
        variables=a, parameters=q,
        objective=cfg.w_comfort * a**2 + cfg.w_gap * lat * (gap_ahead - cfg.gap_ref) ** 2,
        inequalities=[a - hi, lo - a], inequality_names=["a_max", "a_min"],
        parameter_bounds=([-np.inf, -np.inf, -np.inf, 0.0], [np.inf, np.inf, np.inf, 1.0]),
        name="human")


@dataclass
class MergeMPC:
    """The declared bilevel MPC and its symbols (read and written by expression)."""

    cfg: MergeConfig
    problem: bl.BilevelProblem
    x0: ca.SX  # parameter: the current state
    accel: list[ca.SX] = field(default_factory=list)  # a_t, stage t
    lateral_rate: list[ca.SX] = field(default_factory=list)  # u_t, stage t
    states: list[ca.SX] = field(default_factory=list)  # x_{t+1}, stage t
    humans: list[bl.LowerLevelHandle] = field(default_factory=list)  # response at t, stage t


def build_problem(cfg: MergeConfig) -> MergeMPC:
    """The bilevel MPC over cfg.horizon steps, declared stage by stage."""
    human = human_lower_level(cfg)
    prob = bl.BilevelProblem(name="merging")
    x0 = prob.parameter("x0", len(STATE), value=cfg.start)
    mpc = MergeMPC(cfg, prob, x0)
    dt, k = cfg.dt, 0.5 * cfg.dt**2
    prev, cost = x0, 0
    for t in range(cfg.horizon):
        with prob.stage(t):
            a = prob.variable(f"a_{t}", lb=cfg.ego_accel[0], ub=cfg.ego_accel[1])
            u = prob.variable(f"u_{t}", lb=-cfg.lateral_rate, ub=cfg.lateral_rate)
            x = prob.variable(f"x_{t + 1}", len(STATE), lb=[-np.inf, 0, 0, -np.inf, 0],
                              ub=[np.inf, 40, 1, np.inf, 40])
            s_e, v_e, lat, s_h, v_h = (prev[i] for i in range(len(STATE)))
            h = prob.add_lower_level(human, ca.vertcat(s_e - s_h, v_e - v_h, a, lat),
                                     name=f"human_{t}")
            # the state after the step, an explicit definition (for every strategy but the
            # implicit one exactly the equality rows x - f(...) = 0; the implicit strategy
            # evaluates it forward)
            prob.define(x, ca.vertcat(s_e + dt * v_e + k * a, v_e + dt * a, lat + dt * u,
                                      s_h + dt * v_h + k * h.y, v_h + dt * h.y),
                        name=f"dynamics_{t}")
            gap = x[0] - x[3]
            prob.subject_to(gap - cfg.d_safe * x[2] + cfg.big_m * (1 - x[2]), lb=0,
                            ub=np.inf, name=f"merge_gap_{t}")
        cost += (cfg.q_lateral * (x[2] - 1) ** 2 + cfg.q_speed * (x[1] - cfg.v_ref) ** 2
                 + cfg.r_accel * a**2 + cfg.r_lateral * u**2)
        mpc.accel.append(a)
        mpc.lateral_rate.append(u)
        mpc.states.append(x)
        mpc.humans.append(h)
        prev = x
    prob.minimize(cost)
    return mpc


def rollout_guess(mpc: MergeMPC, state: np.ndarray) -> np.ndarray:
    """A start w0 for the first call: the ego coasts on the ramp, the human answers."""
    cfg, x = mpc.cfg, np.asarray(state, dtype=float)
    values = []
    for t in range(cfg.horizon):
        a_h = human_response(cfg, x, 0.0)
        x = step(cfg, x, 0.0, 0.0, a_h)
        values += [(mpc.states[t], x), (mpc.humans[t].y, a_h)]
    return mpc.problem.initial_guess(values)


def fill_last_stage(mpc: MergeMPC):
    """The shift's callback: the new last stage is one more step of the shifted plan's last
    state with the ego coasting and the human answering (written by expression)."""
    cfg, prob = mpc.cfg, mpc.problem
    i_prev, i_last = prob.index_of(mpc.states[-2]), prob.index_of(mpc.states[-1])
    i_a, i_u = prob.index_of(mpc.accel[-1]), prob.index_of(mpc.lateral_rate[-1])
    i_h = prob.index_of(mpc.humans[-1].y)

    def fill(w: np.ndarray) -> None:
        x = w[i_prev]
        a_h = human_response(cfg, x, 0.0)
        w[i_a], w[i_u], w[i_h] = 0.0, 0.0, a_h
        w[i_last] = step(cfg, x, 0.0, 0.0, a_h)

    return fill


@dataclass
class StepRecord:
    """One closed-loop step: the state before it, the applied inputs, the call's numbers."""

    state: list[float]
    a_ego: float
    u: float
    a_human: float
    predicted_a_human: list[float]  # the plan's human response at stage t = 0..T-1
    predicted_a_ego: list[float]  # the plan's ego accelerations
    predicted_states: list[list[float]]  # the plan's states x_1..x_T
    call_ms: float  # the whole call: shift, solve (and fallback), reading the inputs
    shift_ms: float
    split_ms: dict[str, float]  # a real-time answer's function evaluations / QP / rest
    iterations: int
    converged: bool
    answered_by: str


def closed_loop(cfg: MergeConfig | None = None, steps: int = 50, mode: str = "realtime",
                mpc: MergeMPC | None = None, solver: bl.BilevelSolver | None = None,
                options: bl.RealTimeOptions | None = None
                ) -> tuple[list[StepRecord], np.ndarray]:
    """Run the MPC in closed loop; returns the records and the final state.

    mode "realtime": the previous plan shifted one stage (`BilevelSolver.shift`) is the warm
    start of a real-time call (`BilevelSolver.solve_realtime` with `options`; IPOPT if it does
    not converge); the first call is IPOPT's. mode "implicit": the same, with the implicit
    strategy (`bilevel.ImplicitSolver`: the human's QP solved at every iterate, only the ego's
    inputs as variables) instead of the real-time iterations. mode "ipopt": every call is the
    IPOPT reference `solve` from the shifted plan.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; available: {list(MODES)}")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    cfg = cfg or MergeConfig()
    mpc = mpc or build_problem(cfg)
    solver = solver or make_solver(mpc)
    fill = fill_last_stage(mpc)
    implicit = bl.ImplicitSolver(mpc.problem, certify=False) if mode == "implicit" else None
    state = np.asarray(cfg.start, dtype=float)
    records: list[StepRecord] = []
    result = None
    for _ in range(steps):
        t0 = time.perf_counter()
        shift_ms = 0.0
        if result is None:
            result, by = solver.solve(state, rollout_guess(mpc, state)), "ipopt"
        else:
            warm = solver.shift(result, fill=fill)
            shift_ms = 1e3 * (time.perf_counter() - t0)
            result, by = plan_call(solver, mode, state, warm, options, implicit)
        a_ego = float(result.value(mpc.accel[0]))
        u = float(result.value(mpc.lateral_rate[0]))
        call_ms = 1e3 * (time.perf_counter() - t0)  # the diagnostics below are not timed
        a_human = human_response(cfg, state, a_ego)
        stats = result.mpcc_result.stats  # filled by real-time answers only
        split = {k: 1e3 * float(stats[f"{k}_s"]) for k in ("eval", "forward", "derivatives",
                                                            "qp", "overhead")
                 if f"{k}_s" in stats}
        records.append(StepRecord(
            [float(v) for v in state], a_ego, u, a_human,
            [float(result.value(h.y)) for h in mpc.humans],
            [float(result.value(a)) for a in mpc.accel],
            [[float(v) for v in result.value(x)] for x in mpc.states],
            call_ms, shift_ms, split,
            int(result.mpcc_result.iterations), bool(result.success), by))
        state = step(cfg, state, a_ego, u, a_human)
    return records, state


def make_solver(mpc: MergeMPC) -> bl.BilevelSolver:
    """The solver of the example: Scholtes' relaxation on IPOPT, no certificates per call."""
    return bl.BilevelSolver(mpc.problem, "scholtes", certify=False)


def plan_call(solver: bl.BilevelSolver, mode: str, state: np.ndarray, warm: bl.BilevelResult,
              options: bl.RealTimeOptions | None = None,
              implicit: bl.ImplicitSolver | None = None) -> tuple[bl.BilevelResult, str]:
    """One MPC call from a shifted warm start; returns the answer and who gave it. In
    "realtime" and "implicit" mode a call that does not converge falls back to IPOPT from the
    same start."""
    if mode == "realtime":
        res = solver.solve_realtime(state, warm=warm, options=options)
        if res.success:
            return res, "realtime"
    if mode == "implicit":
        res = implicit.solve(state, warm=warm)
        if res.success:
            return res, "implicit"
    return solver.solve(state, warm.w), "ipopt"


def summary(cfg: MergeConfig, records: list[StepRecord], final: np.ndarray, mode: str,
            build_s: float) -> dict:
    """The JSON summary: per-call times (the first, IPOPT, call apart), iterations, converged
    fraction and how the merge went."""
    ms = np.array([r.call_ms for r in records[1:]] or [records[0].call_ms])
    split: dict[str, list[float]] = {}
    for r in records[1:]:
        for k, v in r.split_ms.items():
            split.setdefault(k, []).append(v)
    lat = np.array([r.state[2] for r in records] + [final[2]])
    gaps = np.array([r.state[0] - r.state[3] for r in records] + [final[0] - final[3]])
    merged = np.flatnonzero(lat >= 0.999)
    margin = gaps - cfg.d_safe * lat + cfg.big_m * (1 - lat)
    return {
        "mode": mode, "steps": len(records), "horizon": cfg.horizon, "dt": cfg.dt,
        "build_s": round(build_s, 4),
        "first_call_ms": round(records[0].call_ms, 3),
        "median_ms": round(float(np.median(ms)), 3),
        "p95_ms": round(float(np.percentile(ms, 95)), 3),
        "median_iterations": float(np.median([r.iterations for r in records[1:]] or [0])),
        "converged_fraction": float(np.mean([r.converged for r in records])),
        "answered_by": {k: sum(r.answered_by == k for r in records) for k in MODES
                        if any(r.answered_by == k for r in records)},
        "median_shift_ms": round(float(np.median([r.shift_ms for r in records[1:]] or [0])), 4),
        "median_split_ms": {k: round(float(np.median(v)), 4) for k, v in split.items()},
        "merged_at_step": int(merged[0]) if merged.size else None,
        "final_gap_m": round(float(gaps[-1]), 4),
        "final_lateral": round(float(lat[-1]), 4),
        "min_safety_margin_m": round(float(margin.min()), 4),
        "human_min_accel": round(min(r.a_human for r in records), 4),
        "human_final_speed": round(float(final[4]), 4),
    }


def plot(records: list[StepRecord], final: np.ndarray, cfg: MergeConfig, path: str) -> None:
    """Gap, lateral position and both accelerations over time, written to `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = cfg.dt * np.arange(len(records) + 1)
    states = np.array([r.state for r in records] + [list(final)])
    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    ax[0].plot(t, states[:, 0] - states[:, 3], label="gap s_ego - s_human")
    ax[0].axhline(cfg.d_safe, color="k", ls=":", label="d_safe")
    ax[0].set_ylabel("m")
    ax[1].plot(t, states[:, 2], label="ego lateral position (1 = merged)")
    ax[2].step(t[:-1], [r.a_ego for r in records], where="post", label="ego a")
    ax[2].step(t[:-1], [r.a_human for r in records], where="post", label="human a (QP argmin)")
    ax[2].set_ylabel("m/s^2")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.legend(loc="best")
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--horizon", type=int, default=10)
    parser.add_argument("--mode", choices=MODES, default="realtime")
    parser.add_argument("--plot", default=None, help="write a plot (PNG) to this path")
    args = parser.parse_args(argv)
    cfg = MergeConfig(horizon=args.horizon)
    t0 = time.perf_counter()
    mpc = build_problem(cfg)
    solver = make_solver(mpc)
    build_s = time.perf_counter() - t0
    records, final = closed_loop(cfg, args.steps, args.mode, mpc, solver)
    out = summary(cfg, records, final, args.mode, build_s)
    out["config"] = asdict(cfg)
    print(json.dumps(out, indent=2))
    if args.plot:
        plot(records, final, cfg, args.plot)
    return out


if __name__ == "__main__":
    main()
