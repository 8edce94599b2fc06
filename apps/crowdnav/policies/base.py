"""The one `Policy` protocol every robot controller follows, and adapters onto it.

A policy maps an observation (the env's dict, see `crowdnav.sim.observation`) to a unicycle
command (v, w)::

    policy.reset()                                   # before each episode
    v, w = policy.act(obs, privileged=info)          # info: the env's privileged dict

``privileged`` is the env's ``info`` (human goals and preferred speeds); policies that do not
need it ignore it, SICNav-p reads it. The simulator clips every command to the robot's limits
and reports clipping in ``info["action"]``, alike for all policies.

Adapters, so existing controllers need no rewrite:

- `PlannerPolicy` wraps a planner called as ``planner(obs, info)`` with ``reset()``; its
  ``last`` is the planner's last result. (The SICNav planners follow the protocol themselves.)

A policy may also have ``annotations() -> dict``: what it wants recorded with the step it just
chose (any of ``plan`` (H, 2), ``predictions`` (N, H, 2), ``policy_stats`` a flat dict of
JSON numbers, strings and booleans); `crowdnav.experiments.rollout` stores them in the record.
- `FunctionPolicy` wraps a stateless function ``obs -> action`` (the trivial policies).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from crowdnav.sim.errors import SimulatorError
from crowdnav.sim.observation import Observation

Obs = Mapping[str, np.ndarray]


class PolicyError(SimulatorError):
    """A policy was given bad input (a non-finite observation) or produced a bad command."""


@runtime_checkable
class Policy(Protocol):
    """Observation -> unicycle command (v, w); `reset` before each episode."""

    def reset(self) -> None: ...

    def act(self, obs: Obs, privileged: Mapping[str, Any] | None = None) -> tuple[float, float]:
        ...


def command(action: object, who: str) -> tuple[float, float]:
    """`action` as two finite floats; raises PolicyError naming `who` and the value otherwise
    (a policy never hands NaN to the simulator)."""
    values = np.asarray(action, dtype=np.float64).reshape(-1)
    if values.shape != (2,) or not np.all(np.isfinite(values)):
        raise PolicyError(f"{who} produced an invalid command {action!r}; expected finite (v, w)")
    return float(values[0]), float(values[1])


def observe(obs: Obs) -> Observation:
    """The typed observation; raises PolicyError naming the first non-finite field."""
    if isinstance(obs, Observation):
        o = obs
    else:
        try:
            o = Observation.from_dict(obs)
        except KeyError as exc:
            raise PolicyError(str(exc.args[0])) from None
    for name in ("robot_position", "robot_heading", "robot_velocity", "robot_command",
                 "robot_goal", "robot_radius", "human_positions", "human_velocities",
                 "human_radii", "obstacles"):
        value = getattr(o, name)
        if not np.all(np.isfinite(value)):
            raise PolicyError(f"observation {name} must be finite, got {value!r}")
    if not (o.robot_radius > 0.0 and np.all(o.human_radii >= 0.0)):
        raise PolicyError(f"observation radii must be positive, got robot {o.robot_radius!r}, "
                          f"humans {o.human_radii!r}")
    return o


class PlannerPolicy:
    """A planner called as ``planner(obs, info) -> (v, w)`` with ``reset()``, as a `Policy`."""

    def __init__(self, planner: Any, name: str | None = None) -> None:
        if not callable(planner) or not callable(getattr(planner, "reset", None)):
            raise TypeError(f"planner must be callable with a reset() method, got {planner!r}")
        self.planner = planner
        self.name = name or type(planner).__name__

    def reset(self) -> None:
        self.planner.reset()

    def act(self, obs: Obs, privileged: Mapping[str, Any] | None = None) -> tuple[float, float]:
        return command(self.planner(obs, privileged), self.name)

    @property
    def last(self) -> Any:
        """The planner's last result (`PlanResult` for the SICNav planners)."""
        return getattr(self.planner, "last", None)

    def annotations(self) -> dict[str, Any]:
        """The planner's own annotations when it has them (the SICNav planners do)."""
        inner = getattr(self.planner, "annotations", None)
        return dict(inner()) if callable(inner) else {}


class FunctionPolicy:
    """A stateless function ``obs -> action`` as a `Policy` (privileged input is ignored)."""

    def __init__(self, fn: Callable[[Obs], Any], name: str | None = None) -> None:
        if not callable(fn):
            raise TypeError(f"fn must be callable, got {fn!r}")
        self.fn = fn
        self.name = name or getattr(fn, "__name__", "function")

    def reset(self) -> None:
        """Nothing to reset."""

    def act(self, obs: Obs, privileged: Mapping[str, Any] | None = None) -> tuple[float, float]:
        return command(self.fn(obs), self.name)


def as_policy(obj: Any, name: str | None = None) -> Policy:
    """`obj` as a `Policy`: a Policy as is, a planner via `PlannerPolicy`, a function
    ``obs -> action`` via `FunctionPolicy`."""
    if callable(getattr(obj, "act", None)) and callable(getattr(obj, "reset", None)):
        return obj
    if callable(obj) and callable(getattr(obj, "reset", None)):
        return PlannerPolicy(obj, name)
    if callable(obj):
        return FunctionPolicy(obj, name)
    raise TypeError(f"not a policy, planner or function: {obj!r}")

