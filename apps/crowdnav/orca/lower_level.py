"""Relaxed ORCA as a `bilevel` lower level (registered as model "orca").

One agent's relaxed-ORCA problem, declared through the library's public API: variables
``y = (v_x, v_y, xi)``, parameters the agent's and its neighbours' state, rows from the
symbolic geometry. The library derives the KKT system; nothing here writes it by hand.

Parameter layout (see :func:`orca_parameters`)::

    p = [p_self (2), v_self (2), v_pref (2), p_nb (2k), v_nb (2k), segments (4s)]
        (+ [v_max (1)] at the end with ``max_speed_parameter=True``)

Inequalities ``g <= 0``, in this order: ``k`` agent rows ``rho_j - n_j^T v - xi``, ``s``
segment rows ``rho - n^T v`` (vacuous ``-1`` where RVO2 adds no line), the speed row
``||v||^2 - v_max^2`` and the slack row ``-xi``. Neighbours are taken as given (no
neighbour selection), so pass exactly the neighbours the numeric ORCA would use.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import casadi as ca
import numpy as np

from . import symbolic
from .params import ORCA_TIME_HORIZON, ORCA_TIME_HORIZON_OBST
from .relaxed import DEFAULT_SLACK_PENALTY
from .validation import non_negative_int


def orca_lower_level(
    n_neighbours: int,
    n_segments: int = 0,
    *,
    time_horizon: float = ORCA_TIME_HORIZON,
    time_horizon_obst: float = ORCA_TIME_HORIZON_OBST,
    dt: float = 0.25,
    radius: float = 0.3,
    neighbour_radii: float | Sequence[float] = 0.3,
    max_speed: float = 1.0,
    slack_penalty: float = DEFAULT_SLACK_PENALTY,
    name: str = "orca",
    max_speed_parameter: bool = False,
):
    """The relaxed-ORCA lower level of one agent with ``n_neighbours`` agents and
    ``n_segments`` segment obstacles (a ``bilevel.ConvexLowerLevel``).

    With ``max_speed_parameter=True`` the agent's maximum speed is the last parameter instead of
    the constant ``max_speed`` (which then only bounds the obstacle rows' look-ahead), so one
    built problem serves humans of any speed; the speed row stays convex in y. The time
    horizons default to `crowdnav.orca.params.ORCAParams`'.
    """
    import bilevel as bl

    k = non_negative_int("n_neighbours", n_neighbours)
    s = non_negative_int("n_segments", n_segments)
    radii = np.broadcast_to(np.asarray(neighbour_radii, dtype=float), (k,))
    for label, value in (("time_horizon", time_horizon), ("time_horizon_obst", time_horizon_obst),
                         ("dt", dt), ("max_speed", max_speed), ("slack_penalty", slack_penalty)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{label} must be a finite positive number, got {value!r}")
    if radius < 0 or np.any(radii < 0):
        raise ValueError(f"radii must be non-negative, got radius={radius}, "
                         f"neighbour_radii={radii.tolist()}")
    y = ca.SX.sym(f"{name}_y", 3)
    p = ca.SX.sym(f"{name}_p", 6 + 4 * k + 4 * s + int(bool(max_speed_parameter)))
    v, xi = y[0:2], y[2]
    p_self, v_self, v_pref = p[0:2], p[2:4], p[4:6]
    rows: list[ca.SX] = []
    names: list[str] = []
    for j in range(k):
        n, rho = symbolic.agent_halfplane(p_self, v_self, p[6 + 2 * j: 8 + 2 * j],
                                          p[6 + 2 * k + 2 * j: 8 + 2 * k + 2 * j],
                                          radius + float(radii[j]), time_horizon, dt)
        rows.append(rho - ca.dot(n, v) - xi)
        names.append(f"agent_{j}")
    base = 6 + 4 * k
    for i in range(s):
        seg = p[base + 4 * i: base + 4 * i + 4]
        n, rho, _valid = symbolic.segment_halfplane(p_self, v_self, radius, time_horizon_obst,
                                                    seg[0:2], seg[2:4], max_speed)
        rows.append(rho - ca.dot(n, v))
        names.append(f"segment_{i}")
    v_max = p[-1] if max_speed_parameter else max_speed
    rows += [ca.sumsqr(v) - v_max**2, -xi]
    names += ["speed", "slack"]
    return bl.ConvexLowerLevel(
        variables=y,
        parameters=p,
        objective=ca.sumsqr(v - v_pref) + slack_penalty * xi**2,
        inequalities=rows,
        name=name,
        inequality_names=names,
    )


def orca_rows_lower_level(
    n_agent_rows: int,
    n_segment_rows: int = 0,
    *,
    slack_penalty: float = DEFAULT_SLACK_PENALTY,
    name: str = "orca_rows",
):
    """The relaxed-ORCA lower level with its half-planes as parameters (model "orca_rows").

    ``y = (v_x, v_y, xi)``; ``p = [v_pref (2), (n (2), rho) per agent row, (n (2), rho) per
    segment row, v_max]``. Same rows, order and objective as :func:`orca_lower_level`, but the
    geometry ``(n, rho) = f(state)`` lives in the upper level (e.g. as `bilevel` kernels, see
    :func:`agent_row_kernel`), so the lower level's KKT system is polynomial and tiny.
    """
    import bilevel as bl

    k = non_negative_int("n_agent_rows", n_agent_rows)
    s = non_negative_int("n_segment_rows", n_segment_rows)
    if not np.isfinite(slack_penalty) or slack_penalty <= 0:
        raise ValueError(f"slack_penalty must be a finite positive number, got {slack_penalty!r}")
    y = ca.SX.sym(f"{name}_y", 3)
    p = ca.SX.sym(f"{name}_p", 2 + 3 * (k + s) + 1)
    v, xi = y[0:2], y[2]
    rows, names = [], []
    for r in range(k + s):
        n, rho = p[2 + 3 * r: 4 + 3 * r], p[4 + 3 * r]
        rows.append(rho - ca.dot(n, v) - (xi if r < k else 0))
        names.append(f"agent_{r}" if r < k else f"segment_{r - k}")
    rows += [ca.sumsqr(v) - p[-1] ** 2, -xi]
    names += ["speed", "slack"]
    return bl.ConvexLowerLevel(
        variables=y,
        parameters=p,
        objective=ca.sumsqr(v - p[0:2]) + slack_penalty * xi**2,
        inequalities=rows,
        name=name,
        inequality_names=names,
        numeric=_RowsNumeric(k, s, float(slack_penalty)),
    )


class _RowsNumeric:
    """The numeric solver of the "orca_rows" model for `bilevel.ImplicitSolver`: parameter rows
    ``[v_pref, (n, rho) per row, v_max]`` -> ``(y, lam, nu, converged)`` by the compiled
    relaxed-ORCA solver (`solve_relaxed_rows`), multipliers in the model's inequality order
    (rows, speed, slack)."""

    def __init__(self, n_agent: int, n_segment: int, slack_penalty: float):
        self.k, self.s, self.M = n_agent, n_segment, slack_penalty

    def __call__(self, Q: np.ndarray):
        from .relaxed import RelaxedRows, solve_relaxed_rows

        n, L = Q.shape[0], self.k + self.s
        rows = Q[:, 2:2 + 3 * L].reshape(n, L, 3)
        agent = np.zeros((n, L), bool)
        agent[:, :self.k] = True
        sol = solve_relaxed_rows(RelaxedRows(np.ascontiguousarray(rows[:, :, 0:2]),
                                             np.ascontiguousarray(rows[:, :, 2]), agent,
                                             np.ones((n, L), bool)),
                                 Q[:, 0:2], Q[:, -1], self.M)
        Y = np.column_stack([sol.velocities, sol.slacks])
        Lam = np.column_stack([sol.row_multipliers, sol.speed_multipliers,
                               sol.slack_multipliers])
        return Y, Lam, np.zeros((n, 0)), sol.converged


@lru_cache(maxsize=32)
def agent_row_kernel(time_horizon: float, dt: float) -> ca.Function:
    """``a = [p_self, v_self, p_other, v_other, combined radius] (9) -> [n, rho] (3)``: the
    agent-agent ORCA half-plane ``n^T v >= rho`` as one function (a `bilevel` kernel)."""
    a = ca.SX.sym("a", 9)
    n, rho = symbolic.agent_halfplane(a[0:2], a[2:4], a[4:6], a[6:8], a[8], time_horizon, dt)
    return ca.Function(f"orca_agent_row_{_tag(time_horizon, dt)}", [a], [ca.vertcat(n, rho)])


@lru_cache(maxsize=32)
def segment_row_kernel(time_horizon_obst: float, range_cutoff: bool = True) -> ca.Function:
    """``a = [p, v, seg_a, seg_b, radius, v_max] (10) -> [n, rho] (3)``: the segment ORCA
    half-plane (``n = 0, rho = -1`` where RVO2 adds no line) as one function. Without
    ``range_cutoff`` the line is kept beyond RVO2's obstacle range ``tau v_max + r`` (a
    continuous map; ``v_max`` is then unused)."""
    a = ca.SX.sym("a", 10)
    n, rho, _valid = symbolic.segment_halfplane(a[0:2], a[2:4], a[8], time_horizon_obst,
                                                a[4:6], a[6:8], a[9] if range_cutoff else None)
    tag = _tag(time_horizon_obst) + ("" if range_cutoff else "_nocut")
    return ca.Function(f"orca_segment_row_{tag}", [a], [ca.vertcat(n, rho) + 0 * a[9]])


def _tag(*values: float) -> str:
    return "_".join(f"{v:.6g}".replace(".", "p").replace("-", "m") for v in values)


def orca_parameters(p_self, v_self, v_pref, p_neighbours, v_neighbours,
                    segments: Sequence[np.ndarray] = (),
                    max_speed: float | None = None) -> np.ndarray:
    """Pack one agent's state into the parameter vector of :func:`orca_lower_level`.

    Shapes: p_self, v_self, v_pref (2,); p_neighbours, v_neighbours (k, 2); segments a list
    of (2, 2) endpoint arrays; ``max_speed`` only for a model built with
    ``max_speed_parameter=True``.
    """
    parts = [np.ravel(p_self), np.ravel(v_self), np.ravel(v_pref),
             np.ravel(p_neighbours), np.ravel(v_neighbours)]
    parts += [np.ravel(np.asarray(seg, dtype=float).reshape(2, 2)) for seg in segments]
    if max_speed is not None:
        if not np.isfinite(max_speed) or max_speed <= 0:
            raise ValueError(f"max_speed must be a finite positive number, got {max_speed!r}")
        parts.append(np.array([float(max_speed)]))
    return np.concatenate([np.asarray(x, dtype=float) for x in parts])


def register() -> bool:
    """Register "orca" in ``bilevel.registry``; False when ``bilevel`` is not importable."""
    try:
        from bilevel import registry
    except ImportError:  # pragma: no cover - bilevel ships in the same distribution
        return False
    registry.register("orca", orca_lower_level)
    registry.register("orca_rows", orca_rows_lower_level)
    return True


register()  # the "orca" and "orca_rows" models in bilevel.registry, on import
