"""Run episodes with a policy and export their records (the logic behind `crowdnav export`)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import numpy as np

from crowdnav.sim.env import CrowdNavEnv
from crowdnav.sim.errors import ConfigError
from crowdnav.sim.policies import POLICIES
from crowdnav.sim.record import EpisodeRecord

logger = logging.getLogger(__name__)

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]


def resolve_policy(policy: Policy | str) -> Policy:
    """A policy callable, or one of the trivial policies by name."""
    if isinstance(policy, str):
        if policy not in POLICIES:
            raise ConfigError(f"policy must be one of {sorted(POLICIES)}, got {policy!r}")
        return POLICIES[policy]
    return policy


def run_episode(
    env: CrowdNavEnv, policy: Policy | str, scenario: int, seed: int | None = None
) -> EpisodeRecord:
    """Run scenario `scenario` of `env` to its end with `policy`; return the record."""
    act = resolve_policy(policy)
    obs, _ = env.reset(seed=seed, options={"scenario": scenario})
    done = False
    while not done:
        obs, _, terminated, truncated, _ = env.step(act(obs))
        done = terminated or truncated
    return env.episode_record()


def export_episode(
    path: str | Path,
    *,
    family: str = "doorway",
    humans: int | None = None,
    human_model: str = "orca",
    split: str = "test",
    scenario: int = 0,
    policy: Policy | str = "go_straight",
    seed: int | None = None,
    scenario_set: str | None = None,
) -> EpisodeRecord:
    """Run one episode and write its `EpisodeRecord` JSON to `path` (`crowdnav export`)."""
    env = CrowdNavEnv(
        scenario_family=family, humans=humans, human_model=human_model, split=split,
        scenario_set=scenario_set,
    )  # fmt: skip
    record = run_episode(env, policy, scenario, seed)
    record.save(path)
    logger.info("wrote %s (%d steps)", path, record.n_steps)
    return record
