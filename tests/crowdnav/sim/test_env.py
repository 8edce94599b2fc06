"""The gymnasium environment: API, observation, info, clipping, bad input, recording."""

from __future__ import annotations

import json
import math

import crowdnav.sim  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from crowdnav.experiments import export_episode
from crowdnav.experiments import rollout as run_episode
from crowdnav.policies.trivial import go_straight
from crowdnav.sim import (
    ActionError,
    CrowdNavEnv,
    EpisodeRecord,
    Observation,
    RecordEpisode,
    SimConfig,
)
from crowdnav.sim.errors import ConfigError, SimulatorError
from crowdnav.sim.record import RecordError
from gymnasium.utils.env_checker import check_env


@pytest.mark.parametrize(
    "env_id,n", [("crowdnav/Doorway-v0", 3), ("crowdnav/CircleCrossing-v0", 5)]
)
def test_registered_ids_make_envs(env_id, n):
    env = gym.make(env_id, humans=n, human_model="sfm", split="val")
    obs, info = env.reset(options={"scenario": 2})
    assert obs["human_positions"].shape == (n, 2)
    assert env.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
    assert env.observation_space.contains(obs)
    assert isinstance(reward, float) and not terminated and not truncated


@pytest.mark.filterwarnings("ignore:.*(infinity|symmetric and normalized).*")
def test_passes_the_gymnasium_env_checker():
    check_env(CrowdNavEnv("doorway", humans=3), skip_render_check=True)


def test_reset_starts_the_requested_scenario():
    env = RecordEpisode(CrowdNavEnv("doorway-headon", humans=5, split="test"))
    obs, info = env.reset(options={"scenario": 17})
    scen = crowdnav.sim.generate("doorway-headon", 5, "test", 17)
    np.testing.assert_array_equal(obs["human_positions"], scen.human_starts)
    np.testing.assert_array_equal(obs["robot_position"], [0.0, -1.5])
    assert obs["robot_heading"][0] == pytest.approx(math.pi / 2)
    assert info["scenario"] == 17
    with pytest.raises(ConfigError, match="scenario must be in"):
        env.reset(options={"scenario": 500})


def test_privileged_information_is_only_in_info():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    obs, info = env.reset(options={"scenario": 0})
    scen = env.unwrapped.world.scenario
    np.testing.assert_array_equal(info["human_goals"], scen.human_goals)
    np.testing.assert_array_equal(info["human_preferred_speeds"], scen.human_speeds)
    for value in obs.values():
        for secret in (scen.human_goals, scen.human_speeds):
            assert value.shape != secret.shape or not np.array_equal(value, secret)
    typed = Observation.from_dict(obs)
    assert not hasattr(typed, "human_goals")
    assert typed.n_humans == 3 and typed.robot_state.shape == (3,)


def test_action_beyond_limits_is_clipped_and_reported():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    env.reset(options={"scenario": 0})
    _, _, _, _, info = env.step([3.0, -5.0])
    assert info["action_clipped"]
    assert info["action"]["requested"] == [3.0, -5.0]
    assert info["action"]["applied"] == [pytest.approx(0.125), pytest.approx(-1.047)]
    assert set(info["action"]["reasons"]) >= {"v_max", "acceleration", "w_max"}
    record = env.record()
    first = record.head_start_steps  # the robot's first step follows the head start
    np.testing.assert_allclose(record.robot_controls[first], [0.125, -1.047])
    _, _, _, _, info = env.step([0.1, 0.0])
    assert not info["action_clipped"]


@pytest.mark.parametrize("bad", [[math.nan, 0.0], [0.0, math.inf], [1.0], "fast"])
def test_bad_actions_raise(bad):
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    env.reset(options={"scenario": 0})
    with pytest.raises(ActionError):
        env.step(bad)


def test_step_before_reset_and_after_the_end_raise():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    with pytest.raises(SimulatorError, match="reset"):
        env.step([0.0, 0.0])
    run_episode(env, go_straight, 0)
    with pytest.raises(SimulatorError, match="episode is over"):
        env.step([0.0, 0.0])


