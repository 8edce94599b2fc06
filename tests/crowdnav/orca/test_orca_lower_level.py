"""The registered "orca" lower level: the library's KKT system and independent argmin agree
with the numeric relaxed-ORCA solver."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from crowdnav.orca import RelaxedRows, orca_parameters, relaxed_velocities
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bilevel as bl

KW = dict(time_horizon=2.0, time_horizon_obst=2.0, dt=0.25)
RADIUS = 0.3
VMAX = 1.2


@functools.lru_cache(maxsize=8)
def _model(k: int, s: int):
    ll = bl.registry.create("orca", n_neighbours=k, n_segments=s, radius=RADIUS,
                            neighbour_radii=RADIUS, max_speed=VMAX, **KW)
    return ll, bl.derive_kkt(ll)


def test_orca_is_registered_and_convex() -> None:
    assert "orca" in bl.registry.available()
    ll, kkt = _model(3, 1)
    assert ll.n_y == 3 and ll.n_g == 3 + 1 + 2
    assert ll.convexity.convex and ll.is_qcqp
    assert kkt.n_multipliers == (6, 0)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 4), with_segment=st.booleans())
def test_library_kkt_solution_equals_numeric_relaxed_argmin(seed, k, with_segment) -> None:
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-2.0, 2.0, (k + 1, 2))
    vel = rng.uniform(-1.0, 1.0, (k + 1, 2))
    pref = rng.uniform(-1.0, 1.0, (k + 1, 2))
    segments = []
    if with_segment:
        c = rng.uniform(-2.0, 2.0, 2)
        d = rng.uniform(0.3, 1.5) * np.array([np.cos(a := rng.uniform(0, np.pi)), np.sin(a)])
        segments = [np.array([c - d, c + d])]
    sol = relaxed_velocities(pos, vel, pref, RADIUS, VMAX, segments, neighbor_dist=100.0,
                             max_neighbors=k, **KW)
    lines = sol.lines
    rows = RelaxedRows.from_lines(lines)
    assert sol.converged[0]
    # our answer for agent 0, with multipliers in the model's row order
    y = np.array([*sol.velocities[0], sol.slacks[0]])
    lam = np.zeros(k + len(segments) + 2)
    n_obst = int(lines.n_obstacle[0])
    assert n_obst <= len(segments)
    for row, j in enumerate(lines.neighbours[0, :k]):
        lam[j - 1] = sol.row_multipliers[0, n_obst + row]  # neighbour j is model row j - 1
    if n_obst:
        lam[k] = sol.row_multipliers[0, 0]
    lam[-2] = sol.speed_multipliers[0]
    lam[-1] = sol.slack_multipliers[0]
    p = orca_parameters(pos[0], vel[0], pref[0], pos[1:], vel[1:], segments)
    ll, kkt = _model(k, len(segments))
    # the library-derived KKT system holds at our point (float64 floor scales with lambda)
    res = float(kkt.residual(y, p, lam, np.zeros(0)))
    assert res <= 1e-8 * max(1.0, float(np.abs(lam).sum()) / 1e6)
    # the model's rows are the numeric rows: same g values
    g = np.array(ll.functions(y, p)[1]).ravel()
    ours = rows.rho[0] - rows.normals[0] @ sol.velocities[0]
    ours = ours - np.where(rows.agent_row[0], sol.slacks[0], 0.0)
    for row, j in enumerate(lines.neighbours[0, :k]):
        assert abs(g[j - 1] - ours[n_obst + row]) <= 1e-9
    # and the library's independent solve (clarabel) finds the same argmin
    cert = bl.certify_lower_level(ll, y, p)
    assert cert.ok(1e-6), cert
    assert cert.distance <= 1e-5


def test_max_speed_as_parameter_serves_every_speed_with_one_model() -> None:
    # one built model; for each speed the library's independent argmin at the packed parameters
    # equals the numeric relaxed-ORCA answer computed with that max speed
    k = 2
    ll = bl.registry.create("orca", n_neighbours=k, radius=RADIUS, neighbour_radii=RADIUS,
                            max_speed=VMAX, max_speed_parameter=True, **KW)
    assert ll.n_p == 6 + 4 * k + 1 and ll.convexity.convex
    rng = np.random.default_rng(7)
    pos = np.array([[0.0, 0.0], [1.2, 0.2], [-0.3, 1.1]])
    vel = rng.uniform(-0.5, 0.5, (3, 2))
    pref = np.array([[1.5, 0.3], [-1.0, 0.0], [0.0, -1.0]])
    speeds_seen = []
    for v_max in (0.5, 0.9, 1.4):
        sol = relaxed_velocities(pos, vel, pref, RADIUS, v_max, [], neighbor_dist=100.0,
                                 max_neighbors=k, **KW)
        order = [j - 1 for j in sol.lines.neighbours[0, :k]]
        p = orca_parameters(pos[0], vel[0], pref[0], pos[1:][order], vel[1:][order], [],
                            max_speed=v_max)
        y = np.array([*sol.velocities[0], sol.slacks[0]])
        cert = bl.certify_lower_level(ll, y, p)
        assert cert.ok(1e-6) and cert.distance <= 1e-5, cert
        speeds_seen.append(float(np.linalg.norm(sol.velocities[0])))
    assert speeds_seen[0] <= 0.5 + 1e-9  # the speed row really uses the parameter
    assert speeds_seen[0] < speeds_seen[-1]
    with pytest.raises(ValueError, match="max_speed must be a finite positive number"):
        orca_parameters(pos[0], vel[0], pref[0], pos[1:], vel[1:], [], max_speed=-1.0)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 3), s=st.integers(0, 2))
def test_rows_model_with_kernels_equals_the_orca_model(seed, k, s) -> None:
    """ "orca_rows" fed by the half-plane kernels has the same rows and objective as "orca"."""
    import casadi as ca
    from crowdnav.orca.lower_level import agent_row_kernel, segment_row_kernel

    rng = np.random.default_rng(seed)
    tau, tau_o, dt = 2.0, 0.5, 0.25
    full = bl.registry.create("orca", n_neighbours=k, n_segments=s, radius=RADIUS,
                              neighbour_radii=RADIUS, max_speed=VMAX, time_horizon=tau,
                              time_horizon_obst=tau_o, dt=dt)
    rows_ll = bl.registry.create("orca_rows", n_agent_rows=k, n_segment_rows=s)
    p_self, v_self, v_pref = rng.uniform(-1, 1, (3, 2))
    p_nb, v_nb = rng.uniform(-1.5, 1.5, (k, 2)), rng.uniform(-1, 1, (k, 2))
    segs = [rng.uniform(-1.5, 1.5, (2, 2)) for _ in range(s)]
    q_full = orca_parameters(p_self, v_self, v_pref, p_nb, v_nb, segs)
    agent_k, seg_k = agent_row_kernel(tau, dt), segment_row_kernel(tau_o, range_cutoff=True)
    rows = [np.array(agent_k(np.r_[p_self, v_self, p_nb[j], v_nb[j], 2 * RADIUS])).ravel()
            for j in range(k)]
    rows += [np.array(seg_k(np.r_[p_self, v_self, segs[i].ravel(), RADIUS, VMAX])).ravel()
             for i in range(s)]
    q_rows = np.concatenate([v_pref, *rows, [VMAX]])
    g_full = ca.Function("g", [full.y, full.p], [full.g, full.f])
    g_rows = ca.Function("g", [rows_ll.y, rows_ll.p], [rows_ll.g, rows_ll.f])
    for y in rng.uniform(-1.5, 1.5, (5, 3)):
        a, fa = g_full(y, q_full)
        b, fb = g_rows(y, q_rows)
        np.testing.assert_allclose(np.array(a), np.array(b), atol=1e-12)
        assert float(fa) == pytest.approx(float(fb), abs=1e-12)
