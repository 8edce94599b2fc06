"""The one episode runner, `rollout`: scenario -> env -> policy -> action -> env -> record."""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym

from crowdnav.policies.base import Policy
from crowdnav.sim.errors import ConfigError
from crowdnav.sim.record import EpisodeRecord
from crowdnav.sim.validation import require_int
from crowdnav.sim.wrappers import RecordEpisode, unwrap_recorder


def resolve_policy(policy: object) -> Policy:
    """A `crowdnav.policies.Policy`: a registry name (`crowdnav.policies.POLICY_NAMES`), a
    Policy, a planner ``planner(obs, info)`` with ``reset()``, or a function ``obs -> action``."""
    from crowdnav.policies import REGISTRY, as_policy, make_policy

    if isinstance(policy, str):
        if policy not in REGISTRY:
            raise ConfigError(f"policy must be one of {sorted(REGISTRY)}, got {policy!r}")
        return make_policy(policy)
    return as_policy(policy)


def rollout(env: gym.Env, policy: object, scenario: int, *, seed: int | None = None,
            max_steps: int | None = None, **meta: Any) -> EpisodeRecord:
    """Run scenario `scenario` of `env` with `policy` (see `resolve_policy`; reset first and
    given the env's ``info`` as privileged input) until the episode ends or `max_steps` robot
    steps; return its `EpisodeRecord`.

    `env` is wrapped in `RecordEpisode` unless its chain has one. Each step records the wall
    time of ``policy.act`` (``decision_times``) and, when the policy has an
    ``annotations()`` method, what it returns (plan, predictions, policy_stats). `meta` is
    merged into the record's meta (with ``policy``: the policy's name).
    """
    max_steps = require_int("max_steps", max_steps, 1, ConfigError, optional=True)
    recorder = unwrap_recorder(env)
    if recorder is None:
        env = recorder = RecordEpisode(env)
    agent = resolve_policy(policy)
    annotations = getattr(agent, "annotations", None)
    agent.reset()
    obs, info = env.reset(seed=seed, options={"scenario": scenario})
    steps = 0
    done = False
    while not done:
        t0 = time.perf_counter()
        action = agent.act(obs, info)
        elapsed = time.perf_counter() - t0
        notes = dict(annotations()) if callable(annotations) else {}
        recorder.annotate(decision_time=elapsed, **notes)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        done = terminated or truncated or (max_steps is not None and steps >= max_steps)
    name = getattr(agent, "name", None) or (policy if isinstance(policy, str) else None)
    return recorder.record(**({"policy": name} if name else {}), **meta)
