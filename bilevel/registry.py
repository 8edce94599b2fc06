"""Named lower-level models: applications register factories (crowdnav registers "orca").

A factory is any callable returning a `ConvexLowerLevel`; `create(name, **kwargs)` calls it.
The library itself registers nothing problem-specific. Applications register either by calling
`register` on import, or by declaring an entry point in the group `bilevel.models` (crowdnav does
both), which `get` loads lazily the first time an unknown name is asked for, so that
`bilevel.registry.create("orca", ...)` works without importing the application first.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .errors import DeclarationError
from .lower_level import ConvexLowerLevel

LowerLevelFactory = Callable[..., ConvexLowerLevel]

_MODELS: dict[str, LowerLevelFactory] = {}


def register(name: str, factory: LowerLevelFactory, *, overwrite: bool = False) -> None:
    """Register `factory` under `name` (re-registering the same factory is a no-op)."""
    if not callable(factory):
        raise DeclarationError(f"factory for lower-level model {name!r} must be callable")
    if name in _MODELS and _MODELS[name] is not factory and not overwrite:
        raise DeclarationError(
            f"lower-level model {name!r} is registered already; pass overwrite=True to replace it"
        )
    _MODELS[name] = factory


ENTRY_POINT_GROUP = "bilevel.models"


def _load_entry_points() -> None:
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in _MODELS:
            _MODELS[ep.name] = ep.load()


def get(name: str) -> LowerLevelFactory:
    if name not in _MODELS:
        _load_entry_points()
    if name not in _MODELS:
        raise DeclarationError(
            f"unknown lower-level model {name!r}; registered: {sorted(_MODELS)} "
            "(applications register theirs on import, e.g. `import crowdnav`)"
        )
    return _MODELS[name]


def create(name: str, **kwargs: Any) -> ConvexLowerLevel:
    """Instantiate a registered model."""
    return get(name)(**kwargs)


def available() -> list[str]:
    """Registered names, including those declared as entry points."""
    _load_entry_points()
    return sorted(_MODELS)
