"""Where humans head: the door-centre waypoint rule of the paper's simulator and plain waypoints."""

from __future__ import annotations

import numpy as np
from crowdnav.sim import SFMHumans, SimConfig, World, generate
from crowdnav.sim.humans.goals import advance_waypoints, door_gates, preferred_velocities
from crowdnav.sim.scenarios.doorway import doorway_walls

DOOR = np.array([[0.0, 0.0]])
SEGMENTS, KINDS = doorway_walls()
GOAL = np.array([[0.6, -2.0]])  # below the door; the human comes from above


def _pref(position, index, radius=0.5):
    return preferred_velocities(
        np.array([position]), GOAL, (DOOR,), np.array([index]), np.array([1.0]), 0.25,
        waypoint_radius=radius,
    )[0]  # fmt: skip


def _index(position, index=0):
    gates = door_gates((DOOR,), SEGMENTS, KINDS)
    return int(
        advance_waypoints(
            np.array([position]), (DOOR,), np.array([index]), 0.5, goals=GOAL, gates=gates
        )[0]
    )


def test_the_door_centre_is_a_door_waypoint_and_other_points_are_not():
    gates = door_gates((DOOR, np.array([[0.0, 2.0], [0.3, 0.0]])), SEGMENTS, KINDS)
    np.testing.assert_array_equal(np.abs(gates[0]), [[0.0, 1.0]])  # normal of the line y = 0
    np.testing.assert_array_equal(np.abs(gates[1]), [[0.0, 0.0], [0.0, 1.0]])
    # walls are not doors: no gates without door segments
    np.testing.assert_array_equal(door_gates((DOOR,), SEGMENTS[:2], KINDS[:2])[0], [[0.0, 0.0]])


def test_door_waypoint_is_passed_only_through_the_door():
    assert _index([0.35, 0.3]) == 0  # within 0.5 m of the door centre but beside the doorway
    assert _index([0.0, 0.01]) == 0
    assert _index([0.0, 0.0]) == 1  # on the door line
    assert _index([0.3, -0.2]) == 1
    assert _index([0.4, 0.3], index=1) == 0  # pushed back through the door: pass it again
    assert _index([0.1, -3.0], index=1) == 1


def test_a_human_goal_on_its_own_side_of_the_door_needs_no_door():
    gates = door_gates((DOOR,), SEGMENTS, KINDS)
    index = advance_waypoints(
        np.array([[0.0, 2.0]]), (DOOR,), np.array([0]), 0.5, goals=np.array([[0.3, 1.0]]),
        gates=gates,
    )  # fmt: skip
    assert index.tolist() == [1]


def test_preferred_velocity_follows_the_door_rule():
    # far from the door: full speed towards the door centre
    np.testing.assert_allclose(_pref([0.0, 2.0], 0), [0.0, -1.0])
    # within 0.5 m of the door centre: towards the goal, although the door is not passed yet
    p = np.array([0.35, 0.3])
    expected = (GOAL[0] - p) / np.linalg.norm(GOAL[0] - p)
    np.testing.assert_allclose(_pref(p, 0), expected)
    # pushed out of the 0.5 m circle again (still before the door): the door centre again
    p = np.array([0.6, 0.5])
    np.testing.assert_allclose(_pref(p, 0), -p / np.linalg.norm(p))
    # without waypoint_radius (the old call) only the index decides
    p = np.array([0.35, 0.3])
    np.testing.assert_allclose(_pref(p, 0, radius=None), -p / np.linalg.norm(p))


def test_plain_waypoints_are_passed_within_the_radius_for_good():
    points = np.array([[0.0, 2.0]])
    index = advance_waypoints(np.array([[0.3, 2.0]]), (points,), np.array([0]), 0.5)
    assert index.tolist() == [1]
    gates = door_gates((points,), SEGMENTS, KINDS)
    index = advance_waypoints(
        np.array([[0.3, 2.6]]), (points,), np.array([1]), 0.5, goals=GOAL, gates=gates
    )
    assert index.tolist() == [1]


