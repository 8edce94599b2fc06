"""Relaxed ORCA across slack penalties: agreement with clarabel and KKT, random and doorway
scenes (seeded). Regression for answers that came back wrong with only ``converged=False``
at M = 1e3 .. 1e7 (the interior point cycled; the polish started from a bad active set)."""

from __future__ import annotations

import clarabel
import numpy as np
import pytest
import scipy.sparse as sp
from crowdnav.orca import (
    RelaxedOrcaError,
    RelaxedRows,
    kkt_residuals,
    relaxed_velocities,
    solve_relaxed_rows,
)

from .orca_scenes import Scene, f32, random_scene

KKT_TOL = 1e-8
PENALTIES = [1.0, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7]
DOOR = [np.array([[-1.0, -4.0], [-1.0, 4.0]]), np.array([[1.0, -4.0], [1.0, 4.0]]),
        np.array([[-1.0, 0.0], [-0.5, 0.0]]), np.array([[0.5, 0.0], [1.0, 0.0]])]


def doorway_scene(seed: int) -> Scene:
    """2-7 agents of radius 0.31 around the doorway (overlaps with walls and each other
    allowed: those give the collision-case rows)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    pos = np.column_stack([rng.uniform(-0.8, 0.8, n), rng.uniform(-2.0, 2.0, n)])
    return Scene(f32(pos), f32(rng.uniform(-1, 1, (n, 2))), f32(rng.uniform(-1.5, 1.5, (n, 2))),
                 np.full(n, 0.31), f32(rng.uniform(0.5, 1.5, n)), [f32(w) for w in DOOR],
                 2.0, 0.5, 0.25, 10.0, 10)


def clarabel_reference(rows: RelaxedRows, pref: np.ndarray, vmax: np.ndarray,
                       M: float) -> np.ndarray:
    """Each agent's relaxed QCQP by clarabel (speed as a second-order cone)."""
    out = np.zeros((len(rows.rho), 2))
    for a in range(len(rows.rho)):
        m = rows.valid[a]
        N = rows.normals[a][m]
        k = N.shape[0]
        # scale xi by sqrt(M) (z = sqrt(M) xi) so that clarabel sees unit curvature
        G = np.zeros((k + 4, 3))
        G[:k, :2] = -N
        G[:k, 2] = -rows.agent_row[a][m].astype(float) / np.sqrt(M)
        G[k, 2] = -1.0
        G[k + 2, 0] = G[k + 3, 1] = -1.0
        h = np.concatenate([-rows.rho[a][m], [0.0, vmax[a], 0.0, 0.0]])
        st = clarabel.DefaultSettings()
        st.verbose = False
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-11
        # without tight iterative refinement clarabel stops at ~1e-5 here
        # (and often at "AlmostSolved" with 1e-12)
        st.iterative_refinement_reltol = st.iterative_refinement_abstol = 1e-16
        st.iterative_refinement_max_iter = 50
        st.static_regularization_constant = 1e-12
        solver = clarabel.DefaultSolver(
            sp.csc_matrix(2.0 * np.eye(3)), np.r_[-2.0 * pref[a], 0.0], sp.csc_matrix(G), h,
            [clarabel.NonnegativeConeT(k + 1), clarabel.SecondOrderConeT(3)], st)
        res = solver.solve()
        assert str(res.status) in ("Solved", "AlmostSolved"), (a, res.status)
        out[a] = np.array(res.x)[:2]
    return out


def _objective(rows: RelaxedRows, pref: np.ndarray, M: float, v: np.ndarray) -> np.ndarray:
    """Relaxed-ORCA objective with the smallest feasible slack for v."""
    viol = rows.rho - np.einsum("nlk,nk->nl", rows.normals, v)
    xi = np.max(np.where(rows.agent_row & rows.valid, viol, 0.0), axis=1, initial=0.0)
    return ((v - pref) ** 2).sum(1) + M * xi**2


