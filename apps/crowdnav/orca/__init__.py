"""ORCA: exact RVO2-equivalent velocities, the paper's relaxed ORCA, symbolic geometry.

- :func:`compute_velocities` — exact ORCA (RVO2 2.0.3) for all agents at once; used by the
  simulated humans and the ORCA robot (:func:`compute_velocities_batch`: many scenes per call).
- :func:`relaxed_velocities` — the relaxed-ORCA QCQP (one shared slack with penalty M),
  returning velocities, slacks and multipliers; used by the planner's predictions and its
  warm start.
- :mod:`crowdnav.orca.symbolic` — the same half-plane maps as CasADi expressions.
- :class:`ORCAParams` (:mod:`crowdnav.orca.params`) — the one set of ORCA parameters (time
  horizons, neighbours, radius padding) that the simulator, the policies and the planner share.
"""

from .exact import (
    OrcaLines,
    compute_velocities,
    compute_velocities_batch,
    compute_velocities_detailed,
    orca_lines,
    solve_lines,
)
from .geometry import RVO_EPSILON, lines_to_halfplanes
from .obstacles import ObstacleSet, build_obstacles
from .params import ORCAParams

__all__ = [
    "ORCAParams",
    "RVO_EPSILON",
    "ObstacleSet",
    "OrcaLines",
    "build_obstacles",
    "compute_velocities",
    "compute_velocities_batch",
    "compute_velocities_detailed",
    "lines_to_halfplanes",
    "orca_lines",
    "solve_lines",
]

from .relaxed import (  # noqa: E402
    DEFAULT_SLACK_PENALTY,
    RelaxedOrcaError,
    RelaxedRows,
    RelaxedSolution,
    kkt_residuals,
    relaxed_velocities,
    solve_relaxed_rows,
)

__all__ += [
    "DEFAULT_SLACK_PENALTY",
    "RelaxedOrcaError",
    "RelaxedRows",
    "RelaxedSolution",
    "kkt_residuals",
    "relaxed_velocities",
    "solve_relaxed_rows",
]

from .lower_level import orca_lower_level, orca_parameters  # noqa: E402
from .lower_level import register as _register  # noqa: E402

_register()  # model "orca" in bilevel.registry

__all__ += ["orca_lower_level", "orca_parameters"]
