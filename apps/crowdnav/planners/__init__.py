"""Planners: SICNav (bilevel MPC with relaxed-ORCA human lower levels) and MPC-CVMM.

    from crowdnav.planners import make_planner
    planner = make_planner("sicnav-p")           # or "sicnav-np", "mpc-cvmm"
    v, w = planner(obs, info)                    # info supplies human goals/speeds for -p
    planner.last.plan, planner.last.predictions  # (T, 2), (N, T, 2); planner.last.branch
"""

from .config import CONFIGURATIONS, PRESETS, PlannerConfig, mpc_cvmm, sicnav_np, sicnav_p
from .sicnav import (
    BRANCHES,
    PlanResult,
    SICNavPlanner,
    brake_command,
    built_structures,
    clear_built_structures,
    make_planner,
)

__all__ = [
    "BRANCHES",
    "CONFIGURATIONS",
    "PRESETS",
    "PlanResult",
    "PlannerConfig",
    "SICNavPlanner",
    "brake_command",
    "built_structures",
    "clear_built_structures",
    "make_planner",
    "mpc_cvmm",
    "sicnav_np",
    "sicnav_p",
]
