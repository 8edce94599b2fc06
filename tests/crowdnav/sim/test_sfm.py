"""The Social-Force update against hand computations of the issue's formula::

    v += dt * [KI (v_des - v) + sum_j A exp((r_i + r_j - d_ij) / B) n_ij
                              + sum_w A_w exp((r_i - d_iw) / B_w) n_iw],   |v| clipped to v_pref

with KI = 1, A = 3, B = 0.18, walls (A_w, B_w) = (2, 0.025), door segments (6, 0.12).

The default model adds the paper simulator's offsets (c = 0.01 on every contact distance,
|0.3 - r_j| on the agent term); most tests isolate the bare formula with ``offset=0,
reference_radius=None``, and the offsets have their own tests at the end.

The constants are written out here as literals (not imported from the model), so that a
changed constant in `crowdnav.sim.humans.sfm` fails these tests. Each term is isolated on a
small hand-made state whose geometry is chosen so the expected number is a one-liner.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from crowdnav.sim import SimConfig
from crowdnav.sim.humans import HumanContext, SFMHumans, SFMParams
from crowdnav.sim.scenarios.doorway import doorway_walls

DT = 0.25
KI, A, B = 1.0, 3.0, 0.18
WALL_A, WALL_B = 2.0, 0.025
DOOR_A, DOOR_B = 6.0, 0.12
R = 0.3  # human radius
ROBOT_R = 0.25
FAR = np.array([100.0, 100.0])
"""A robot this far away exerts exp(-780) ~ 0: no force."""
TOL = 1e-12
OFFSET, REFERENCE_RADIUS = 0.01, 0.3
BARE = SFMParams(offset=0.0, reference_radius=None)


def _step(
    positions,
    velocities=None,
    prefs=None,
    speeds=None,
    segments=None,
    kinds=(),
    robot=FAR,
    robot_radius=ROBOT_R,
    params=None,
):
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    n = positions.shape[0]
    zeros = np.zeros((n, 2))
    segments = np.zeros((0, 2, 2)) if segments is None else segments
    model = SFMHumans(params or BARE)
    model.reset(np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2), tuple(kinds))
    context = HumanContext(
        positions=positions,
        velocities=zeros if velocities is None else np.asarray(velocities, dtype=np.float64),
        pref_velocities=zeros if prefs is None else np.asarray(prefs, dtype=np.float64),
        radii=np.full(n, R),
        speeds=np.full(n, 1.5) if speeds is None else np.asarray(speeds, dtype=np.float64),
        robot_position=np.asarray(robot, dtype=np.float64),
        robot_velocity=np.zeros(2),
        robot_radius=robot_radius,
        robot_max_speed=0.95,
        segments=np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2),
        segment_kinds=tuple(kinds),
        dt=DT,
    )
    return model.velocities(context)


def test_default_parameters_are_the_issues():
    p = SFMParams()
    assert (p.ki, p.a, p.b) == (KI, A, B)
    assert (p.wall_a, p.wall_b) == (WALL_A, WALL_B)
    assert (p.door_a, p.door_b) == (DOOR_A, DOOR_B)
    assert (p.offset, p.reference_radius) == (OFFSET, REFERENCE_RADIUS)
    assert SimConfig().sfm == p


def test_ki_relaxation_towards_the_desired_velocity():
    # v = (0.2, -0.1), v_des = (1.0, 0.3): v + dt * KI * (v_des - v) = (0.4, 0.0)
    out = _step([[0.0, 0.0]], velocities=[[0.2, -0.1]], prefs=[[1.0, 0.3]])
    np.testing.assert_allclose(out, [[0.4, 0.0]], atol=TOL)


def test_agent_repulsion_between_two_humans():
    # centres 0.8 m apart on the x axis: magnitude 3 exp((0.6 - 0.8) / 0.18) = 0.98758...
    out = _step([[0.0, 0.0], [0.8, 0.0]])
    f = 3.0 * math.exp(-0.2 / 0.18)
    assert f == pytest.approx(0.98757896, abs=1e-8)
    np.testing.assert_allclose(out, [[-DT * f, 0.0], [DT * f, 0.0]], atol=TOL)


def test_agent_repulsion_along_a_diagonal():
    # centres (0.3, 0.4) apart: d = 0.5, n_01 = -(0.6, 0.8)
    out = _step([[0.0, 0.0], [0.3, 0.4]])
    f = 3.0 * math.exp((0.6 - 0.5) / 0.18)
    np.testing.assert_allclose(out[0], -DT * f * np.array([0.6, 0.8]), atol=TOL)
    np.testing.assert_allclose(out[1], DT * f * np.array([0.6, 0.8]), atol=TOL)


def test_the_robot_is_one_of_the_agents():
    # robot (radius 0.25) 0.7 m straight ahead (+y): 3 exp((0.3 + 0.25 - 0.7) / 0.18) along -y
    out = _step([[0.0, 0.0]], robot=[0.0, 0.7])
    f = 3.0 * math.exp(-0.15 / 0.18)
    np.testing.assert_allclose(out, [[0.0, -DT * f]], atol=TOL)
    # a bigger robot pushes harder: the robot's own radius enters r_i + r_j
    big = _step([[0.0, 0.0]], robot=[0.0, 0.7], robot_radius=0.35)
    np.testing.assert_allclose(big, [[0.0, -DT * 3.0 * math.exp(-0.05 / 0.18)]], atol=TOL)


WALL = [[[1.0, -4.0], [1.0, 4.0]]]  # the corridor wall x = 1
DOOR = [[[0.5, 0.0], [1.0, 0.0]]]  # the right door panel


@pytest.mark.parametrize("d", [0.31, 0.34, 0.4])
def test_wall_repulsion_uses_the_wall_constants(d):
    out = _step([[1.0 - d, 2.0]], segments=WALL, kinds=("wall",))
    f = 2.0 * math.exp((0.3 - d) / 0.025)
    np.testing.assert_allclose(out, [[-DT * f, 0.0]], atol=TOL)


@pytest.mark.parametrize("d", [0.31, 0.4, 0.5])
def test_door_segment_repulsion_uses_its_own_constants(d):
    # below the panel's interior: closest point straight above, n = (0, -1)
    out = _step([[0.75, -d]], segments=DOOR, kinds=("door",))
    f = 6.0 * math.exp((0.3 - d) / 0.12)
    np.testing.assert_allclose(out, [[0.0, -DT * f]], atol=TOL)
    # the same segment declared a plain wall pushes with the wall constants
    out = _step([[0.75, -d]], segments=DOOR, kinds=("wall",))
    np.testing.assert_allclose(out, [[0.0, -DT * 2.0 * math.exp((0.3 - d) / 0.025)]], atol=TOL)


def test_door_repulsion_near_a_panel_end_points_away_from_the_end():
    # beside the doorway: the closest point of (0.5, 0)-(1, 0) to (0.3, 0.2) is the end (0.5, 0)
    out = _step([[0.3, 0.2]], speeds=[5.0], segments=DOOR, kinds=("door",))
    d = math.hypot(0.2, 0.2)
    f = 6.0 * math.exp((0.3 - d) / 0.12)
    n = np.array([-0.2, 0.2]) / d
    np.testing.assert_allclose(out, [DT * f * n], atol=TOL)


def test_speed_is_clipped_to_the_preferred_speed():
    # v + dt * KI * (v_des - v) = (0.9, 1.2), speed 1.5 > v_pref = 1.0: scaled to (0.6, 0.8)
    out = _step([[0.0, 0.0]], velocities=[[0.6, 0.8]], prefs=[[1.8, 2.4]], speeds=[1.0])
    np.testing.assert_allclose(out, [[0.6, 0.8]], atol=TOL)
    # below the preferred speed nothing is clipped
    out = _step([[0.0, 0.0]], velocities=[[0.6, 0.8]], prefs=[[1.8, 2.4]], speeds=[1.6])
    np.testing.assert_allclose(out, [[0.9, 1.2]], atol=TOL)


def test_every_term_together_in_the_doorway():
    """Two humans near the door with the robot close by, all four doorway segments."""
    segments, kinds = doorway_walls()  # walls x = -1, x = 1; door panels at y = 0
    pos = np.array([[0.3, 0.4], [-0.3, 0.8]])
    vel = np.array([[0.0, -0.8], [0.1, -0.5]])
    pref = np.array([[-0.3, -0.95], [0.3, -0.9]])
    robot = np.array([0.2, -0.3])
    speeds = [0.3, 1.2]
    out = _step(pos, vel, pref, speeds, segments, kinds, robot=robot)

    def expected(i):
        p = pos[i]
        f = KI * (pref[i] - vel[i])
        for q, rq in ((pos[1 - i], R), (robot, ROBOT_R)):
            d = math.dist(p, q)
            f = f + A * math.exp((R + rq - d) / B) * (p - q) / d
        # walls x = -1 and x = 1: closest points straight to the side
        for x_wall in (-1.0, 1.0):
            d = abs(p[0] - x_wall)
            n = np.array([math.copysign(1.0, p[0] - x_wall), 0.0])
            f = f + WALL_A * math.exp((R - d) / WALL_B) * n
        # door panels: both humans are inside the doorway (|x| < 0.5), so the closest points
        # are the panel ends (-0.5, 0) and (0.5, 0)
        for end in ((-0.5, 0.0), (0.5, 0.0)):
            d = math.dist(p, end)
            f = f + DOOR_A * math.exp((R - d) / DOOR_B) * (p - np.array(end)) / d
        v = vel[i] + DT * f
        return v * min(1.0, speeds[i] / math.hypot(*v))

    np.testing.assert_allclose(out, [expected(0), expected(1)], atol=TOL)
    assert math.hypot(*out[0]) == pytest.approx(0.3)  # human 0 is clipped, human 1 is not
    assert math.hypot(*out[1]) < 1.2


def _reference(pos, vel, pref, speeds, radii, robot, robot_r, segments, kinds):
    """A plain loop over agents and segments, written from the issue's formula."""
    out = np.zeros_like(pos)
    for i in range(len(pos)):
        f = KI * (pref[i] - vel[i])
        others = [(pos[j], radii[j]) for j in range(len(pos)) if j != i] + [(robot, robot_r)]
        for q, rq in others:
            d = math.dist(pos[i], q)
            f = f + A * math.exp((radii[i] + rq - d) / B) * (pos[i] - q) / d
        for (a, b), kind in zip(segments, kinds, strict=True):
            aw, bw = (DOOR_A, DOOR_B) if kind == "door" else (WALL_A, WALL_B)
            ab = b - a
            s = min(1.0, max(0.0, float((pos[i] - a) @ ab / (ab @ ab))))
            c = a + s * ab
            d = math.dist(pos[i], c)
            f = f + aw * math.exp((radii[i] - d) / bw) * (pos[i] - c) / d
        v = vel[i] + DT * f
        speed = math.hypot(*v)
        out[i] = v * (speeds[i] / speed) if speed > speeds[i] else v
    return out


