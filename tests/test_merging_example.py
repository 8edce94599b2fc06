"""examples/merging.py: the bilevel MPC of a car merging in front of a human-driven car."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import bilevel as bl
from examples import merging as mg

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "merging.py"
CFG = mg.MergeConfig()


@pytest.fixture(scope="module")
def built():
    mpc = mg.build_problem(CFG)
    return mpc, mg.make_solver(mpc)


@pytest.fixture(scope="module")
def realtime_loop(built):
    mpc, solver = built
    return mg.closed_loop(CFG, 50, "realtime", mpc, solver)


def human_argmin(gap: float, dv: float, a_ego: float, lateral: float) -> float:
    """The human's QP solved on its own: bounded scalar minimisation, then one Newton step
    with central differences (exact for a quadratic), clipped to the bounds."""
    tau = CFG.lookahead

    def f(a):
        ahead = gap + tau * dv + 0.5 * tau**2 * (a_ego - a)
        return CFG.w_comfort * a**2 + CFG.w_gap * lateral * (ahead - CFG.gap_ref) ** 2

    lo, hi = CFG.human_accel
    a = float(minimize_scalar(f, bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12}).x)
    h = 1e-2
    d1, d2 = (f(a + h) - f(a - h)) / (2 * h), (f(a + h) - 2 * f(a) + f(a - h)) / h**2
    return float(np.clip(a - d1 / d2, lo, hi))


def test_every_predicted_human_acceleration_is_the_qps_argmin(realtime_loop):
    records, _ = realtime_loop
    checked = 0
    for r in records[:10]:
        before = [r.state] + r.predicted_states[:-1]  # the state each stage starts from
        for t, x in enumerate(before):
            s_e, v_e, lat, s_h, v_h = x
            want = human_argmin(s_e - s_h, v_e - v_h, r.predicted_a_ego[t], lat)
            assert r.predicted_a_human[t] == pytest.approx(want, abs=1e-6)
            checked += 1
        # the simulated human (the example's closed form) answers the applied input the same way
        s_e, v_e, lat, s_h, v_h = r.state
        assert r.a_human == pytest.approx(human_argmin(s_e - s_h, v_e - v_h, r.a_ego, lat),
                                          abs=1e-9)
    assert checked == 10 * CFG.horizon
    # the interaction is real: somewhere the human brakes for the ego and hits no bound
    inner = [a for r in records[:10] for a in r.predicted_a_human
             if CFG.human_accel[0] + 1e-3 < a < -0.1]
    assert inner


def test_the_car_merges_in_front_with_a_safe_gap(realtime_loop):
    records, final = realtime_loop
    states = np.array([r.state for r in records] + [list(final)])
    gap, lat = states[:, 0] - states[:, 3], states[:, 2]
    assert lat[-1] >= 0.999 and gap[-1] >= CFG.d_safe
    assert np.all(gap - CFG.d_safe * lat + CFG.big_m * (1 - lat) >= -1e-6)
    assert gap[0] < 0  # it started behind the human
    assert all(r.converged for r in records)
    assert sum(r.answered_by == "realtime" for r in records) == len(records) - 1


def test_the_closed_loop_is_deterministic(built):
    """Two runs on new solvers agree exactly; a reused solver (its QP solver keeps its
    workspace between calls) agrees to rounding."""
    one, final_one = mg.closed_loop(CFG, 10, "realtime")
    two, final_two = mg.closed_loop(CFG, 10, "realtime")
    assert [(r.a_ego, r.u, r.a_human) for r in one] == [(r.a_ego, r.u, r.a_human) for r in two]
    np.testing.assert_array_equal(final_one, final_two)
    mpc, solver = built
    for _ in range(2):
        again, final = mg.closed_loop(CFG, 10, "realtime", mpc, solver)
        np.testing.assert_allclose([r.a_ego for r in again], [r.a_ego for r in one],
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(final, final_one, rtol=1e-12)


def test_the_realtime_loop_follows_the_ipopt_loop(built, realtime_loop):
    records, final = realtime_loop
    ref, ref_final = mg.closed_loop(CFG, 20, "ipopt")
    assert all(r.answered_by == "ipopt" for r in ref)
    np.testing.assert_allclose([r.a_ego for r in records[:20]], [r.a_ego for r in ref],
                               atol=1e-6)
    np.testing.assert_allclose(records[20].state, ref_final, atol=1e-5)


def test_consecutive_realtime_calls_converge_to_ipopts_branch_solution(built, realtime_loop):
    """Parameters held fixed at a mid-loop state; one SQP iteration per call, from the coasting
    rollout (far from the answer): the calls converge, to IPOPT's solution of that branch."""
    mpc, solver = built
    state = np.array(realtime_loop[0][6].state)
    opts = bl.RealTimeOptions(max_iter=1)
    res = solver.solve_realtime(state, mg.rollout_guess(mpc, state), options=opts)
    dist = []
    for _ in range(12):
        ref = solver.mpcc_solver.solve_active_set(state, res.w, rounds=0)  # IPOPT, that branch
        assert ref.success
        dist.append(max(abs(res.value(e) - ref.w[mpc.problem.index_of(e)]).max()
                        for e in [*mpc.accel, *mpc.states, *(h.y for h in mpc.humans)]))
        if res.mpcc_result.stats["converged"]:
            break
        res = solver.solve_realtime(state, warm=res, options=opts)
    assert res.success and res.mpcc_result.stats["converged"]
    assert len(dist) > 2  # it took several calls
    assert dist[0] > 1e-2 and dist[-1] <= 1e-6
    full = solver.solve(state, mg.rollout_guess(mpc, state))  # homotopy + polish
    assert abs(full.objective - res.objective) <= 1e-6 * max(1.0, abs(full.objective))


def test_main_prints_a_json_summary_and_plots(tmp_path, capsys):
    png = tmp_path / "merge.png"
    out = mg.main(["--steps", "4", "--plot", str(png)])
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(json.dumps(out))
    assert printed["steps"] == 4 and printed["mode"] == "realtime"
    assert printed["answered_by"] == {"realtime": 3, "ipopt": 1}
    assert printed["median_ms"] > 0 and printed["converged_fraction"] == 1.0
    assert png.stat().st_size > 1000
    with pytest.raises(ValueError, match="unknown mode 'fast'"):
        mg.closed_loop(CFG, 1, "fast")
    with pytest.raises(ValueError, match="steps must be an integer >= 1, got 0"):
        mg.closed_loop(CFG, 0)


def test_the_example_uses_only_exported_names():
    tree = ast.parse(EXAMPLE.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert not (node.module or "").startswith("bilevel"), ast.unparse(node)
        if isinstance(node, ast.Import):
            assert all(a.name == "bilevel" or not a.name.startswith("bilevel.")
                       for a in node.names), ast.unparse(node)
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.value.id == "bl":
            assert node.attr in bl.__all__, f"bl.{node.attr} is not exported"
        if isinstance(node, ast.Attribute):
            assert not node.attr.startswith("_"), f"private attribute {node.attr}"
