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
    SPLIT_SIZES,
    blocked_goal,
    compute_digests,
    doorway_blocked,
    generate,
    generate_doorway,
    generate_doorway_headon,
    get_scenario_set,
    list_scenario_sets,
    pinned_digests,
    register_scenario_set,
    scenario_seed,
    scenario_set,
)
from crowdnav.sim.scenarios.doorway import (
    DOORWAY_ROBOT_GOAL,
    DOORWAY_ROBOT_START,
    HUMAN_CLEARANCE,
    HUMAN_RADIUS,
    ROBOT_CLEARANCE,
    door_target,
    draw_doorway_humans,
)


def test_fixed_splits_match_the_shipped_digests():
    """Same scenarios on every machine: regenerating gives the pinned SHA-256 digests."""
    assert compute_digests() == pinned_digests()


def test_split_seeds_are_disjoint():
    for family in ("doorway-headon", "circle_crossing"):
        seeds = {
            split: {
                scenario_seed(family, split, n, i)
                for n in (3, 5)
                for i in range(SPLIT_SIZES[split])
            }
            for split in ("test", "val")
        }
        train = {scenario_seed(family, "train", n, i) for n in (3, 5) for i in range(2000)}
        assert len(seeds["test"]) == 1000 and len(seeds["val"]) == 200
        assert not (seeds["test"] & seeds["val"]) and not (train & (seeds["test"] | seeds["val"]))


def test_doorway_seeds_are_the_papers():
    """test i -> 1000 + i, validation i -> i, training i -> 2000 + i, the same for every N."""
    for n in (3, 5):
        assert [scenario_seed("doorway", "test", n, i) for i in (0, 499)] == [1000, 1499]
        assert [scenario_seed("doorway", "val", n, i) for i in (0, 99)] == [0, 99]
        assert scenario_seed("doorway", "train", n, 7) == 2007
    a = generate("doorway", 3, "test", 4)
    assert a.seed == 1004 and a.same_as(dataclasses.replace(generate_doorway(1004, 3), meta=a.meta))


def test_headon_scenarios_respect_the_generator_rules():
    for n in (3, 5):
        for scen in scenario_set("doorway-headon", n, "val"):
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
            assert scen.human_head_start_steps == 0 and scen.door_band == 0.0


def test_headon_direction_frequency_is_about_085():
    towards = [
        float(np.mean(s.human_starts[:, 1] > 0))
        for s in scenario_set("doorway-headon", 5, "test")
    ]
    assert abs(np.mean(towards) - 0.85) < 0.03  # 2500 draws: 3 sigma ~ 0.021


ROBOT_SIDE_SHARE = {3: 0.5973, 5: 0.5908}
"""Share of the 1500 (N=3) / 2500 (N=5) humans of the doorway test split starting at y < 0,
as our generator gives it for the paper's rule (the issue: about 0.60)."""


@pytest.mark.parametrize("n", [3, 5])
def test_doorway_test_split_starts_60_percent_on_the_robots_side(n):
    scenes = scenario_set("doorway", n, "test")
    starts = np.concatenate([s.human_starts for s in scenes])
    assert np.mean(starts[:, 1] < 0.0) == pytest.approx(ROBOT_SIDE_SHARE[n], abs=5e-4)
    assert abs(np.mean(starts[:, 1] < 0.0) - 0.60) < 0.02


def test_doorway_draw_goes_with_the_robot_85_percent_of_the_time():
    """Before rejection, d = -1 (the robot's way) is drawn with probability 0.85."""
    drawn = []
    for i in range(500):
        drawn += draw_doorway_humans(np.random.default_rng(1000 + i), 5)["directions_drawn"]
    share = np.mean(np.array(drawn) == -1)
    assert len(drawn) > 2500 and abs(share - 0.85) < 3 * math.sqrt(0.85 * 0.15 / len(drawn))


