"""The re-layout changed no behaviour: `rollout` reproduces, bit for bit, the records (and
metrics) of 20 doorway test episodes per policy and human model recorded before it (N = 3).
SICNav-p's records were made with the then default solve, the real-time mode (`RECORDED`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from crowdnav.experiments import rollout
from crowdnav.sim import CrowdNavEnv, episode_metrics

REFERENCE = json.loads((Path(__file__).parent / "data" / "relayout_digests.json").read_text())
EPISODES = REFERENCE["episodes"]
RECORDED = {"solve_mode": "realtime"}  # the planner configuration of the records


def _digest(record) -> str:
    data = record.to_dict()
    for key in ("meta", "decision_times", "policy_stats"):  # absent from the old records
        data.pop(key, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _check(policy: str, sim: str, scenarios=range(20)) -> None:
    env = CrowdNavEnv("doorway", humans=3, human_model=sim, split="test")
    if policy == "sicnav-p":
        from crowdnav.planners import clear_built_structures
        from crowdnav.policies import make_policy

        # the records were made in a fresh process: a structure reused from earlier tests can
        # change the real-time mode's answers (an open defect, docs/design-notes.md)
        clear_built_structures()
        agent = make_policy("sicnav-p", **RECORDED)
    else:
        agent = policy
    for s in scenarios:
        record = rollout(env, agent, s)
        ref = EPISODES[f"{policy}/{sim}/{s}"]
        assert episode_metrics(record).as_dict() == ref["metrics"], (policy, sim, s)
        assert _digest(record) == ref["digest"], (policy, sim, s)


@pytest.mark.parametrize("sim", ["orca", "sfm"])
@pytest.mark.parametrize("policy", ["go_straight", "go_to_goal_and_stop", "stand_still"])
def test_trivial_policies_reproduce_the_recorded_episodes(policy, sim):
    _check(policy, sim)


@pytest.mark.parametrize("sim", ["orca", "sfm"])
def test_sicnav_p_reproduces_the_first_recorded_episodes(sim):
    _check("sicnav-p", sim, range(2))


@pytest.mark.slow
@pytest.mark.parametrize("sim", ["orca", "sfm"])
def test_sicnav_p_reproduces_all_twenty_recorded_episodes(sim):
    _check("sicnav-p", sim)
