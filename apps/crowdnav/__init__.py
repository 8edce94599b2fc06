"""crowdnav: SICNav crowd navigation (planner, simulator, baselines, experiments)."""

from crowdnav.moved import install as _install_moved_modules

_install_moved_modules()  # old module names of the re-layout, for one release
