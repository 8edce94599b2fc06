"""The ORCA robot baseline: the robot runs exact ORCA (`crowdnav.orca`) with the humans' ORCA
parameters, as one more ORCA agent among the observed humans.

In the paper this baseline is **holonomic**: it solves a simpler problem than SICNav, without
the unicycle limits. Here the simulator applies the same unicycle limits to every policy, so
`ORCARobotPolicy.act` maps ORCA's holonomic velocity to (v, w) as the planners' warm start does
(`crowdnav.robot.holonomic_to_unicycle`: turn towards the velocity within one step, drive at its
speed). ``holonomic_velocity`` is ORCA's own answer; with ``output="holonomic"`` `act` returns it
unchanged, for an env built with ``SimConfig(robot="holonomic")`` (the paper's setting).

As the original SICNav code's ``orca_plus`` robot policy: the robot's preferred velocity points
at its goal with the robot's largest speed, or is the offset to the goal when that is shorter;
the humans' preferred velocities are zero (their goals are not observed, and they do not change
the robot's own ORCA answer); every radius is padded as the simulated humans pad theirs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from crowdnav.crowd_rules import preferred_velocity
from crowdnav.orca import build_obstacles, compute_velocities
from crowdnav.orca.params import ORCAParams
from crowdnav.robot import UnicycleLimits, holonomic_to_unicycle
from crowdnav.sim.config import DT
from crowdnav.sim.validation import require_choice, require_positive

from .base import Obs, PolicyError, command, observe

OUTPUTS = ("unicycle", "holonomic")


class ORCARobotPolicy:
    """ORCA robot (see the module docstring).

    Args:
        params: ORCA parameters (default: the simulated humans', `ORCAParams()`).
        limits: the robot's unicycle limits (`v_max` is also its ORCA speed limit).
        dt: the control step (s).
        output: "unicycle" (default, (v, w)) or "holonomic" ((vx, vy), for a holonomic env).
    """

    name = "orca"

    def __init__(self, params: ORCAParams | None = None, limits: UnicycleLimits | None = None,
                 dt: float = DT, output: str = "unicycle") -> None:
        self.params = params or ORCAParams()
        self.limits = limits or UnicycleLimits()
        if not isinstance(self.params, ORCAParams):
            raise PolicyError(f"params must be ORCAParams, got {self.params!r}")
        if not isinstance(self.limits, UnicycleLimits):
            raise PolicyError(f"limits must be UnicycleLimits, got {self.limits!r}")
        self.dt = require_positive("dt", dt, PolicyError)
        self.output = require_choice("output", output, OUTPUTS)

    def reset(self) -> None:
        """Stateless: nothing to reset."""

    def holonomic_velocity(self, obs: Obs) -> np.ndarray:
        """ORCA's new velocity (2,) for the robot in this observation."""
        o = observe(obs)
        n, p = o.n_humans, self.params
        speed = self.limits.v_max
        positions = np.vstack([o.robot_position[None], o.human_positions])
        velocities = np.vstack([o.robot_velocity[None], o.human_velocities])
        prefs = np.zeros((n + 1, 2))
        # towards the goal at full speed, the offset itself once closer than that
        prefs[0] = preferred_velocity(o.robot_position, o.robot_goal, speed, self.dt, "relax",
                                      relax_margin=0.0)
        radii = np.concatenate([[o.robot_radius], o.human_radii]) + p.radius_padding
        out = compute_velocities(
            positions, velocities, prefs, radii, np.full(n + 1, speed),
            build_obstacles(list(o.obstacles)), time_horizon=p.time_horizon,
            time_horizon_obst=p.time_horizon_obst, dt=self.dt, neighbor_dist=p.neighbor_dist,
            max_neighbors=p.max_neighbors,
        )  # fmt: skip
        vel = np.asarray(out[0], dtype=np.float64)
        return vel if np.all(np.isfinite(vel)) else np.zeros(2)

    def act(self, obs: Obs, privileged: Mapping[str, Any] | None = None) -> tuple[float, float]:
        o = observe(obs)
        vel = self.holonomic_velocity(o)
        if self.output == "holonomic":
            return command(vel, self.name)
        v_prev = float(o.robot_command[0])
        return command(holonomic_to_unicycle(vel, o.robot_heading, v_prev, self.limits, self.dt),
                       self.name)
