"""Exceptions raised by the simulator for invalid configuration, scenarios and actions."""

from __future__ import annotations


class SimulatorError(ValueError):
    """Base class: every invalid input to the simulator raises a subclass of this."""


class ConfigError(SimulatorError):
    """A configuration field has an invalid value (the message names field and value)."""


class ScenarioError(SimulatorError):
    """A scenario is physically impossible or malformed (start in a wall, overlap, ...)."""


class ActionError(SimulatorError):
    """An action is malformed (wrong shape, NaN or infinite)."""
