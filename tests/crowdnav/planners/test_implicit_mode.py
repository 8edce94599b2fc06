"""SICNav's implicit mode (`solve_mode="implicit"`, `bilevel.ImplicitSolver`), the default."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from crowdnav.experiments.bench_planner import planner_episode
from crowdnav.planners import make_planner
from crowdnav.planners.warm_start import certify
from crowdnav.sim.metrics import episode_metrics

import bilevel as bl


def _env(humans=3, scenario_set=None):
    if scenario_set:
        return gym.make("crowdnav/Doorway-v0", humans=humans, scenario_set=scenario_set)
    return gym.make("crowdnav/Doorway-v0", humans=humans, split="test")


def test_implicit_mode_answers_and_certifies():
    """N = 3 doorway test scene 0, converged answers only (8 iterations): the implicit
    iterations answer most calls; each answer is converged, feasible for the full MPCC and
    certified (its predictions are relaxed-ORCA argmins by construction; the certificate
    re-solves them with RVO2's lines)."""
    planner = make_planner("sicnav-p", solve_mode="implicit", accept_unconverged=False,
                           realtime_iterations=8)
    cfg = planner.config
    results, _ = planner_episode(planner, _env(), 0, 25)
    by = [r.status.split(":")[0] for r in results if r.branch == "solver"]
    assert by.count("implicit") >= 0.8 * len(results), by
    for r in results:
        st = r.info["realtime_stats"]
        assert st and 1 <= st["iterations"] <= cfg.iterations
        if r.status.startswith("implicit"):
            assert st["converged"] and st["primal_residual"] <= cfg.tol
            assert r.certified
            b, p, _ = r.info["instance"]
            assert certify(b.model, r.info["w"], p, r.info["scene"]) <= 1e-6


def test_implicit_answers_match_the_realtime_mode_on_its_instances():
    """On the instances of a real-time-mode episode (same warm starts), the converging
    implicit solve (8 iterations) reaches the real-time answer's objective: within 1e-4
    relative (both stop at the planner's dual tolerance 1e-4), or lower."""
    planner = make_planner("sicnav-p", solve_mode="realtime")
    results, _ = planner_episode(planner, _env(), 0, 12)
    cfg = planner.config
    opts = bl.ImplicitOptions(max_iter=cfg.iterations, tol=cfg.tol,
                              dual_tol=cfg.realtime_dual_tol, hessian="second_order")
    compared = 0
    for r in results:
        if r.branch != "solver" or "instance" not in r.info:
            continue
        b, p, w0 = r.info["instance"]
        out = b.nlp.solve_implicit(p, w0, opts)
        if out.success:
            compared += 1
            assert out.objective <= r.objective + 1e-4 * (1.0 + abs(r.objective))
            assert out.objective >= r.objective - 1e-2 * (1.0 + abs(r.objective))
    assert compared >= 0.8 * len(results)


def test_implicit_mode_passes_the_blocked_doorway():
    results, record = planner_episode(make_planner("sicnav-p", solve_mode="implicit"),
                                  _env(scenario_set="doorway-blocked"), 0, 70)
    m = episode_metrics(record)
    assert record.meta["terminated"] and m.success
    assert m.collision_steps == 0


def test_unconverged_implicit_answers_are_used_only_when_asked_and_feasible():
    """With one iteration per call most calls stop unconverged. Without ``accept_unconverged``
    those fall back to IPOPT's branch solve; with it (the default) the implicit answer is
    used, reported as not converged, feasible for the full MPCC and certified."""
    kept = make_planner("sicnav-p", solve_mode="implicit", realtime_iterations=1,
                        accept_unconverged=True, unconverged_streak=0)
    results, _ = planner_episode(kept, _env(), 0, 12)
    unconverged = [r for r in results if r.branch == "solver" and not r.converged]
    assert len(unconverged) >= 3
    for r in unconverged:
        assert r.status.startswith("implicit: ") and "converged" not in r.status
        assert r.certified
        b, p, _ = r.info["instance"]
        assert b.nlp.evaluate(r.info["w"], p)[1] <= 1e-5
        assert r.objective <= r.warm_objective + 1e-6 * (1.0 + abs(r.warm_objective))
    strict = make_planner("sicnav-p", solve_mode="implicit", realtime_iterations=1,
                          accept_unconverged=False, retry_iterations=0)
    results, _ = planner_episode(strict, _env(), 0, 12)
    for r in results:
        if r.branch == "solver" and r.status.startswith("implicit"):
            assert r.converged
    assert any(r.status.startswith("active_set") for r in results)


def test_an_unconverged_answer_is_made_feasible_by_its_clearance_slacks():
    """Doorway test scene 1, N = 3: after one implicit iteration the linearised clearance rows
    leave violations up to ~7e-4; the accepted answer refills the clearance slacks, so it is
    feasible, and its objective and violation are those of the w it returns (the controls and
    predictions unchanged)."""
    planner = make_planner("sicnav-p")
    results, _ = planner_episode(planner, _env(), 1, 12)
    opts = bl.ImplicitOptions(max_iter=1, tol=1e-6, dual_tol=1e-4, hessian="second_order")
    refilled = 0
    for r in results:
        if "instance" not in r.info:
            continue
        b, p, w0 = r.info["instance"]
        out = b.nlp.solve_implicit(p, w0, opts, accept_unconverged=True)  # builds the solver
        raw = b.nlp.implicit.solve(p, w0, options=opts).mpcc_result
        if raw.success or raw.constraint_violation <= 1e-5:
            continue
        refilled += 1
        assert out.success and not out.is_converged
        objective, violation, _ = b.nlp.evaluate(out.w, p)
        assert violation <= 1e-5 and out.violation == violation and out.objective == objective
        slacks = b.model.slack_index
        keep = np.ones(out.w.size, bool)
        keep[slacks] = False
        np.testing.assert_array_equal(out.w[keep], raw.w[keep])
    assert refilled >= 2


def test_a_rejected_unconverged_answer_leaves_the_fallback_solve_its_turn():
    """`_solve` on a stub NLP: an unconverged implicit success ends the solve order only if
    the planner's tests pass (`usable`); otherwise the branch solve runs and answers."""
    from crowdnav.planners.solver import SolveOutcome

    class Stub:
        has_active_set_solve, prepared = True, True

        def __init__(self):
            self.calls = []

        def solve_implicit(self, p, w0, options, deadline, accept):
            self.calls.append("implicit")
            return SolveOutcome(w0, True, "max_iter", 3, 1.0, 0.0, 0.0, 0.0, converged=False)

        def solve_active_set(self, p, w0, rounds, deadline):
            self.calls.append("active_set")
            return SolveOutcome(w0, True, "Solve_Succeeded", 9, 0.5, 0.0, 0.0, 0.0)

    planner = make_planner("sicnav-p", solve_mode="implicit", accept_unconverged=True,
                           retry_iterations=0)
    w0 = np.zeros(3)
    for ok, answer in ((True, "implicit"), (False, "active_set")):
        nlp = Stub()
        out, _ = planner._solve(nlp, np.zeros(1), w0, None, lambda o, ok=ok: ok)
        assert out.success and out.status.startswith(answer)
        assert nlp.calls == ["implicit"] + (["active_set"] if not ok else [])


def test_accepted_unconverged_answers_do_not_run_forever():
    """``unconverged_streak`` with ``streak_iterations=0``: at most that many calls in a row
    run on accepted unconverged answers; the next call gets a converged answer or a
    fallback."""
    planner = make_planner("sicnav-p", solve_mode="implicit", realtime_iterations=1,
                           accept_unconverged=True, unconverged_streak=2, streak_iterations=0)
    results, _ = planner_episode(planner, _env(), 1, 20)
    run = longest = 0
    for r in results:
        run = run + 1 if (r.branch == "solver" and not r.converged) else 0
        longest = max(longest, run)
    assert longest == 2  # reached, never exceeded
    with pytest.raises(ValueError, match="unconverged_streak"):
        make_planner("sicnav-p", unconverged_streak=-1)


def test_the_call_at_the_streak_limit_iterates_longer_when_asked():
    """``streak_iterations``: with one implicit iteration per call and a streak limit of 2, the
    call after two accepted unconverged answers in a row runs up to 5 iterations (no other
    call can run more than one) and its answer is used without IPOPT; the streak then starts
    again."""
    planner = make_planner("sicnav-p", realtime_iterations=1, unconverged_streak=2,
                           streak_iterations=5, fallback_solve=False)
    results, _ = planner_episode(planner, _env(), 1, 20)
    run, longer = 0, 0
    for r in results:
        assert r.branch != "brake"  # (a brake would end the run)
        its = r.info["realtime_stats"].get("iterations", 0)
        if run >= 2:
            assert 1 <= its <= 5 and r.branch == "solver", (its, r.status)
            assert r.status.startswith("implicit")  # no IPOPT
            longer += its > 1
            run = 0
        else:
            assert its <= 1, (its, r.status)
            run = run + 1 if (r.branch == "solver" and not r.converged) else 0
    assert longer >= 1
    with pytest.raises(ValueError, match="streak_iterations"):
        make_planner("sicnav-p", streak_iterations=-1)


def test_a_rejected_implicit_answer_is_retried_with_more_iterations_before_ipopt():
    """``retry_iterations``: `_solve` on a stub NLP. A rejected first implicit answer (one
    iteration) is followed by longer implicit iterations from the same start; IPOPT's branch
    solve runs only when that answer is rejected too; with 0 it runs at once."""
    from crowdnav.planners.solver import SolveOutcome

    class Stub:
        has_active_set_solve, prepared = True, True

        def __init__(self):
            self.calls = []

        def solve_implicit(self, p, w0, options, deadline, accept):
            self.calls.append(("implicit", options.max_iter))
            return SolveOutcome(w0, True, "max_iter", options.max_iter, 1.0, 0.0, 0.0, 0.0,
                                converged=False)

        def solve_active_set(self, p, w0, rounds, deadline):
            self.calls.append(("active_set", rounds))
            return SolveOutcome(w0, True, "Solve_Succeeded", 9, 0.5, 0.0, 0.0, 0.0)

    w0 = np.zeros(3)
    for retry, accept_second, calls, answer in (
            (5, True, [("implicit", 1), ("implicit", 5)], "implicit_retry"),
            (5, False, [("implicit", 1), ("implicit", 5), ("active_set", 2)], "active_set"),
            (0, True, [("implicit", 1), ("active_set", 2)], "active_set")):
        planner = make_planner("sicnav-p", realtime_iterations=1, retry_iterations=retry)
        nlp = Stub()
        seen = []

        def usable(o, seen=seen, accept_second=accept_second):
            seen.append(o.status)
            return accept_second and len(seen) == 2

        out, stats = planner._solve(nlp, np.zeros(1), w0, None, usable)
        assert nlp.calls == calls
        assert out.success and out.status.startswith(answer), out.status
