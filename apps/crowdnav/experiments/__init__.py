"""Experiments on the simulator: `rollout` (the one episode runner) and what is built on it
(the planner timing benchmark, the benchmark runner, its store, tables and statistics)."""

from __future__ import annotations

from .episode import resolve_policy, rollout
from .export import export_episode

__all__ = ["export_episode", "resolve_policy", "rollout"]