def test_random_states_match_a_loop_over_the_formula():
    segments, kinds = doorway_walls()
    rng = np.random.default_rng(7)
    for _ in range(50):
        n = int(rng.integers(1, 6))
        pos = np.column_stack([rng.uniform(-0.65, 0.65, n), rng.uniform(-1.0, 1.0, n)])
        vel = rng.uniform(-1.0, 1.0, (n, 2))
        pref = rng.uniform(-1.0, 1.0, (n, 2))
        speeds = rng.uniform(0.5, 1.5, n)
        robot = np.array([rng.uniform(-0.7, 0.7), rng.uniform(-2.0, 2.0)])
        out = _step(pos, vel, pref, speeds, segments, kinds, robot=robot)
        ref = _reference(pos, vel, pref, speeds, np.full(n, R), robot, ROBOT_R, segments, kinds)
        np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-12)


def test_offsets_of_the_papers_simulator_on_the_agent_term():
    """Default offsets: exponent (r_i + r_j + |0.3 - r_j| + 0.01 - d) / B; the robot (r 0.25)
    counts 0.05 more than its radius."""
    d = 0.8
    out = _step([[0.0, 0.0], [d, 0.0]], params=SFMParams())
    f = A * math.exp((2 * R + OFFSET - d) / B)
    np.testing.assert_allclose(out[0], [-DT * f, 0.0], atol=TOL)
    out = _step([[0.0, 0.0]], robot=[0.0, d], params=SFMParams())
    f = A * math.exp((R + ROBOT_R + abs(REFERENCE_RADIUS - ROBOT_R) + OFFSET - d) / B)
    np.testing.assert_allclose(out[0], [0.0, -DT * f], atol=TOL)


def test_offsets_of_the_papers_simulator_on_the_wall_term():
    segments, _ = doorway_walls()
    x = -1.0 + 0.34  # 0.34 m from the left wall (the only segment)
    out = _step([[x, -3.0]], segments=segments[:1], kinds=("wall",), params=SFMParams())
    f = WALL_A * math.exp((R + OFFSET - 0.34) / WALL_B)
    np.testing.assert_allclose(out[0], [DT * f, 0.0], rtol=1e-9, atol=TOL)
