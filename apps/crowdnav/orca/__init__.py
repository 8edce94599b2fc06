"""ORCA: exact RVO2-equivalent velocities, the paper's relaxed ORCA, symbolic geometry.

- :func:`compute_velocities` — exact ORCA (RVO2 2.0.3) for all agents at once; used by the
  simulated humans and the ORCA robot (:func:`compute_velocities_batch`: many scenes per call).
- :func:`relaxed_velocities` — the relaxed-ORCA QCQP (one shared slack with penalty M),
  returning velocities, slacks and multipliers; used by the planner's predictions and its
  warm start.
- :mod:`crowdnav.orca.symbolic` — the same half-plane maps as CasADi expressions.
- :class:`ORCAParams` (:mod:`crowdnav.orca.params`) — the one set of ORCA parameters (time
  horizons, neighbours, radius padding) that the simulator, the policies and the planner share.

Submodules load on first use of a name (PEP 562), so that importing the package (e.g. for
`ORCAParams`, as the simulator does) does not pull in numba and CasADi. `lower_level` registers
the "orca" and "orca_rows" models in ``bilevel.registry`` when it loads (the package's entry
points do the same for installed copies).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ORCAParams": "params",
    "OrcaLines": "exact",
    "compute_velocities": "exact",
    "compute_velocities_batch": "exact",
    "compute_velocities_detailed": "exact",
    "orca_lines": "exact",
    "solve_lines": "exact",
    "RVO_EPSILON": "geometry",
    "lines_to_halfplanes": "geometry",
    "ObstacleSet": "obstacles",
    "build_obstacles": "obstacles",
    "DEFAULT_SLACK_PENALTY": "relaxed",
    "RelaxedOrcaError": "relaxed",
    "RelaxedRows": "relaxed",
    "RelaxedSolution": "relaxed",
    "kkt_residuals": "relaxed",
    "relaxed_velocities": "relaxed",
    "solve_relaxed_rows": "relaxed",
    "orca_lower_level": "lower_level",
    "orca_parameters": "lower_level",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
