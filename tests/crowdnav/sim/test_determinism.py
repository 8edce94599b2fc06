"""The same scenario (and seed) gives the same episode, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.experiments import rollout as run_episode
from crowdnav.sim import CrowdNavEnv, SimConfig


def _random_policy(seed):
    rng = np.random.Generator(np.random.PCG64(seed))
    return lambda obs: np.array([2.0 * rng.random() - 1.0, 2.0 * rng.random() - 1.0])


@pytest.mark.parametrize("model", ["orca", "sfm"])
@pytest.mark.parametrize("family,n", [("doorway", 5), ("circle_crossing", 5)])
def test_same_scenario_same_episode(model, family, n):
    cfg = SimConfig(time_limit=10.0)
    records = [
        run_episode(CrowdNavEnv(family, humans=n, human_model=model, config=cfg),
                    _random_policy(3), scenario=7, seed=11)  # fmt: skip
        for _ in range(2)
    ]
    assert records[0].n_steps > 0
    assert records[0].equals(records[1])


def test_reset_in_the_same_env_replays_exactly():
    env = CrowdNavEnv("doorway", humans=3, human_model="orca", config=SimConfig(time_limit=8.0))
    first = run_episode(env, _random_policy(5), scenario=2)
    run_episode(env, _random_policy(6), scenario=3)  # something else in between
    assert run_episode(env, _random_policy(5), scenario=2).equals(first)


def test_different_scenarios_differ():
    env = CrowdNavEnv("doorway", humans=3, config=SimConfig(time_limit=5.0))
    a = run_episode(env, "go_straight", scenario=0)
    b = run_episode(env, "go_straight", scenario=1)
    assert not np.array_equal(a.human_positions[-1], b.human_positions[-1])


def test_noise_seed_changes_observations_not_the_world():
    cfg = SimConfig(time_limit=5.0, observation_noise_std=0.1)
    env = CrowdNavEnv("doorway", humans=3, config=cfg)
    a = run_episode(env, "stand_still", scenario=0, seed=1)
    b = run_episode(env, "stand_still", scenario=0, seed=2)
    assert a.equals(b)  # the record holds true states; noise is observation-only
