"""The paper's relaxed ORCA: KKT of the answer, O(1/M) convergence, infeasible cases."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.orca import (
    RelaxedRows,
    compute_velocities_detailed,
    kkt_residuals,
    relaxed_velocities,
    solve_lines,
    solve_relaxed_rows,
)

from .orca_scenes import random_scene

KKT_TOL = 1e-8


def _rows(normals, rho, agent_row) -> RelaxedRows:
    normals = np.asarray(normals, dtype=float)[None]
    rho = np.asarray(rho, dtype=float)[None]
    agent_row = np.asarray(agent_row, dtype=bool)[None]
    return RelaxedRows(normals, rho, agent_row, np.ones_like(agent_row))


def _as_lines(normals, rho):
    """Rows n^T v >= rho (unit n) as RVO2 lines: direction (n_y, -n_x), point rho n."""
    n = np.asarray(normals, dtype=float)
    return np.asarray(rho, dtype=float)[:, None] * n, np.stack([n[:, 1], -n[:, 0]], 1)


def _assert_kkt(rows, pref, vmax, M, sol) -> None:
    r = kkt_residuals(rows, pref, vmax, M, sol)
    assert r["primal"].max() <= KKT_TOL
    assert r["dual"].max() <= KKT_TOL
    assert r["complementarity"].max() <= KKT_TOL
    # Stationarity sums multipliers of size up to ~2 M xi; float64 represents each to
    # ~1e-16 relative, so beyond a multiplier sum of 1e6 the bound scales with it.
    assert np.all(r["stationarity"] <= KKT_TOL * np.maximum(1.0, r["multiplier_sum"] / 1e6))


@pytest.mark.parametrize("polygon", [False, True])
def test_relaxed_answer_satisfies_kkt(polygon: bool) -> None:
    n_agents = n_slack = 0
    for seed in range(60):
        scene = random_scene(seed, polygon=polygon)
        sol = relaxed_velocities(*scene.args(), **scene.kwargs())
        assert sol.converged.all()
        rows = RelaxedRows.from_lines(sol.lines)
        _assert_kkt(rows, scene.pref_velocities, scene.max_speeds, 1e6, sol)
        n_agents += len(sol.slacks)
        n_slack += int((sol.slacks > 1e-9).sum())
        # stationarity in xi: 2 M xi = sum of agent-row multipliers (+ that of xi >= 0,
        # which is zero whenever xi > 0)
        lam_agent = (sol.row_multipliers * rows.agent_row).sum(1)
        pos = sol.slacks > 1e-9
        np.testing.assert_allclose(2e6 * sol.slacks[pos], lam_agent[pos], rtol=1e-9)
        assert np.all(sol.slack_multipliers[pos] == 0.0)
    assert n_slack > 0.1 * n_agents  # the relaxation is actually exercised


def test_slack_positive_whenever_an_agent_row_binds() -> None:
    rows = _rows([[0.0, 1.0]], [0.5], [True])
    sol = solve_relaxed_rows(rows, np.array([[0.0, 0.0]]), np.array([2.0]), 1e3)
    assert sol.slacks[0] > 0 and sol.row_multipliers[0, 0] > 0
    # closed form: v_y = M d / (1 + M), xi = d / (1 + M) with violation d = 0.5
    np.testing.assert_allclose(sol.velocities[0], [0.0, 0.5 * 1e3 / 1001], atol=1e-12)
    np.testing.assert_allclose(sol.slacks[0], 0.5 / 1001, atol=1e-14)


def test_relaxed_converges_to_exact_orca_at_rate_one_over_m() -> None:
    """Where LP2 is feasible, |v_M - v_exact| * M tends to a constant (error O(1/M))."""
    Ms = [1e3, 1e4, 1e5, 1e6]
    checked = 0
    for seed in range(40):
        scene = random_scene(seed, n_segments=0)
        exact, _, lp3 = compute_velocities_detailed(*scene.args(), **scene.kwargs())
        errs = np.array([np.abs(relaxed_velocities(*scene.args(), **scene.kwargs(),
                                                   slack_penalty=M).velocities - exact).max(1)
                         for M in Ms])  # (len(Ms), n)
        for i in np.where(~lp3 & (errs[0] > 1e-7))[0]:
            scaled = errs[:, i] * np.array(Ms)
            # asymptotically constant: the last two scaled errors agree within 2 %
            assert abs(scaled[-1] - scaled[-2]) <= 0.02 * scaled[-1], (seed, i, scaled)
            assert errs[-1, i] < errs[0, i] / 500
            checked += 1
    assert checked >= 20


def test_infeasible_unique_minimax_is_the_limit_of_relaxed() -> None:
    """Three agent rows with empty intersection: LP3's minimax point is unique (all three
    violations tie there). Once M is large enough that the three rows are the active set,
    the relaxed answer is exactly that point (three equations fix (v, xi)); at small M it
    differs."""
    ang = np.array([np.pi / 2, np.pi / 2 + 2.1, np.pi / 2 + 4.3])
    normals = -np.stack([np.cos(ang), np.sin(ang)], 1)
    rho = np.array([0.3, 0.25, 0.35])
    pts, dirs = _as_lines(normals, rho)
    v_lp3, used = solve_lines(pts, dirs, 0, np.array([0.4, -0.2]), 2.0)
    assert used
    viol = rho - normals @ v_lp3
    np.testing.assert_allclose(viol, viol.max(), atol=1e-9)  # all three tie: unique point
    rows = _rows(normals, rho, [True] * 3)
    errs = []
    for M in [1.0, 1e2, 1e4, 1e6]:
        sol = solve_relaxed_rows(rows, np.array([[0.4, -0.2]]), np.array([2.0]), M)
        _assert_kkt(rows, np.array([[0.4, -0.2]]), np.array([2.0]), M, sol)
        errs.append(np.abs(sol.velocities[0] - v_lp3).max())
        if M == 1e6:
            np.testing.assert_allclose(sol.slacks[0], viol.max(), atol=1e-5)
    assert errs[0] > 1e-2  # finite M: a different point
    assert max(errs[1:]) < 1e-12


def test_infeasible_non_unique_minimax_differs_from_lp3() -> None:
    """Opposite parallel rows v_y >= 0.5 and v_y <= -0.5: every v on v_y = 0 inside the
    speed disc has the smallest largest violation 0.5. LP3 picks one of them by its own
    rule; the relaxed problem picks the one closest to v_pref, however large M is."""
    normals = np.array([[0.0, 1.0], [0.0, -1.0]])
    rho = np.array([0.5, 0.5])
    pref = np.array([0.7, 0.0])
    pts, dirs = _as_lines(normals, rho)
    v_lp3, used = solve_lines(pts, dirs, 0, pref, 1.0)
    assert used
    np.testing.assert_allclose(rho - normals @ v_lp3, [0.5, 0.5], atol=1e-9)  # optimal value
    rows = _rows(normals, rho, [True, True])
    sol = solve_relaxed_rows(rows, pref[None], np.array([1.0]), 1e8)
    np.testing.assert_allclose(sol.velocities[0], [0.7, 0.0], atol=1e-9)
    np.testing.assert_allclose(sol.slacks[0], 0.5, atol=1e-7)
    assert abs(v_lp3[0] - 0.7) > 0.1  # same optimal violation, different velocity


def test_obstacle_rows_stay_hard() -> None:
    # agent row asks v_x >= 1, obstacle row forbids v_x > 0.2
    normals = np.array([[1.0, 0.0], [-1.0, 0.0]])
    rho = np.array([1.0, -0.2])
    rows = _rows(normals, rho, [True, False])
    sol = solve_relaxed_rows(rows, np.array([[0.0, 0.3]]), np.array([1.0]), 1e6)
    _assert_kkt(rows, np.array([[0.0, 0.3]]), np.array([1.0]), 1e6, sol)
    assert sol.velocities[0, 0] <= 0.2 + 1e-12
    np.testing.assert_allclose(sol.slacks[0], 0.8, atol=1e-6)


def test_slack_penalty_must_be_positive() -> None:
    scene = random_scene(1)
    with pytest.raises(ValueError, match="slack_penalty"):
        relaxed_velocities(*scene.args(), **scene.kwargs(), slack_penalty=0.0)
