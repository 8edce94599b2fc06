"""`rollout` (the one episode runner) and the `RecordEpisode` wrapper."""

from __future__ import annotations

import doctest

import crowdnav.sim
import crowdnav.sim.wrappers
import numpy as np
import pytest
from crowdnav.experiments import rollout
from crowdnav.sim import CrowdNavEnv, RecordEpisode, SimConfig
from crowdnav.sim.errors import ConfigError, SimulatorError


def test_wrapper_doctest_runs():
    failures, tried = doctest.testmod(crowdnav.sim.wrappers)
    assert tried > 0 and failures == 0


def test_rollout_times_every_decision_and_names_the_policy():
    env = CrowdNavEnv("doorway", humans=3, config=SimConfig(time_limit=5.0))
    record = rollout(env, "go_straight", 2, max_steps=6)
    k = record.head_start_steps
    assert record.robot_steps == 6
    assert record.decision_times[:k] == [None] * k  # the head start has no decisions
    assert all(t is not None and t >= 0.0 for t in record.decision_times[k:])
    assert record.meta["policy"] == "go_straight" and record.meta["scenario_index"] == 2
    assert record.policy_stats is None  # go_straight reports nothing


def test_rollout_stores_what_the_policy_annotates():
    class Annotating:
        name = "annotating"

        def reset(self):
            self.calls = 0

        def act(self, obs, privileged=None):
            self.calls += 1
            return 0.3, 0.0

        def annotations(self):
            return {"plan": np.full((4, 2), float(self.calls)), "policy_stats": {"n": self.calls}}

    record = rollout(CrowdNavEnv("doorway", humans=3), Annotating(), 0, max_steps=3)
    k = record.head_start_steps
    assert [s["n"] for s in record.policy_stats[k:]] == [1, 2, 3]
    assert record.plans[k + 2][0, 0] == 3.0 and record.plans[k - 1] is None
    assert record.meta["policy"] == "annotating"


def test_the_recording_wrapper_is_reused_not_stacked():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    a = rollout(env, "stand_still", 1, max_steps=2)
    assert env.record(policy="stand_still").equals(a)  # the same recorder, same episode


def test_env_without_the_wrapper_says_how_to_record():
    env = CrowdNavEnv("doorway", humans=3)
    env.reset(options={"scenario": 0})
    with pytest.raises(SimulatorError, match="RecordEpisode"):
        env.episode_record()
    with pytest.raises(SimulatorError, match="RecordEpisode"):
        env.annotate(plan=None)


def test_bad_annotations_and_steps_are_refused():
    env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    with pytest.raises(SimulatorError, match="reset"):
        env.record()
    env.reset(options={"scenario": 0})
    with pytest.raises(SimulatorError, match="unknown annotations.*'colour'"):
        env.annotate(colour="red")
    with pytest.raises(ConfigError, match="max_steps must be None or an integer >= 1, got 0"):
        rollout(env, "go_straight", 0, max_steps=0)
    with pytest.raises(ConfigError, match="policy must be one of .* got 'teleport'"):
        rollout(env, "teleport", 0)


def test_moved_names_still_work_with_a_deprecation_warning():
    env = CrowdNavEnv("doorway", humans=3, config=SimConfig(time_limit=2.0))
    with pytest.warns(DeprecationWarning, match="crowdnav.experiments.rollout"):
        run_episode = crowdnav.sim.run_episode
    assert run_episode(env, "go_straight", 0).equals(rollout(env, "go_straight", 0))
    with pytest.warns(DeprecationWarning, match="crowdnav.experiments.export_episode"):
        assert callable(crowdnav.sim.export_episode)


def test_moved_modules_import_under_their_old_names_with_a_warning():
    import importlib
    import importlib.util
    import sys

    import crowdnav.policies.trivial
    import crowdnav.sim.scenarios.base

    for old, new in (("crowdnav.sim.scenario", crowdnav.sim.scenarios.base),
                     ("crowdnav.sim.policies", crowdnav.policies.trivial)):
        sys.modules.pop(old, None)
        with pytest.warns(DeprecationWarning, match=f"{old} moved to {new.__name__}"):
            module = importlib.import_module(old)
        assert module is new
    sys.modules.pop("crowdnav.sim.doorway", None)
    with pytest.warns(DeprecationWarning, match="crowdnav.sim.doorway moved"):
        from crowdnav.sim.doorway import HUMAN_RADIUS  # a name from the old module
    assert HUMAN_RADIUS == 0.3
    assert crowdnav.sim.scenarios.base.__name__ == "crowdnav.sim.scenarios.base"  # untouched
    assert crowdnav.sim.scenarios.base.__spec__.name == "crowdnav.sim.scenarios.base"
    assert importlib.util.find_spec("crowdnav.sim.scenarios.base").name == \
        "crowdnav.sim.scenarios.base"


def test_policies_see_no_simulator_state_in_info():
    """The privileged info a policy gets holds plain facts, never simulator objects."""
    seen = []

    class Peeking:
        name = "peeking"

        def reset(self):
            pass

        def act(self, obs, privileged=None):
            seen.append(dict(privileged))
            return 0.0, 0.0

    rollout(CrowdNavEnv("doorway", humans=3), Peeking(), 0, max_steps=2)
    for info in seen:
        assert "head_start" not in info
        for value in info.values():
            assert isinstance(value, int | float | bool | str | dict | list | np.ndarray), value


def test_policy_stats_are_plain_json_values():
    from crowdnav.sim.record import RecordError

    class Stats:
        name = "stats"

        def __init__(self, value):
            self.value = value

        def reset(self):
            pass

        def act(self, obs, privileged=None):
            return 0.0, 0.0

        def annotations(self):
            return {"policy_stats": {"iterations": self.value}}

    env = CrowdNavEnv("doorway", humans=3)
    record = rollout(env, Stats(np.int64(3)), 0, max_steps=1)
    assert record.policy_stats[-1] == {"iterations": 3}
    assert type(record.policy_stats[-1]["iterations"]) is int  # JSON-ready
    record.to_json()
    with pytest.raises(RecordError, match=r"policy_stats\[10\]\['iterations'\] .* got nan"):
        rollout(env, Stats(float("nan")), 0, max_steps=1)