def _assert_agrees(rows, pref, M, ours, ref) -> None:
    """Within 1e-6 of clarabel. Clarabel's own error at the speed cone's boundary is about
    1e-6 in rare cases, so there the difference may exceed 1e-6 by up to 1e-6 provided our
    point has the lower objective (ours also passes the 1e-8 KKT check)."""
    d = np.abs(ours - ref).max(1)
    worse = _objective(rows, pref, M, ours) > _objective(rows, pref, M, ref) + 1e-13
    assert np.all((d <= 1e-6) | ((d <= 2e-6) & ~worse)), (d.max(), np.where(d > 1e-6)[0])


def _check(scene: Scene, M: float) -> None:
    sol = relaxed_velocities(*scene.args(), **scene.kwargs(), slack_penalty=M)
    assert sol.converged.all()
    rows = RelaxedRows.from_lines(sol.lines)
    ref = clarabel_reference(rows, scene.pref_velocities, scene.max_speeds, M)
    _assert_agrees(rows, scene.pref_velocities, M, sol.velocities, ref)
    r = kkt_residuals(rows, scene.pref_velocities, scene.max_speeds, M, sol)
    assert r["primal"].max() <= KKT_TOL
    assert r["dual"].max() <= KKT_TOL
    assert r["complementarity"].max() <= KKT_TOL
    # as in test_orca_relaxed: float64 rounding of the stationarity sum scales with the
    # multiplier sum beyond 1e6
    assert np.all(r["stationarity"] <= KKT_TOL * np.maximum(1.0, r["multiplier_sum"] / 1e6))


@pytest.mark.parametrize("M", PENALTIES)
def test_random_scenes_agree_with_clarabel(M: float) -> None:
    for seed in range(12):
        _check(random_scene(seed, n_segments=3, polygon=seed % 2 == 0), M)


@pytest.mark.parametrize("M", PENALTIES)
def test_doorway_scenes_agree_with_clarabel(M: float) -> None:
    for seed in range(15):
        _check(doorway_scene(seed), M)


@pytest.mark.parametrize("seed,agent,M", [(39, 16, 1e4), (28, 4, 1e5), (39, 16, 1e3),
                                          (39, 16, 1e7)])
def test_review_cases(seed: int, agent: int, M: float) -> None:
    """The reviewer's cases: seed 39 agent 16 at M = 1e4 used to give (0.276, 1.440)
    against clarabel's (0.042, 1.357)."""
    scene = random_scene(seed, n_segments=3, polygon=True)
    sol = relaxed_velocities(*scene.args(), **scene.kwargs(), slack_penalty=M)
    rows = RelaxedRows.from_lines(sol.lines)
    one = RelaxedRows(*(x[agent:agent + 1] for x in (rows.normals, rows.rho, rows.agent_row,
                                                      rows.valid)))
    ref = clarabel_reference(one, scene.pref_velocities[agent:agent + 1],
                             scene.max_speeds[agent:agent + 1], M)
    np.testing.assert_allclose(sol.velocities[agent], ref[0], atol=1e-6)
    assert sol.converged[agent] and not sol.fallback[agent]  # no clarabel fallback needed


def test_infeasible_agent_raises_naming_it() -> None:
    """Hard obstacle rows outside the speed disc: neither solver has an answer."""
    normals = np.array([[[1.0, 0.0]], [[1.0, 0.0]]])
    rho = np.array([[0.5], [2.0]])  # agent 1 needs v_x >= 2 with v_max = 1
    rows = RelaxedRows(normals, rho, np.zeros((2, 1), bool), np.ones((2, 1), bool))
    pref = np.zeros((2, 2))
    sol = solve_relaxed_rows(rows, pref, np.ones(2))
    assert sol.converged.tolist() == [True, False] and sol.fallback.tolist() == [False, True]
    with pytest.raises(RelaxedOrcaError, match="agent 1"):
        solve_relaxed_rows(rows, pref, np.ones(2), strict=True)
