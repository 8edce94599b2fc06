"""`RecordEpisode`: the gymnasium wrapper that records a `CrowdNavEnv` episode (one concern; the
env itself stays a pure MDP).

The wrapper records the true states (not the possibly noisy observations), the applied
controls, and what the caller attaches to a step with `annotate` before stepping::

    >>> from crowdnav.sim import CrowdNavEnv, RecordEpisode
    >>> env = RecordEpisode(CrowdNavEnv("doorway", humans=3))
    >>> obs, info = env.reset(options={"scenario": 0})
    >>> env.annotate(decision_time=0.01)
    >>> obs, reward, terminated, truncated, info = env.step((0.5, 0.0))
    >>> record = env.record()
    >>> record.robot_steps, record.decision_times[-1]
    (1, 0.01)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from crowdnav.sim.errors import SimulatorError
from crowdnav.sim.record import EpisodeRecord, RecordBuilder

ANNOTATIONS = ("plan", "predictions", "decision_time", "policy_stats")
"""What `RecordEpisode.annotate` accepts (see `crowdnav.sim.record` for their shapes)."""


class RecordEpisode(gym.Wrapper):
    """Records every episode of the wrapped `CrowdNavEnv` into an `EpisodeRecord`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._builder: RecordBuilder | None = None
        self._pending: dict[str, Any] = {}

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        env = self.env.unwrapped
        world = env.world
        sc, cfg = world.scenario, world.config
        self._builder = RecordBuilder(
            dt=cfg.dt, robot_radius=cfg.robot_radius, robot_goal=sc.robot_goal,
            human_radii=sc.human_radii, obstacles=sc.obstacles, meta=env.episode_meta(),
        )  # fmt: skip
        head_start = env.head_start_steps()
        for step in head_start:
            if step.control is not None:
                self._builder.add_step(step.control)
            self._add_state(step.state)
        if not head_start:
            self._add_state(world.state)
        self._builder.start_clock()
        self._pending = {}
        return obs, info

    def annotate(self, **annotations: Any) -> None:
        """Attach `ANNOTATIONS` (plan (H, 2), predictions (N, H, 2), decision_time in s,
        policy_stats a flat dict) to the next step's record."""
        unknown = set(annotations) - set(ANNOTATIONS)
        if unknown:
            raise SimulatorError(f"unknown annotations {sorted(unknown)}; expected {ANNOTATIONS}")
        self._pending = annotations

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._builder is None:
            raise SimulatorError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._builder.add_step(info["action"]["applied"], **self._pending)
        self._add_state(self.env.unwrapped.world.state)
        self._pending = {}
        return obs, reward, terminated, truncated, info

    def record(self, **meta: Any) -> EpisodeRecord:
        """The current episode so far (extra `meta` merged into the record's meta)."""
        if self._builder is None:
            raise SimulatorError("call reset() before record()")
        world = self.env.unwrapped.world
        return self._builder.build(terminated=bool(world.robot_at_goal()),
                                   steps=int(world.state.step), **meta)

    def _add_state(self, s: Any) -> None:
        assert self._builder is not None
        self._builder.add_state(s.robot_pose[:2], s.robot_pose[2], s.robot_velocity,
                                s.human_positions, s.human_velocities)


def unwrap_recorder(env: gym.Env) -> RecordEpisode | None:
    """The `RecordEpisode` in `env`'s wrapper chain, or None."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, RecordEpisode):
            return env
        env = env.env
    return None


__all__ = ["ANNOTATIONS", "RecordEpisode", "unwrap_recorder"]

