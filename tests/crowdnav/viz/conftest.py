"""Records for the replay tests: the shipped example, and the same with plans and predictions."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.sim.record import EpisodeRecord

from tests.conftest import REPO_ROOT

EXAMPLE = REPO_ROOT / "docs" / "example_episode_record.json"
HORIZON = 4


def annotated(record: EpisodeRecord) -> EpisodeRecord:
    """`record` with a plan and predictions at every robot step (none in the head start): the
    next HORIZON recorded positions, shifted by known offsets so that they differ from the
    positions themselves; decision time (k + 1) ms and policy stats {branch, iterations: k}."""
    t = record.robot_positions.shape[0]
    plans, preds = [], []
    for k in range(t - 1):
        if k < record.head_start_steps:
            plans.append(None)
            preds.append(None)
            continue
        ahead = np.minimum(np.arange(k + 1, k + 1 + HORIZON), t - 1)
        plans.append(record.robot_positions[ahead] + [0.05, 0.0])
        preds.append(record.human_positions[ahead].transpose(1, 0, 2) + [0.0, 0.05])
    data = record.to_dict()
    data["plans"] = [None if p is None else p.tolist() for p in plans]
    data["predictions"] = [None if p is None else p.tolist() for p in preds]
    data["decision_times"] = [None if p is None else 0.001 * (k + 1) for k, p in enumerate(plans)]
    data["policy_stats"] = [None if p is None else {"branch": "solver", "iterations": k}
                            for k, p in enumerate(plans)]
    return EpisodeRecord.from_dict(data)


@pytest.fixture(scope="session")
def example_record() -> EpisodeRecord:
    return EpisodeRecord.load(EXAMPLE)


@pytest.fixture(scope="session")
def annotated_record(example_record) -> EpisodeRecord:
    return annotated(example_record)
