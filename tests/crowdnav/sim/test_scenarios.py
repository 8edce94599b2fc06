"""Scenario data, generators, splits and their stability."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from crowdnav.sim import CrowdNavEnv, Scenario, ScenarioError, ScenarioSet, SimConfig, World
from crowdnav.sim.errors import ConfigError
from crowdnav.sim.geometry import point_segment_distance
from crowdnav.sim.scenarios import (
    DOORWAY_ROBOT_START,
    HUMAN_CLEARANCE,
    HUMAN_RADIUS,
    ROBOT_CLEARANCE,
    SPLIT_SIZES,
    blocked_goal,
    compute_digests,
    doorway_blocked,
    generate,
    generate_doorway,
    get_scenario_set,
    list_scenario_sets,
    pinned_digests,
    register_scenario_set,
    scenario_seed,
    scenario_set,
)


def test_fixed_splits_match_the_shipped_digests():
    """Same scenarios on every machine: regenerating gives the pinned SHA-256 digests."""
    assert compute_digests() == pinned_digests()


def test_split_seeds_are_disjoint():
    seeds = {
        split: {scenario_seed(split, n, i) for n in (3, 5) for i in range(SPLIT_SIZES[split])}
        for split in ("test", "val")
    }
    train = {scenario_seed("train", n, i) for n in (3, 5) for i in range(2000)}
    assert len(seeds["test"]) == 1000 and len(seeds["val"]) == 200
    assert not (seeds["test"] & seeds["val"]) and not (train & (seeds["test"] | seeds["val"]))


def test_doorway_scenarios_respect_the_generator_rules():
    for n in (3, 5):
        for scen in scenario_set("doorway", n, "val"):
            starts, goals = scen.human_starts, scen.human_goals
            assert np.all(np.abs(starts[:, 0]) <= 0.65) and np.all(np.abs(goals[:, 0]) <= 0.65)
            assert np.all((np.abs(starts[:, 1]) >= 0.8) & (np.abs(starts[:, 1]) <= 3.5))
            # every human crosses the doorway
            assert np.all(np.sign(starts[:, 1]) == -np.sign(goals[:, 1]))
            assert np.all((scen.human_speeds >= 0.5) & (scen.human_speeds <= 1.5))
            d = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.eye(n) * 99
            assert d.min() >= 2 * HUMAN_RADIUS + HUMAN_CLEARANCE
            to_robot = np.linalg.norm(starts - np.array(DOORWAY_ROBOT_START), axis=1)
            assert to_robot.min() >= HUMAN_RADIUS + ROBOT_CLEARANCE


def test_direction_frequency_is_about_085():
    towards = [
        float(np.mean(s.human_starts[:, 1] > 0)) for s in scenario_set("doorway", 5, "test")
    ]
    assert abs(np.mean(towards) - 0.85) < 0.03  # 2500 draws: 3 sigma ~ 0.021


def test_generation_is_reproducible_and_seed_dependent():
    a, b = generate_doorway(123, 5), generate_doorway(123, 5)
    assert a.same_as(b)
    assert not a.same_as(generate_doorway(124, 5))


def test_train_split_on_demand():
    s = generate("doorway", 3, "train", 12345)
    assert s.meta["split"] == "train" and s.seed == scenario_seed("train", 3, 12345)
    with pytest.raises(ConfigError, match="count"):
        scenario_set("doorway", 3, "train")
    assert len(scenario_set("doorway", 3, "train", count=4)) == 4


def test_qualitative_scenarios_match_the_issue():
    bg = blocked_goal()
    assert bg.obstacles.shape == (0, 2, 2)
    np.testing.assert_array_equal(bg.human_starts[:2], bg.human_goals[:2])
    np.testing.assert_array_equal(bg.human_goals[2], [2.5, 1.0])
    assert bg.human_speeds[2] == 0.8
    db = doorway_blocked()
    np.testing.assert_array_equal(db.human_starts[0], [0.0, 0.1])
    np.testing.assert_array_equal(db.human_goals[1:], [[0.2, -3.5], [-0.2, -3.5]])


def test_circle_crossing_humans_cross_the_circle():
    s = generate("circle_crossing", 5, "test", 0)
    np.testing.assert_array_equal(s.human_goals, -s.human_starts)
    radii = np.linalg.norm(s.human_starts, axis=1)
    assert np.all(np.abs(radii - 4.0) <= math.sqrt(2) * 0.5 + 1e-12)


def test_sets_round_trip_through_json(tmp_path):
    original = scenario_set("doorway", 3, "val")
    loaded = ScenarioSet.load(original.save(tmp_path / "set.json"))
    assert len(loaded) == len(original)
    assert all(a.same_as(b) for a, b in zip(original, loaded, strict=True))


def test_user_sets_can_be_registered_and_listed():
    custom = ScenarioSet("my-corridor", (doorway_blocked(), blocked_goal()))
    register_scenario_set(custom, overwrite=True)
    assert "my-corridor" in list_scenario_sets()
    assert get_scenario_set("my-corridor") is custom
    assert "doorway-n3-test" in list_scenario_sets()
    assert len(get_scenario_set("doorway-n5-val")) == 100
    with pytest.raises(ConfigError, match="unknown scenario set"):
        get_scenario_set("nope")


def _doorway():
    return doorway_blocked()


def test_start_inside_a_wall_raises():
    base = _doorway()
    starts = base.human_starts.copy()
    starts[1] = [0.9, 2.0]  # 0.1 m from the wall x = 1, radius 0.3
    with pytest.raises(ScenarioError, match="inside wall 1"):
        dataclasses.replace(base, human_starts=starts)
    with pytest.raises(ScenarioError, match="robot start .* inside wall"):
        dataclasses.replace(base, robot_start=[0.7, 0.1]).check_robot(0.25)


@pytest.mark.parametrize(
    "goal,wall,distance",
    [
        ((0.95, 1.5), 1, "0.050"),  # inside the corridor wall x = 1
        ((0.4, 0.0), 3, "0.100"),  # in the doorway, 0.1 m from the end of door segment 3
        ((-0.7, 0.2), 2, "0.200"),  # beside door segment 2, closer than the robot radius
    ],
)
def test_robot_goal_inside_or_too_close_to_a_wall_raises(goal, wall, distance):
    bad = dataclasses.replace(_doorway(), robot_goal=goal)
    match = rf"robot goal \[{goal[0]}, {goal[1]}\] is inside wall {wall} .*distance {distance} m"
    with pytest.raises(ScenarioError, match=match):
        bad.check_robot(0.25)
    with pytest.raises(ScenarioError, match=match):
        World(bad, SimConfig())
    env = CrowdNavEnv(scenario_set=ScenarioSet("bad-goal", (bad,)))
    with pytest.raises(ScenarioError, match=match):
        env.reset(options={"scenario": 0})


def test_robot_goal_at_exactly_the_robot_radius_from_a_wall_is_accepted():
    dataclasses.replace(_doorway(), robot_goal=(0.75, 1.5)).check_robot(0.25)
    dataclasses.replace(_doorway(), robot_goal=(0.0, 0.0)).check_robot(0.25)  # doorway centre


def test_overlapping_agents_raise():
    base = _doorway()
    starts = base.human_starts.copy()
    starts[2] = starts[1] + [0.3, 0.0]
    with pytest.raises(ScenarioError, match="humans 1 and 2 overlap"):
        dataclasses.replace(base, human_starts=starts)
    with pytest.raises(ScenarioError, match="robot start overlaps human 0"):
        dataclasses.replace(base, robot_start=[0.0, -0.3]).check_robot(0.25)


def test_goal_outside_the_map_raises():
    base = _doorway()
    goals = base.human_goals.copy()
    goals[1] = [0.0, -7.0]
    with pytest.raises(ScenarioError, match="human 1 goal .* outside the map"):
        dataclasses.replace(base, human_goals=goals)
    with pytest.raises(ScenarioError, match="robot goal .* outside the map"):
        dataclasses.replace(base, robot_goal=[3.0, 0.0]).check_robot(0.25)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("human_speeds", [1.0, math.nan, 1.0], "human_speeds must be finite"),
        ("human_radii", [0.3, 0.3], r"human_radii must have shape \(3,\)"),
        ("obstacle_kinds", ("wall", "wall", "door", "glass"), "obstacle_kinds\\[3\\]"),
        ("bounds", (1.0, -1.0, -4.0, 4.0), "bounds"),
    ],
)
def test_malformed_fields_raise_naming_the_field(field, value, match):
    with pytest.raises(ScenarioError, match=match):
        dataclasses.replace(_doorway(), **{field: value})


def test_generated_doorway_starts_are_clear_of_walls():
    for s in scenario_set("doorway", 5, "val"):
        assert point_segment_distance(s.human_starts, s.obstacles).min() >= HUMAN_RADIUS
        assert isinstance(s, Scenario)