def test_world_humans_that_are_pushed_back_head_for_the_door_again():
    """val scenario 12 (N = 3): the robot pushes human 1 back up through the doorway after it has
    crossed; under the old latched rule it then pressed towards its goal against the right door
    panel for the rest of the episode (ending at y = 0.4 above the panel)."""
    world = World(
        generate("doorway-headon", 3, "val", 12), SimConfig(human_model="sfm"), SFMHumans()
    )
    indices = []
    for _ in range(120):
        v = min(0.95, float(np.linalg.norm(world.scenario.robot_goal - world.state.robot_pose[:2])))
        offset = world.scenario.robot_goal - world.state.robot_pose[:2]
        w = np.clip(2.0 * (np.arctan2(offset[1], offset[0]) - world.state.robot_pose[2]), -1, 1)
        world.step([v, w])
        indices.append(int(world.state.waypoint_index[1]))
    assert 1 in indices and indices.index(1) < indices.index(0, indices.index(1))  # back again
    assert world.state.human_positions[1, 1] < 0.0  # and through the door in the end


def _index_band(position, index=0, goal=GOAL, band=0.2):
    gates = door_gates((DOOR,), SEGMENTS, KINDS)
    return int(
        advance_waypoints(
            np.array([position]), (DOOR,), np.array([index]), 0.5, goals=goal, gates=gates,
            door_band=band,
        )[0]
    )  # fmt: skip


def test_door_band_rule_of_the_papers_simulator():
    """CrowdNav+ get_g_xy: the door centre is the target only while the human and its goal lie
    beyond |y| > 0.2 on opposite sides; inside the band the human heads for its goal."""
    assert _index_band([0.0, 0.3]) == 0  # above the band, goal below: must cross
    assert _index_band([0.0, 0.2]) == 1  # on the band's edge: inside
    assert _index_band([0.7, 0.1]) == 1  # inside the band beside the door panel
    assert _index_band([0.0, 0.25], index=1) == 0  # pushed back beyond the band
    assert _index_band([0.0, 2.0], goal=np.array([[0.3, -0.1]])) == 1  # goal in the band
    assert _index_band([0.0, 0.1], band=0.0) == 0  # without a band: the door line decides


def test_relax_and_full_speed_preferred_velocities():
    goal = np.array([[0.0, -2.0]])
    no_waypoints = (np.zeros((0, 2)),)

    def pref(position, rule, speed=1.0):
        return preferred_velocities(
            np.array([position]), goal, no_waypoints, np.array([0]), np.array([speed]), 0.25,
            rule=rule,
        )[0]  # fmt: skip

    # far: v_pref - 1e-3 along the offset
    np.testing.assert_allclose(pref([0.0, 1.0], "relax"), [0.0, -(1.0 - 1e-3)])
    # closer than v_pref - 1e-3: the offset itself (a 1 s time constant)
    np.testing.assert_allclose(pref([0.3, -1.6], "relax"), [-0.3, -0.4])
    np.testing.assert_allclose(pref([0.0, -1.95], "relax"), [0.0, -0.05])
    # full speed: v_pref along the offset however close
    np.testing.assert_allclose(pref([0.0, -1.95], "full_speed"), [0.0, -1.0])
    # arrive: what lands on the goal in one step (0.05 / 0.25 = 0.2 m/s), zero within 0.1 m
    np.testing.assert_allclose(pref([0.0, -1.5], "arrive"), [0.0, -1.0])
    np.testing.assert_allclose(pref([0.0, -1.95], "arrive"), [0.0, 0.0])
    np.testing.assert_allclose(pref([0.0, -1.85], "arrive"), [0.0, -0.6])


def test_each_human_model_uses_its_own_rule_in_the_doorway_family():
    scen = generate("doorway", 3, "val", 0)
    assert scen.preferred_velocity_rule == "native"
    assert World(scen, SimConfig(human_model="orca")).preferred_velocity_rule == "relax"
    assert World(scen, SimConfig(human_model="sfm")).preferred_velocity_rule == "full_speed"
    headon = generate("doorway-headon", 3, "val", 0)
    assert World(headon, SimConfig(human_model="orca")).preferred_velocity_rule == "arrive"
