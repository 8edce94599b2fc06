"""Robot policies behind one protocol (`Policy`: ``reset()``, ``act(obs, privileged) -> (v, w)``)
and the registry of their names, used by the CLI and the benchmark runners.

    from crowdnav.policies import make_policy
    policy = make_policy("dwa")                  # or "orca", "sicnav-p", "go_straight", ...
    policy.reset()
    v, w = policy.act(obs, privileged=info)

Names: the planners ("sicnav-p", "sicnav-np", "mpc-cvmm", via `crowdnav.planners.make_planner`;
keyword arguments are planner config changes), the baselines "orca" (`ORCARobotPolicy`,
holonomic in the paper), "dwa" (`DWAPolicy`), the reinforcement-learning baselines "sarl"
and "rgl" (`crowdnav.policies.sarl`, `crowdnav.policies.rgl`: shipped trained weights; they need
the ``[rl]`` extra, imported only when asked for), and the trivial policies of
`crowdnav.policies.trivial`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from crowdnav.sim.errors import ConfigError

from .base import FunctionPolicy, PlannerPolicy, Policy, PolicyError, as_policy
from .dwa import DWADecision, DWAParams, DWAPolicy
from .orca_robot import ORCARobotPolicy
from .trivial import POLICIES as _TRIVIAL

PLANNERS = ("sicnav-p", "sicnav-np", "mpc-cvmm")
"""Registry names of the MPC planners (also `crowdnav.planners.PRESETS`' keys)."""
BASELINES = ("orca", "dwa", "sarl", "rgl")
RL_POLICIES = ("sarl", "rgl")
TRIVIAL = tuple(_TRIVIAL)


def _planner_factory(name: str) -> Callable[..., Policy]:
    def make(**changes: Any) -> Policy:
        from crowdnav.planners import make_planner  # CasADi: imported only when needed

        return make_planner(name, **changes)  # a Policy itself (act, reset, annotations)

    make.__name__ = f"make_{name.replace('-', '_')}"
    return make


def _rl_factory(name: str) -> Callable[..., Policy]:
    def make(**options: Any) -> Policy:
        try:  # torch and stable-baselines3: the optional [rl] extra
            import stable_baselines3  # noqa: F401
            import torch  # noqa: F401
        except ImportError as exc:
            raise ConfigError(
                f"policy {name!r} needs PyTorch and stable-baselines3 ({exc.name} is missing): "
                'install the extra with pip install -e ".[rl]"'
            ) from None
        if name == "sarl":
            from .sarl import SARLPolicy as cls
        else:
            from .rgl import RGLPolicy as cls
        return cls(**options)

    make.__name__ = f"make_{name}"
    return make


def _trivial_factory(name: str) -> Callable[..., Policy]:
    def make(**changes: Any) -> Policy:
        if changes:
            raise ConfigError(f"policy {name!r} takes no options, got {sorted(changes)}")
        return FunctionPolicy(_TRIVIAL[name], name)

    return make


REGISTRY: dict[str, Callable[..., Policy]] = {
    **{name: _planner_factory(name) for name in PLANNERS},
    "orca": ORCARobotPolicy,
    "dwa": DWAPolicy,
    **{name: _rl_factory(name) for name in RL_POLICIES},
    **{name: _trivial_factory(name) for name in TRIVIAL},
}
"""Policy name -> factory(**options) -> `Policy`."""
POLICY_NAMES = tuple(REGISTRY)


def make_policy(name: str, **options: Any) -> Policy:
    """The policy registered as `name`, built with `options`; ConfigError for an unknown name."""
    if name not in REGISTRY:
        raise ConfigError(f"policy must be one of {sorted(REGISTRY)}, got {name!r}")
    return REGISTRY[name](**options)


__all__ = [
    "BASELINES",
    "DWADecision",
    "DWAParams",
    "DWAPolicy",
    "FunctionPolicy",
    "ORCARobotPolicy",
    "PLANNERS",
    "POLICY_NAMES",
    "PlannerPolicy",
    "Policy",
    "PolicyError",
    "REGISTRY",
    "RL_POLICIES",
    "TRIVIAL",
    "as_policy",
    "make_policy",
]
