"""ORCA speed: `crowdnav.orca.compute_velocities` vs RVO2 (pyrvo `do_step`), same scenes.

Prints JSON. Scenes: n agents (10 / 50 / 200) in a square sized for a constant density,
with four segment walls and a box obstacle. Each timing is the median of many repeats of
one call (ours: one `compute_velocities`; RVO2: one `do_step` after resetting the state,
the reset not timed). Also times the relaxed-ORCA solver (`relaxed_velocities`, lines
included) against a Python loop over clarabel (one QCQP per agent, rows given, so
clarabel's time excludes the line construction) to document that choice; with
``--before REV`` also the `solve_relaxed_rows` of git revision REV (e.g. the numpy-batched
solver) on the same rows, for a before/after in one run.
Usage: python benchmarks/orca_speed.py [--repeats N] [--before REV]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from crowdnav.orca import compute_velocities, relaxed_velocities
from crowdnav.orca.relaxed import RelaxedRows


def scene(n: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    half = np.sqrt(n) * 0.8
    pos = rng.uniform(-half, half, (n, 2)).astype(np.float32).astype(np.float64)
    vel = rng.uniform(-1, 1, (n, 2)).astype(np.float32).astype(np.float64)
    pref = rng.uniform(-1, 1, (n, 2)).astype(np.float32).astype(np.float64)
    h = half + 1.0
    obstacles = [np.array([[-h, -h], [h, -h]]), np.array([[h, -h + 0.5], [h, h]]),
                 np.array([[h - 0.5, h], [-h, h]]), np.array([[-h, h - 0.5], [-h, -h + 0.5]]),
                 np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])]
    return dict(positions=pos, velocities=vel, pref_velocities=pref, radii=0.3,
                max_speeds=1.0, obstacles=obstacles,
                kw=dict(time_horizon=2.0, time_horizon_obst=2.0, dt=0.25, neighbor_dist=10.0,
                        max_neighbors=10))


def _median_time(fn, repeats: int, setup=None) -> float:
    times = []
    for _ in range(repeats):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def time_ours(s: dict, repeats: int) -> tuple[float, np.ndarray]:
    args = (s["positions"], s["velocities"], s["pref_velocities"], s["radii"], s["max_speeds"],
            s["obstacles"])
    out = compute_velocities(*args, **s["kw"])  # compile / warm up
    return _median_time(lambda: compute_velocities(*args, **s["kw"]), repeats), out


def time_rvo2(s: dict, repeats: int) -> tuple[float, np.ndarray]:
    import pyrvo

    kw = s["kw"]
    sim = pyrvo.RVOSimulator(kw["dt"], kw["neighbor_dist"], kw["max_neighbors"],
                             kw["time_horizon"], kw["time_horizon_obst"], s["radii"],
                             s["max_speeds"])
    n = len(s["positions"])
    for i in range(n):
        sim.add_agent(tuple(s["positions"][i]))
    for o in s["obstacles"]:
        sim.add_obstacle([tuple(map(float, v)) for v in o])
    sim.process_obstacles()

    def reset() -> None:
        for i in range(n):
            sim.set_agent_position(i, tuple(s["positions"][i]))
            sim.set_agent_velocity(i, tuple(s["velocities"][i]))
            sim.set_agent_pref_velocity(i, tuple(s["pref_velocities"][i]))

    reset()
    sim.do_step()
    out = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(n)])
    return _median_time(sim.do_step, repeats, setup=reset), out


def _solver_at_revision(rev: str):
    """`solve_relaxed_rows` of crowdnav/orca/relaxed.py at git revision ``rev``."""
    import pathlib
    import subprocess
    import sys
    import types

    root = pathlib.Path(__file__).resolve().parents[1]
    src = subprocess.run(["git", "show", f"{rev}:apps/crowdnav/orca/relaxed.py"], cwd=root,
                         check=True, capture_output=True, text=True).stdout
    name = "crowdnav.orca._relaxed_before"
    mod = types.ModuleType(name)
    mod.__package__ = "crowdnav.orca"
    sys.modules[name] = mod
    exec(compile(src, f"{rev}:relaxed.py", "exec"), mod.__dict__)
    return mod.solve_relaxed_rows


def time_relaxed(s: dict, repeats: int, before=None) -> dict:
    """Our batched IPM vs clarabel solving each agent's relaxed QCQP (same rows)."""
    import clarabel
    import scipy.sparse as sp

    args = (s["positions"], s["velocities"], s["pref_velocities"], s["radii"], s["max_speeds"],
            s["obstacles"])
    sol = relaxed_velocities(*args, **s["kw"])
    ours = _median_time(lambda: relaxed_velocities(*args, **s["kw"]), max(3, repeats // 50))
    rows = RelaxedRows.from_lines(sol.lines)
    M = 1e6
    vmax = 1.0

    def clarabel_all() -> np.ndarray:
        out = np.zeros((len(rows.rho), 2))
        for a in range(len(rows.rho)):
            m = rows.valid[a]
            N = rows.normals[a][m]
            ag = rows.agent_row[a][m].astype(float)
            # x = (v, xi); rows: -n.v - [agent] xi + s = -rho, s >= 0; -xi <= 0; SOC on v
            A = np.zeros((N.shape[0] + 1 + 3, 3))
            A[: N.shape[0], :2] = -N
            A[: N.shape[0], 2] = -ag
            A[N.shape[0], 2] = -1.0
            A[N.shape[0] + 2, 0] = -1.0
            A[N.shape[0] + 3, 1] = -1.0
            b = np.concatenate([-rows.rho[a][m], [0.0], [vmax, 0.0, 0.0]])
            P = sp.csc_matrix(np.diag([2.0, 2.0, 2.0 * M]))
            q = np.array([*(-2.0 * s["pref_velocities"][a]), 0.0])
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            solver = clarabel.DefaultSolver(
                P, q, sp.csc_matrix(A), b,
                [clarabel.NonnegativeConeT(N.shape[0] + 1), clarabel.SecondOrderConeT(3)],
                settings)
            out[a] = np.array(solver.solve().x)[:2]
        return out

    ref = clarabel_all()
    t_cl = _median_time(clarabel_all, max(3, repeats // 50))
    out = {"ours_s": ours, "clarabel_s": t_cl, "clarabel_over_ours": t_cl / ours,
           "max_velocity_difference": float(np.abs(ref - sol.velocities).max())}
    if before is not None:
        pref = s["pref_velocities"]
        vm = np.full(len(pref), vmax)
        before(rows, pref, vm, M)
        t_rows = _median_time(lambda: before(rows, pref, vm, M), max(3, repeats // 50))
        from crowdnav.orca.exact import _run, _scene

        sc = _scene(*args, **s["kw"])
        t_lines = _median_time(lambda: _run(sc, solve=False), max(3, repeats // 50))
        out.update(before_s=t_rows + t_lines, before_rows_s=t_rows, lines_s=t_lines)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=500)
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 50, 200])
    parser.add_argument("--before", default=None,
                        help="git revision whose relaxed solver to time as 'before'")
    args = parser.parse_args()
    before = _solver_at_revision(args.before) if args.before else None
    results = []
    for n in args.sizes:
        s = scene(n)
        t_ours, v_ours = time_ours(s, args.repeats)
        row = {"n_agents": n, "ours_us": t_ours * 1e6}
        try:
            t_rvo, v_rvo = time_rvo2(s, args.repeats)
            row.update(rvo2_us=t_rvo * 1e6, ratio_ours_over_rvo2=t_ours / t_rvo,
                       max_velocity_difference=float(np.abs(v_ours - v_rvo).max()))
        except ImportError:
            row.update(rvo2_us=None, ratio_ours_over_rvo2=None)
        row["relaxed"] = time_relaxed(s, args.repeats, before)
        results.append(row)
    print(json.dumps({"benchmark": "orca_speed", "results": results}, indent=2))


if __name__ == "__main__":
    main()