@pytest.mark.parametrize("n", [3, 5])
def test_doorway_starts_and_goals_keep_the_papers_clearances(n):
    r, r_robot = HUMAN_RADIUS, 0.25
    for s in scenario_set("doorway", n, "test"):
        starts, goals = s.human_starts, s.human_goals
        assert np.all(np.linalg.norm(starts - DOORWAY_ROBOT_START, axis=1) >= r + r_robot + 0.2)
        d = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.eye(n) * 99
        assert d.min() >= 2 * r
        assert point_segment_distance(starts, s.obstacles).min() >= r + 0.01
        assert point_segment_distance(goals, s.obstacles).min() >= r
        assert np.all(np.linalg.norm(goals - DOORWAY_ROBOT_GOAL, axis=1) >= r + r_robot)
        for j in range(n):  # goals clear of every earlier human's target at its draw
            for k in range(j):
                target = door_target(tuple(starts[k]), tuple(goals[k]))
                assert np.linalg.norm(goals[j] - target) >= 2 * r
        assert np.all((s.human_speeds >= 0.5) & (s.human_speeds <= 1.5))
        assert np.all(np.abs(starts[:, 0]) <= 0.7) and np.all(np.abs(goals[:, 0]) <= 0.7)
        x_min, x_max, y_min, y_max = s.bounds
        assert y_min <= min(starts[:, 1].min(), goals[:, 1].min()) and x_min <= -1.0
        assert y_max >= max(starts[:, 1].max(), goals[:, 1].max()) and x_max >= 1.0
        assert s.human_head_start_steps == 10 and s.door_band == 0.2
        assert s.preferred_velocity_rule == "native"


def test_doorway_scenes_spread_beyond_the_corridor_when_crowded():
    """h grows at every rejection: about a quarter (N=3) / half (N=5) of the scenes have a start
    or goal beyond |y| = 4 (the issue's figures)."""
    for n, share in ((3, 0.25), (5, 0.5)):
        beyond = [
            np.abs(np.vstack([s.human_starts, s.human_goals])[:, 1]).max() > 4.0
            for s in scenario_set("doorway", n, "test")
        ]
        assert abs(np.mean(beyond) - share) < 0.05


def test_generation_is_reproducible_and_seed_dependent():
    for gen in (generate_doorway, generate_doorway_headon):
        a, b = gen(123, 5), gen(123, 5)
        assert a.same_as(b)
        assert not a.same_as(gen(124, 5))


def test_train_split_on_demand():
    for family in ("doorway", "doorway-headon"):
        s = generate(family, 3, "train", 12345)
        assert s.meta["split"] == "train" and s.seed == scenario_seed(family, "train", 3, 12345)
        with pytest.raises(ConfigError, match="count"):
            scenario_set(family, 3, "train")
        assert len(scenario_set(family, 3, "train", count=4)) == 4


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
    assert original[0].human_head_start_steps == 10
    loaded = ScenarioSet.load(original.save(tmp_path / "set.json"))
    assert len(loaded) == len(original)
    assert all(a.same_as(b) for a, b in zip(original, loaded, strict=True))


def test_user_sets_can_be_registered_and_listed():
    custom = ScenarioSet("my-corridor", (doorway_blocked(), blocked_goal()))
    register_scenario_set(custom, overwrite=True)
    assert "my-corridor" in list_scenario_sets()
    assert get_scenario_set("my-corridor") is custom
    assert "doorway-n3-test" in list_scenario_sets()
    assert "doorway-headon-n3-test" in list_scenario_sets()
    assert len(get_scenario_set("doorway-n5-val")) == 100
    assert get_scenario_set("doorway-headon-n5-val")[0].meta["family"] == "doorway-headon"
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
    for s in scenario_set("doorway-headon", 5, "val"):
        assert point_segment_distance(s.human_starts, s.obstacles).min() >= HUMAN_RADIUS
        assert isinstance(s, Scenario)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("door_band", -0.1, "door_band must be >= 0"),
        ("preferred_velocity_rule", "teleport", "preferred_velocity_rule must be one of"),
        ("human_head_start_steps", -1, "human_head_start_steps must be a non-negative"),
        ("human_head_start_steps", 2.5, "human_head_start_steps must be a non-negative"),
    ],
)
def test_human_behaviour_fields_are_validated(field, value, match):
    with pytest.raises(ScenarioError, match=match):
        dataclasses.replace(_doorway(), **{field: value})


def test_scenarios_without_the_new_fields_still_load():
    data = generate("doorway-headon", 3, "val", 0).to_dict()
    for key in ("door_band", "preferred_velocity_rule", "human_head_start_steps"):
        del data[key]
    loaded = Scenario.from_dict(data)
    assert loaded.same_as(generate("doorway-headon", 3, "val", 0))


def test_version_1_sets_still_load(tmp_path):
    data = ScenarioSet("old", (generate("doorway-headon", 3, "val", 0),)).to_dict()
    assert data["format_version"] == 2
    data["format_version"] = 1
    for key in ("door_band", "preferred_velocity_rule", "human_head_start_steps"):
        del data["scenarios"][0][key]
    assert ScenarioSet.from_dict(data)[0].same_as(generate("doorway-headon", 3, "val", 0))
    data["format_version"] = 3
    with pytest.raises(ScenarioError, match="format_version must be one of"):
        ScenarioSet.from_dict(data)
