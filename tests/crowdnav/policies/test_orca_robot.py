"""The ORCA robot: its velocity is `crowdnav.orca`'s (and RVO2's) answer for the same state."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.orca import ORCAParams, compute_velocities
from crowdnav.policies import ORCARobotPolicy, PolicyError
from crowdnav.robot import UnicycleLimits, holonomic_to_unicycle
from crowdnav.sim import CrowdNavEnv, SimConfig

from ..sim.rvo_adapter import rvo2_velocities
from .helpers import doorway_actions


def _orca_inputs(obs: dict, params: ORCAParams, v_max: float):
    """The robot as ORCA agent 0 among the observed humans, built here from the observation
    (robot preferred velocity: towards the goal at v_max, shorter when the goal is nearer)."""
    offset = obs["robot_goal"] - obs["robot_position"]
    d = np.linalg.norm(offset)
    pref = np.zeros((1 + len(obs["human_radii"]), 2))
    pref[0] = offset if d <= v_max else offset / d * v_max
    return dict(
        positions=np.vstack([obs["robot_position"], obs["human_positions"]]),
        velocities=np.vstack([obs["robot_velocity"], obs["human_velocities"]]),
        pref_velocities=pref,
        radii=np.concatenate([obs["robot_radius"], obs["human_radii"]]) + params.radius_padding,
        max_speeds=np.full(len(pref), v_max),
        obstacles=[np.array(s) for s in obs["obstacles"]],
        time_horizon=params.time_horizon, time_horizon_obst=params.time_horizon_obst, dt=0.25,
        neighbor_dist=params.neighbor_dist, max_neighbors=params.max_neighbors,
    )


@pytest.mark.parametrize("scenario", [0, 3, 11])
@pytest.mark.parametrize("humans", [3, 5])
def test_velocity_equals_orca_and_rvo2_answers(scenario, humans):
    policy = ORCARobotPolicy()
    params, limits = policy.params, policy.limits
    assert params == SimConfig().orca  # the humans' parameters
    actions, observations = doorway_actions(policy, scenario, humans, steps=30)
    for action, obs in zip(actions, observations, strict=True):
        inputs = _orca_inputs(obs, params, limits.v_max)
        expected = compute_velocities(**inputs)[0]
        got = policy.holonomic_velocity(obs)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got, rvo2_velocities(**inputs)[0], rtol=0, atol=1e-5)
        mapped = holonomic_to_unicycle(expected, float(obs["robot_heading"][0]),
                                       float(obs["robot_command"][0]), limits, 0.25)
        np.testing.assert_allclose(action, mapped, rtol=0, atol=1e-12)


def test_reaches_the_goal_in_an_empty_doorway():
    env = CrowdNavEnv("doorway", humans=0, split="test")
    policy = ORCARobotPolicy()
    obs, info = env.reset(options={"scenario": 0})
    for _ in range(env.config.max_steps):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        if terminated or truncated:
            break
    assert terminated and info["success"]


def test_holonomic_output_drives_a_holonomic_robot():
    env = CrowdNavEnv("doorway", humans=3, config=SimConfig(robot="holonomic"))
    policy = ORCARobotPolicy(output="holonomic")
    obs, info = env.reset(options={"scenario": 0})
    action = policy.act(obs, info)
    np.testing.assert_array_equal(action, policy.holonomic_velocity(obs))
    _, _, _, _, info = env.step(action)
    assert not info["action_clipped"]  # ORCA's speed limit is the robot's


def test_bad_configuration_is_named():
    with pytest.raises(ValueError, match="output"):
        ORCARobotPolicy(output="diffdrive")
    with pytest.raises(PolicyError, match="dt"):
        ORCARobotPolicy(dt=0.0)
    with pytest.raises(PolicyError, match="limits"):
        ORCARobotPolicy(limits=UnicycleLimits)