def test_goal_terminates_and_time_limit_truncates():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3, config=SimConfig(time_limit=2.0)))
    env.reset(options={"scenario": 0})
    flags = [env.step([0.0, 0.0])[2:4] for _ in range(8)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    record = run_episode(env, "go_straight", 3)
    assert record.meta["terminated"]
    assert np.linalg.norm(record.robot_positions[-1] - record.robot_goal) < 0.25


def test_collision_does_not_end_the_episode_or_cancel_success():
    """go_straight drives through the humans standing near the goal of `blocked-goal`."""
    env = RecordEpisode(CrowdNavEnv(scenario_set="blocked-goal", human_model="orca"))
    obs, _ = env.reset(options={"scenario": 0})
    steps = []
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(go_straight(obs))
        steps.append((info["collision"], terminated, reward))
    collided_and_went_on = [i for i, (c, t, _) in enumerate(steps) if c and not t]
    assert collided_and_went_on, "expected the robot to touch a standing human on its way"
    assert terminated and info["success"]
    penalised = steps[collided_and_went_on[0]]
    free = steps[collided_and_went_on[0] - 3]
    assert not free[0] and penalised[2] < free[2]  # collision penalty in the reward


def test_walls_stop_the_robot_and_are_reported():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    env.reset(options={"scenario": 0})
    contacts = []
    for _ in range(40):  # turn left until facing the wall x = -1, then drive into it
        heading = float(env.unwrapped.world.state.robot_pose[2]) % (2 * math.pi)
        _, _, _, _, info = env.step([0.95, 1.047 if heading < math.pi else 0.0])
        contacts.append(bool(info["wall_contacts"]["robot"]))
    assert any(contacts)
    assert env.unwrapped.world.state.robot_pose[0] >= -1.0 + 0.25 - 1e-9
    assert env.record().robot_positions[:, 0].min() >= -1.0 + 0.25 - 1e-9


def test_invalid_config_names_field_and_value():
    with pytest.raises(ConfigError, match="dt") as err:
        SimConfig(dt=-0.25)
    assert "-0.25" in str(err.value)
    with pytest.raises(ConfigError, match="human_model"):
        CrowdNavEnv("doorway", human_model="boids")
    with pytest.raises(ConfigError, match="split"):
        CrowdNavEnv("doorway", split="holdout")
    with pytest.raises(ConfigError, match="humans"):
        CrowdNavEnv("doorway", humans=-1)
    with pytest.raises(ConfigError, match="time_limit"):
        SimConfig(time_limit=90.1)
    cfg = SimConfig.from_dict({"time_limit": 30.0, "unicycle": {"v_max": 0.5}})
    assert cfg.max_steps == 120 and cfg.unicycle.v_max == 0.5


def test_holonomic_robot_option():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3, config=SimConfig(robot="holonomic")))
    env.reset(options={"scenario": 0})
    obs, _, _, _, info = env.step([0.0, 2.0])
    assert info["action_clipped"] and info["action"]["applied"] == [0.0, 0.95]
    np.testing.assert_allclose(obs["robot_position"], [0.0, -1.5 + 0.25 * 0.95])


def test_record_round_trips_through_json(tmp_path):
    env = RecordEpisode(CrowdNavEnv("doorway", humans=5, human_model="sfm"))
    env.reset(options={"scenario": 4})
    for k in range(6):
        env.annotate(plan=np.full((8, 2), float(k)), predictions=np.zeros((5, 8, 2)))
        env.step([0.5, 0.1])
    record = env.record()
    data = json.loads(record.to_json())
    assert set(data) == {"dt", "robot", "humans", "obstacles", "plans", "predictions", "meta",
                         "head_start_steps"}  # fmt: skip  (no decision times: not annotated)
    assert set(data["robot"]) == {"radius", "goal", "positions", "headings", "velocities",
                                  "controls"}  # fmt: skip
    k = data["head_start_steps"]
    assert k == 10
    assert np.array(data["robot"]["positions"]).shape == (k + 7, 2)
    assert np.array(data["robot"]["controls"]).shape == (k + 6, 2)
    assert np.array(data["humans"]["positions"]).shape == (k + 7, 5, 2)
    assert np.array(data["obstacles"]).shape == (4, 2, 2)
    loaded = EpisodeRecord.load(record.save(tmp_path / "ep.json"))
    assert loaded.equals(record)
    np.testing.assert_array_equal(loaded.human_velocities, record.human_velocities)
    assert loaded.plans[k + 3][0, 0] == 3.0 and loaded.plans[k - 1] is None


