"""Closed-loop timing of a planner in doorway scenarios, with the Opti/IPOPT baseline solved
on the same recorded instances (``crowdnav bench-planner``)."""

from __future__ import annotations

import logging

import numpy as np

from crowdnav.planners.sicnav import BRANCHES
from crowdnav.policies.base import PlannerPolicy
from crowdnav.sim.validation import require_int

from .episode import rollout

log = logging.getLogger(__name__)


class _Collecting(PlannerPolicy):
    """A planner as a policy that keeps every `PlanResult` it produced."""

    def __init__(self, planner) -> None:
        super().__init__(planner)
        self.results: list = []

    def act(self, obs, privileged=None):
        out = super().act(obs, privileged)
        self.results.append(self.last)
        return out


def planner_episode(planner, env, scenario: int, max_steps: int | None = None):
    """Run one episode of `planner` with `crowdnav.experiments.rollout` (at most `max_steps`
    robot steps; None: until it ends); returns (the `PlanResult` of every step, the record)."""
    agent = _Collecting(planner)
    record = rollout(env, agent, int(scenario), max_steps=max_steps)
    return agent.results, record


def bench_planner(planner_name: str = "sicnav-p", humans: int = 3, horizon: int = 4,
                  episodes: int = 3, *, max_steps: int | None = 60, baseline_solves: int = 20,
                  first_scenario: int = 0, family: str = "doorway", **config) -> dict:
    """The JSON of ``crowdnav bench-planner`` (see the issue): times of whole planner calls,
    in ``family`` test scenarios (one of `crowdnav.sim.scenarios.FAMILIES`). ``fallbacks``
    counts the calls not answered by the solver (``branches`` splits them)."""
    for name, value, low in (("humans", humans, 1), ("horizon", horizon, 1),
                             ("episodes", episodes, 1), ("baseline_solves", baseline_solves, 0),
                             ("first_scenario", first_scenario, 0)):
        require_int(name, value, low, ValueError)
    require_int("max_steps", max_steps, 1, ValueError, optional=True)
    from crowdnav.planners.sicnav import SICNavPlanner
    from crowdnav.planners.solver import OptiBaseline
    from crowdnav.sim import CrowdNavEnv
    from crowdnav.sim.metrics import episode_metrics

    planner = SICNavPlanner(planner_name, horizon=horizon, **config)
    env = CrowdNavEnv(family, humans=humans, split="test")
    # build (and compile) outside the timing, as the cache does in a long-running process
    obs, info = env.reset(options={"scenario": first_scenario})
    planner(obs, info)
    times, results, metrics = [], [], []
    for e in range(episodes):
        res, record = planner_episode(planner, env, first_scenario + e, max_steps)
        results += res
        times += [r.total_time_s for r in res]
        metrics.append(episode_metrics(record))
    t = np.array(times) * 1e3
    out = {
        "planner": planner_name, "humans": humans, "horizon": horizon, "solves": len(results),
        "family": family,
        "median_ms": float(np.median(t)), "p95_ms": float(np.percentile(t, 95)),
        "max_ms": float(np.max(t)),
        "converged_fraction": float(np.mean([r.converged for r in results])),
        "fallback_fraction": float(np.mean([r.branch != "solver" for r in results])),
        "certified_fraction": float(np.mean([bool(r.certified) for r in results
                                             if r.branch == "solver"] or [0.0])),
        "baseline_median_ms": None,
    }
    out["fallbacks"] = int(sum(r.branch != "solver" for r in results))
    out["branches"] = {b: int(sum(r.branch == b for r in results)) for b in BRANCHES}
    out["budget_hits"] = int(sum(bool(r.info.get("budget_hit")) for r in results))
    out["solve_median_ms"] = float(np.median([r.solve_time_s for r in results]) * 1e3)
    # which solve produced each answer ("realtime", "active_set", "mpcc"; the last one tried)
    kinds = [r.status.split(":")[0] for r in results if ":" in r.status]
    out["answered_by"] = {k: kinds.count(k) for k in sorted(set(kinds))}
    # every call that ran the real-time iterations, whether or not they answered it
    rt = [r.info.get("realtime_stats") or {} for r in results]
    rt = [s for s in rt if s.get("iterations")]
    if rt:
        # the real-time iterations split evaluations / QP / rest; the implicit strategy's
        # split forward passes (of which lower-level solves) / derivatives / QP / rest
        keys = [k for k in ("eval_s", "forward_s", "lower_level_s", "derivatives_s", "qp_s",
                            "overhead_s") if all(k in s for s in rt)]
        per_it = {k: float(np.median([s[k] / s["iterations"] for s in rt]) * 1e3)
                  for k in keys}
        out["realtime"] = {
            "calls": len(rt),
            "converged_fraction": float(np.mean([s["converged"] for s in rt])),
            "median_iterations": float(np.median([s["iterations"] for s in rt])),
            "per_iteration_ms": {k[:-2]: v for k, v in per_it.items()},
            "median_ms": float(np.median([s["total_s"] for s in rt]) * 1e3),
        }
    out["outside_solve_median_ms"] = float(np.median(
        [r.total_time_s - r.solve_time_s for r in results]) * 1e3)
    out["median_iterations"] = float(np.median([r.iterations for r in results]))
    out["episodes"] = episodes
    out["success_rate"] = float(np.mean([m.success for m in metrics]))
    out["collision_steps"] = int(sum(m.collision_steps for m in metrics))
    out["steps"] = int(sum(m.total_steps for m in metrics))
    cfg = planner.config
    out["config"] = {"solve_mode": cfg.solve_mode,
                     "interactive_neighbours": cfg.interactive_neighbours,
                     "strategy": cfg.strategy, "backend": cfg.backend, "compile": cfg.compile,
                     "sigma": list(cfg.sigma), "realtime_iterations": cfg.realtime_iterations,
                     "iterations": cfg.iterations,
                     "accept_unconverged": cfg.accept_unconverged,
                     "active_set_rounds": cfg.active_set_rounds,
                     # the planner fields this run changed (keywords)
                     "changed": {k: v for k, v in config.items()}}
    if baseline_solves and results:
        recs = [r for r in results if "instance" in r.info]
        inst = [r.info["instance"] for r in recs]
        rng = np.random.default_rng(0)
        pick = rng.choice(len(inst), size=min(baseline_solves, len(inst)), replace=False)
        baselines: dict[int, OptiBaseline] = {}
        bt, agree, both, agree_d, both_d = [], 0, 0, 0, 0
        for i in sorted(pick):
            b, p, w0 = inst[i]
            if id(b) not in baselines:
                baselines[id(b)] = OptiBaseline(b.nlp, planner.config.sigma[-1])
            bl_solver = baselines[id(b)]
            w_b, ok_b, dt_b = bl_solver.solve(p, w0)
            bt.append(dt_b * 1e3)
            # the same penalty MPCC on our solver, and the default (active-set) answer
            fast = b.nlp.solve(p, w0)
            if ok_b and fast.success:
                both += 1
                agree += int(np.max(np.abs(w_b[:2] - fast.w[:2])) <= 1e-3)
            if ok_b and recs[i].branch == "solver":
                both_d += 1
                agree_d += int(np.max(np.abs(w_b[:2] - recs[i].controls[0])) <= 1e-3)
        out["baseline_median_ms"] = float(np.median(bt))
        out["baseline_p95_ms"] = float(np.percentile(bt, 95))
        out["baseline_solves"] = len(bt)
        out["first_control_agreement"] = None if not both else agree / both
        out["first_control_agreement_default"] = None if not both_d else agree_d / both_d
        out["speedup_median"] = out["baseline_median_ms"] / out["median_ms"]
    return out

