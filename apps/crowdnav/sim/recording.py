"""Run episodes with a policy and export their records (the logic behind `crowdnav export`)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from crowdnav.sim.env import CrowdNavEnv
from crowdnav.sim.errors import ConfigError
from crowdnav.sim.record import EpisodeRecord

if TYPE_CHECKING:
    from crowdnav.policies import Policy as BasePolicy

logger = logging.getLogger(__name__)

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]
"""A trivial policy: a function observation -> action (any `crowdnav.policies.Policy` works too)."""


def resolve_policy(policy: object) -> BasePolicy:
    """A `crowdnav.policies.Policy`: a registry name (`crowdnav.policies.POLICY_NAMES`), a
    Policy, a planner ``planner(obs, info)`` or a function ``obs -> action``."""
    from crowdnav.policies import REGISTRY, as_policy, make_policy

    if isinstance(policy, str):
        if policy not in REGISTRY:
            raise ConfigError(f"policy must be one of {sorted(REGISTRY)}, got {policy!r}")
        return make_policy(policy)
    return as_policy(policy)


def run_episode(
    env: CrowdNavEnv, policy: object, scenario: int, seed: int | None = None
) -> EpisodeRecord:
    """Run scenario `scenario` of `env` to its end with `policy` (see `resolve_policy`; reset
    first, given the env's ``info`` as privileged input); return the record."""
    agent = resolve_policy(policy)
    agent.reset()
    obs, info = env.reset(seed=seed, options={"scenario": scenario})
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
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
    policy: object = "go_straight",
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
