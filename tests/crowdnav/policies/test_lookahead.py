"""The RL policies' one-step lookahead (numpy only: runs without the [rl] extra)."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from crowdnav.policies.lookahead import (
    ACTIONS,
    N_ACTIONS,
    REWARDS,
    LookaheadModel,
    flat_observation,
    flat_size,
    human_states,
    split_flat,
    step_reward,
)
from crowdnav.sim import CrowdNavEnv
from crowdnav.sim.observation import Observation

from .helpers import observation


def test_the_31_actions_of_the_original():
    assert N_ACTIONS == 31 and ACTIONS.shape == (31, 2)
    assert tuple(ACTIONS[0]) == (0.0, 0.0)
    speeds = sorted(set(np.round(ACTIONS[1:, 0], 6)))
    expected = [(math.exp(k / 3) - 1) / (math.e - 1) for k in (1, 2, 3)]
    assert speeds == pytest.approx(expected) and speeds[-1] == pytest.approx(1.0)
    rotations = np.degrees(sorted(set(np.round(ACTIONS[1:, 1], 12))))
    assert rotations == pytest.approx(np.linspace(-8.75, 8.75, 10, endpoint=False))
    assert 0.0 in np.round(rotations, 9)  # straight ahead is an action


def _step_with(env: CrowdNavEnv, k: int):
    """Step a copy of `env` with action k; (observation, info) after it."""
    other = copy.deepcopy(env)
    speed, rotation = ACTIONS[k]
    obs, _, terminated, truncated, info = other.step((speed, rotation / env.config.dt))
    return Observation.from_dict(obs), terminated, truncated, info


@pytest.mark.parametrize("scenario", [0, 7])
def test_next_robot_states_are_the_simulators(scenario):
    env = CrowdNavEnv("doorway", humans=3, split="val")
    obs, info = env.reset(options={"scenario": scenario})
    for _ in range(6):  # move off the start so that the acceleration limit matters
        obs, *_ = env.step((0.6, 0.3))
    o = Observation.from_dict(obs)
    look = LookaheadModel()(o)
    for k in range(N_ACTIONS):
        after, *_ = _step_with(env, k)
        np.testing.assert_allclose(look.next_robots[k, 0:2], after.robot_position, atol=1e-12)
        np.testing.assert_allclose(look.next_robots[k, 2:4], after.robot_velocity, atol=1e-9)
        assert math.isclose(math.remainder(look.next_robots[k, 8] - after.robot_heading,
                                           2 * math.pi), 0.0, abs_tol=1e-12)


def test_lookahead_rewards_equal_the_training_rewards_without_humans_nearby():
    """No human: the lookahead's r(s, a) is the reward the step really gets, wall contacts
    and goal progress included (the robot has driven up to the door)."""
    env = CrowdNavEnv("doorway", humans=0, split="val")
    obs, _ = env.reset(options={"scenario": 0})
    for _ in range(8):
        obs, *_ = env.step((0.5, 0.0))  # drive up towards the door
    o = Observation.from_dict(obs)
    look = LookaheadModel()(o)
    for k in range(N_ACTIONS):
        after, terminated, truncated, info = _step_with(env, k)
        info = dict(info, dt=env.config.dt)
        assert look.rewards[k] == pytest.approx(
            step_reward(o, after, terminated, truncated, info), abs=1e-9)


def test_humans_step_by_orca_and_keep_a_free_velocity():
    obs = observation(humans=[(4.0, 4.0), (-4.0, -4.0)],
                      human_velocities=[(0.5, 0.0), (0.0, -0.5)])
    look = LookaheadModel()(Observation.from_dict(obs))
    np.testing.assert_allclose(look.next_humans[:, 0:2], [(4.125, 4.0), (-4.0, -4.125)],
                               atol=1e-9)
    # a human walking straight into the robot is deflected by ORCA (not constant velocity)
    obs = observation(humans=[(0.8, 0.0)], human_velocities=[(-1.0, 0.0)])
    look = LookaheadModel()(Observation.from_dict(obs))
    assert not np.allclose(look.next_humans[0, 2:4], (-1.0, 0.0), atol=1e-3)


def test_collision_and_success_rewards():
    # a standing human 0.7 m ahead of a robot at 0.9 m/s: the fast actions within 5.25 deg of
    # it cost exactly the collision penalty more than without the human, slower ones nothing
    with_h = LookaheadModel()(Observation.from_dict(observation(humans=[(0.7, 0.0)],
                                                                command=(0.9, 0.0))))
    without = LookaheadModel()(Observation.from_dict(observation(command=(0.9, 0.0))))
    diff = with_h.rewards - without.rewards
    fast = ACTIONS[:, 0] == ACTIONS[:, 0].max()
    ahead = fast & (np.abs(ACTIONS[:, 1]) < np.radians(5.3))
    assert ahead.sum() == 7
    np.testing.assert_allclose(diff[ahead], REWARDS.collision)
    np.testing.assert_allclose(diff[~fast], 0.0)
    assert set(np.round(diff, 12)) == {0.0, REWARDS.collision}
    # the goal within reach: the success reward
    obs = observation(goal=(0.3, 0.0), command=(0.5, 0.0))
    look = LookaheadModel()(Observation.from_dict(obs))
    assert look.rewards.max() > REWARDS.success


def test_flat_observation_round_trip_and_zero_humans():
    o = Observation.from_dict(observation())
    assert human_states(o).shape == (1, 5)  # the dummy
    assert np.hypot(*(human_states(o)[0, :2] - o.robot_position)) == pytest.approx(6.0)
    look = LookaheadModel()(o)
    flat = flat_observation(look)
    assert flat.shape == (flat_size(1),) and flat.dtype == np.float32
    robot, humans, nr, nh, rw = split_flat(flat[None], 1)
    np.testing.assert_allclose(robot[0], look.robot, rtol=1e-6)
    np.testing.assert_allclose(nr[0], look.next_robots, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(rw[0], look.rewards, rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError, match="expected"):
        split_flat(flat[None], 2)
