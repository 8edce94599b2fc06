"""Modules that moved in the re-layout, importable under their old names for one release (with a
DeprecationWarning naming the new home). Installed by ``import crowdnav``.

    import crowdnav.sim.scenario      # warns, and is crowdnav.sim.scenarios.base
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from types import ModuleType

MOVED = {
    "crowdnav.sim.scenario": "crowdnav.sim.scenarios.base",
    "crowdnav.sim.doorway": "crowdnav.sim.scenarios.doorway",
    "crowdnav.sim.policies": "crowdnav.policies.trivial",
}
"""Old module name -> the module that holds its contents now."""


class _MovedLoader(importlib.abc.Loader):
    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> None:
        return None  # a placeholder module; exec_module swaps in the real one

    def exec_module(self, module: ModuleType) -> None:
        """Bind the old name to the new module (whose own spec stays untouched)."""
        warnings.warn(f"{module.__name__} moved to {self.new}; import it from there",
                      DeprecationWarning, stacklevel=2)
        sys.modules[module.__name__] = importlib.import_module(self.new)


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(name, _MovedLoader(MOVED[name]))


def install() -> None:
    """Put the finder first on `sys.meta_path` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())
