"""Exact ORCA against RVO2 (pyrvo 0.4.3) on seeded random scenes.

Inputs go through float32 first (RVO2 is float32). Lines are compared as sets (direction
and point, 1e-3); velocities within 1e-3. RVO2's float32 arithmetic is itself unreliable
where two binding lines are nearly antiparallel (LP3 builds their bisector from a nearly
cancelling difference) or where obstacle lines meet in a near-degenerate point: there we
require instead that our answer is certified optimal by an independent solver (clarabel
via cvxpy) and that the case shows that float32 signature; such cases must stay rare.
"""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.orca import build_obstacles, compute_velocities, compute_velocities_detailed

from .orca_scenes import match_line_sets, random_scene, rvo2_step

pytest.importorskip("pyrvo")

TOL = 1e-3


def _violations(lines: np.ndarray, v: np.ndarray) -> np.ndarray:
    d, p = lines[:, :2], lines[:, 2:]
    return d[:, 0] * (p[:, 1] - v[1]) - d[:, 1] * (p[:, 0] - v[0])


def _certify(lines: np.ndarray, n_obst: int, pref: np.ndarray, vmax: float, v: np.ndarray,
             lp3: bool) -> str:
    """Check ``v`` against an independent solver (cvxpy/clarabel) of RVO2's problem.

    Returns "hard-infeasible" when the obstacle lines and the speed disc alone admit no
    velocity that clears them all by 1e-6 (infeasible, or a sliver such as two nearly
    antiparallel collision lines through the origin; RVO2 and we then keep an intermediate
    LP2 result that depends on rounding: no optimum to compare), else
    asserts that ``v`` solves LP2 (closest feasible velocity) or LP3 (smallest largest
    agent-line violation, obstacle lines hard) and returns "optimal".
    """
    import cvxpy as cp

    x = cp.Variable(2)
    d, p = lines[:, :2], lines[:, 2:]
    # det(d, p - x) = d0 (p1 - x1) - d1 (p0 - x0)
    viol = d[:, 0] * p[:, 1] - d[:, 1] * p[:, 0] - d[:, 0] * x[1] + d[:, 1] * x[0]
    disc = [cp.norm(x) <= vmax]
    if n_obst:
        gap = cp.Variable()
        cp.Problem(cp.Minimize(gap), disc + [viol[:n_obst] <= gap]).solve(solver=cp.CLARABEL)
        if gap.value > -1e-6:
            # No velocity clears every obstacle line by 1e-6: infeasible or a sliver.
            return "hard-infeasible"
    hard = [viol[:n_obst] <= 0] if n_obst else []
    if lp3:
        t = cp.Variable()
        cp.Problem(cp.Minimize(t), disc + hard + [viol[n_obst:] <= t]).solve(solver=cp.CLARABEL)
        assert _violations(lines, v)[n_obst:].max() <= t.value + 1e-6
    else:
        cp.Problem(cp.Minimize(cp.sum_squares(x - pref)), disc + [viol <= 0]).solve(
            solver=cp.CLARABEL)
        assert np.abs(x.value - v).max() <= 1e-5
    assert np.linalg.norm(v) <= vmax * (1 + 1e-9)
    if n_obst:
        assert _violations(lines, v)[:n_obst].max() <= 1e-9
    return "optimal"


def _float32_signature(lines: np.ndarray, n_obst: int, vmax: float, ours: np.ndarray,
                       theirs: np.ndarray, lp3: bool) -> bool:
    """RVO2's answer breaks a hard constraint, or two tight rows are nearly antiparallel
    (float32 error ~ 1e-7 / det^2 exceeds 1e-4)."""
    if np.linalg.norm(theirs) > vmax + 1e-5:
        return True
    if n_obst and _violations(lines, theirs)[:n_obst].max() > 1e-5:
        return True
    viol = _violations(lines, ours)
    if lp3:
        tight = n_obst + np.where(viol[n_obst:] >= viol[n_obst:].max() - 1e-6)[0]
    else:
        tight = np.where(np.abs(viol) <= 1e-7)[0]
    d = lines[tight, :2]
    dets = np.abs(d[:, None, 0] * d[None, :, 1] - d[:, None, 1] * d[None, :, 0])
    iu = np.triu_indices(len(tight), 1)
    return bool(len(iu[0]) and dets[iu].min() < 0.035)


