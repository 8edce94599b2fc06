"""Run one episode and write its record (``crowdnav export`` without ``--store``)."""

from __future__ import annotations

import logging
from pathlib import Path

from crowdnav.sim.env import CrowdNavEnv
from crowdnav.sim.record import EpisodeRecord

from .episode import rollout

logger = logging.getLogger(__name__)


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
    """Run one episode with `policy` and write its `EpisodeRecord` JSON to `path`."""
    env = CrowdNavEnv(
        scenario_family=family, humans=humans, human_model=human_model, split=split,
        scenario_set=scenario_set,
    )  # fmt: skip
    record = rollout(env, policy, scenario, seed=seed)
    record.save(path)
    logger.info("wrote %s (%d steps)", path, record.n_steps)
    return record