def test_malformed_record_raises():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    env.reset(options={"scenario": 0})
    env.step([0.1, 0.0])
    data = env.record().to_dict()
    data["robot"]["headings"] = data["robot"]["headings"][:-1]
    with pytest.raises(RecordError, match="robot.headings"):
        EpisodeRecord.from_dict(data)
    del data["humans"]
    with pytest.raises(RecordError, match="humans"):
        EpisodeRecord.from_dict(data)


def test_export_episode_writes_a_loadable_record(tmp_path):
    path = tmp_path / "episode.json"
    record = export_episode(path, family="doorway", humans=3, scenario=1, policy="go_straight")
    assert EpisodeRecord.load(path).equals(record)
    assert record.meta["scenario_index"] == 1 and record.meta["human_model"] == "orca"


def test_observation_noise_is_seeded():
    cfg = SimConfig(observation_noise_std=0.05)
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3, config=cfg))
    a, _ = env.reset(seed=1, options={"scenario": 0})
    b, _ = env.reset(seed=1, options={"scenario": 0})
    c, _ = env.reset(seed=2, options={"scenario": 0})
    np.testing.assert_array_equal(a["human_positions"], b["human_positions"])
    assert not np.array_equal(a["human_positions"], c["human_positions"])
    true = env.unwrapped.world.state.human_positions
    assert np.abs(c["human_positions"] - true).max() < 0.05 * 6


@pytest.mark.parametrize("model", ["orca", "sfm"])
def test_head_start_is_played_before_the_first_observation(model):
    """The doorway family: 10 steps of humans walking while the robot stands still and visible;
    the first observation is at time 0, the record keeps the head start at negative times and
    the metrics start after it."""
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3, human_model=model))
    for index in range(5):
        obs, info = env.reset(options={"scenario": index})
        scen = env.unwrapped.world.scenario
        assert scen.human_head_start_steps == 10
        assert obs["time"][0] == 0.0 and info["time"] == 0.0
        np.testing.assert_array_equal(obs["robot_position"], scen.robot_start)
        assert not np.array_equal(obs["human_positions"], scen.human_starts)
        for _ in range(3):
            obs, *_ = env.step([0.5, 0.0])
        record = env.record()
        assert record.head_start_steps == 10 and record.n_steps == 13 and record.robot_steps == 3
        np.testing.assert_allclose(record.times[[0, 10, 13]], [-2.5, 0.0, 0.75])
        head = slice(0, 11)
        assert np.all(record.robot_positions[head] == scen.robot_start)
        assert np.all(record.robot_controls[:10] == 0.0)
        np.testing.assert_array_equal(record.human_positions[0], scen.human_starts)
        walking = np.linalg.norm(record.human_velocities[1:11], axis=-1)
        assert walking.max() > 0.1  # the humans walked during the head start
        metrics = crowdnav.sim.episode_metrics(record)
        assert metrics.total_steps == 3 and metrics.frozen_steps == 0  # the wait is no freeze
        assert metrics.path_length == pytest.approx(
            np.sum(np.linalg.norm(np.diff(record.robot_positions[10:], axis=0), axis=1))
        )


def test_time_limit_counts_from_the_end_of_the_head_start():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3, config=SimConfig(time_limit=1.0)))
    env.reset(options={"scenario": 0})
    steps, truncated = 0, False
    while not truncated:
        *_, terminated, truncated, _ = env.step([0.0, 0.0])
        steps += 1
    assert steps == 4 and env.record().robot_steps == 4


def test_headon_family_has_no_head_start():
    env = RecordEpisode(CrowdNavEnv("doorway-headon", humans=3))
    obs, _ = env.reset(options={"scenario": 0})
    np.testing.assert_array_equal(obs["human_positions"], env.unwrapped.world.scenario.human_starts)
    assert env.record().head_start_steps == 0
