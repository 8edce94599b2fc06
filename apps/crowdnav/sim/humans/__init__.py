"""Simulated humans: ORCA and Social-Force crowd models behind one small protocol."""

from __future__ import annotations

from crowdnav.orca.params import ORCAParams
from crowdnav.sim.errors import ConfigError
from crowdnav.sim.humans.base import HumanContext, HumanModel
from crowdnav.sim.humans.goals import DEFAULT_GOAL_TOLERANCE, preferred_velocities
from crowdnav.sim.humans.orca import ORCAHumans
from crowdnav.sim.humans.sfm import SFMHumans, SFMParams

HUMAN_MODELS = ("orca", "sfm")


def make_human_model(name: str, params: ORCAParams | SFMParams | None = None) -> HumanModel:
    """The human model called `name` ("orca" or "sfm")."""
    if name == "orca":
        if params is not None and not isinstance(params, ORCAParams):
            raise ConfigError(f"human_params must be ORCAParams for 'orca', got {params!r}")
        return ORCAHumans(params)
    if name == "sfm":
        if params is not None and not isinstance(params, SFMParams):
            raise ConfigError(f"human_params must be SFMParams for 'sfm', got {params!r}")
        return SFMHumans(params)
    raise ConfigError(f"human_model must be one of {HUMAN_MODELS}, got {name!r}")


__all__ = [
    "DEFAULT_GOAL_TOLERANCE",
    "HUMAN_MODELS",
    "HumanContext",
    "HumanModel",
    "ORCAHumans",
    "ORCAParams",
    "SFMHumans",
    "SFMParams",
    "make_human_model",
    "preferred_velocities",
]
