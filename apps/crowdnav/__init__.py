"""crowdnav: SICNav crowd navigation (planner, simulator, baselines, experiments)."""