def compare_scene(scene, seed: int = -1) -> tuple[float, float, list, np.ndarray, bool]:
    """Compare one scene with RVO2; returns (worst line error, worst velocity error among
    agreeing agents, exemptions, LP3 flags, whether RVO2 split edges). Asserts the line
    sets, the edge splits, and for every disagreeing agent the certificate and the float32
    signature (or infeasible hard constraints)."""
    oracle = rvo2_step(scene)
    obst = build_obstacles(scene.obstacles)
    assert obst.n_vertices == oracle.n_obstacle_vertices  # same edge splits as RVO2
    split = obst.n_vertices > sum(len(o) for o in scene.obstacles)
    vel, lines, lp3 = compute_velocities_detailed(*scene.args(), **scene.kwargs())
    worst_line = worst_vel = 0.0
    exempt = []
    for i in range(len(vel)):
        pts, dirs, n_obst = lines.agent(i)
        ours_lines = np.hstack([dirs, pts])
        err = match_line_sets(ours_lines, oracle.lines[i])
        assert err <= TOL, (seed, i, err)
        worst_line = max(worst_line, err)
        e = float(np.abs(vel[i] - oracle.velocities[i]).max())
        if e <= TOL:
            worst_vel = max(worst_vel, e)
            continue
        vmax = float(scene.max_speeds[i])
        kind = _certify(ours_lines, n_obst, scene.pref_velocities[i], vmax, vel[i], bool(lp3[i]))
        if kind == "optimal":
            assert _float32_signature(ours_lines, n_obst, vmax, vel[i], oracle.velocities[i],
                                      bool(lp3[i])), (seed, i)
        exempt.append((seed, i, kind, round(e, 4)))
    return worst_line, worst_vel, exempt, lp3, split


CONFIGS = [  # (first seed, count, polygon)
    (0, 250, False),
    (10_000, 150, True),
]


@pytest.mark.parametrize(("first", "count", "polygon"), CONFIGS)
def test_lines_and_velocities_match_rvo2(first: int, count: int, polygon: bool) -> None:
    worst_line = worst_vel = 0.0
    n_agents = n_lp3 = n_split = 0
    exempt: list = []
    for seed in range(first, first + count):
        scene = random_scene(seed, polygon=polygon)
        wl, wv, ex, lp3, split = compare_scene(scene, seed)
        worst_line, worst_vel = max(worst_line, wl), max(worst_vel, wv)
        exempt += ex
        n_agents += len(lp3)
        n_lp3 += int(lp3.sum())
        n_split += split
    print(f"\n{count} scenes, {n_agents} agents ({n_lp3} LP3, {n_split} scenes with splits): "
          f"max line error {worst_line:.2e}, max velocity error {worst_vel:.2e}, "
          f"exempted agents {len(exempt)}: {exempt}")
    assert n_lp3 > 0 and (not polygon or n_split > 0)
    assert len(exempt) <= 0.01 * n_agents


@pytest.mark.parametrize("kind", ["crossing", "head_on", "dense", "overlapping"])
def test_scene_kinds_without_obstacles_match_rvo2(kind: str) -> None:
    exempt: list = []
    n = 0
    for seed in range(40):
        _, _, ex, lp3, _ = compare_scene(random_scene(seed, kind=kind, n_segments=0), seed)
        exempt += ex
        n += len(lp3)
    assert len(exempt) <= 0.01 * n


def test_lp3_boxed_in_agent_matches_rvo2() -> None:
    """An agent ringed by six neighbours closing in: LP2 is infeasible, LP3 decides."""
    from .orca_scenes import Scene, f32

    rng = np.random.default_rng(3)  # jitter: exact symmetry puts rows on case boundaries
    ang = np.linspace(0, 2 * np.pi, 7)[:-1] + rng.uniform(-0.2, 0.2, 6)
    ring = rng.uniform(0.65, 0.75, (6, 1)) * np.stack([np.cos(ang), np.sin(ang)], 1)
    pos = np.vstack([[0.0, 0.0], ring])
    vel = np.vstack([[0.3, 0.1], -ring / 0.7 + rng.normal(0, 0.1, (6, 2))])
    pref = np.vstack([[1.0, 0.0], -ring / 0.7])
    scene = Scene(f32(pos), f32(vel), f32(pref), f32(np.full(7, 0.3)), f32(np.full(7, 1.0)),
                  [f32(np.array([[-2.0, -0.9], [2.0, -0.9]]))])
    _, worst_vel, exempt, lp3, _ = compare_scene(scene)
    assert lp3[0]
    assert all(e[1] != 0 for e in exempt)  # the boxed-in agent itself agrees with RVO2
    assert worst_vel <= TOL


def test_reference_python_path_equals_jit(tmp_path) -> None:
    """The un-compiled scalar source (CROWDNAV_ORCA_JIT=0) gives the same answers."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    here = Path(__file__).parent
    script = (
        f"import sys, numpy as np; sys.path.insert(0, {str(here)!r})\n"
        "from orca_scenes import random_scene\n"
        "from crowdnav.orca import compute_velocities\n"
        "out = [compute_velocities(*s.args(), **s.kwargs()) for s in "
        "(random_scene(k, polygon=True) for k in range(6))]\n"
        "np.save(sys.argv[1], np.concatenate(out))\n"
    )
    target = tmp_path / "ref.npy"
    env = dict(os.environ, CROWDNAV_ORCA_JIT="0")
    subprocess.run([sys.executable, "-c", script, str(target)], check=True, env=env)
    ref = np.load(target)
    jit = np.concatenate([compute_velocities(*s.args(), **s.kwargs())
                          for s in (random_scene(k, polygon=True) for k in range(6))])
    np.testing.assert_allclose(jit, ref, rtol=0, atol=1e-12)
