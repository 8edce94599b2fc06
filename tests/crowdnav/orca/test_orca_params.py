"""`crowdnav.orca.params.ORCAParams` is the one home of ORCA's parameters: every user defaults to
it and the old import places name the same class."""

from __future__ import annotations

import inspect

import pytest
from crowdnav.orca import ORCAParams, orca_lower_level
from crowdnav.planners.config import PAPER_CONFIGURATION, PlannerConfig
from crowdnav.policies.orca_robot import ORCARobotPolicy
from crowdnav.sim import SimConfig
from crowdnav.sim.humans import ORCAHumans


def test_every_user_defaults_to_the_one_definition():
    p, cfg = ORCAParams(), PlannerConfig()
    defaults = inspect.signature(orca_lower_level).parameters
    assert defaults["time_horizon"].default == p.time_horizon
    assert defaults["time_horizon_obst"].default == p.time_horizon_obst == 0.5
    assert (cfg.orca_time_horizon, cfg.orca_time_horizon_obst, cfg.orca_radius_padding) == (
        p.time_horizon, p.time_horizon_obst, p.radius_padding)
    assert SimConfig().orca == p and ORCAHumans().params == p and ORCARobotPolicy().params == p


def test_the_papers_planner_configuration_still_overrides_the_defaults():
    assert PAPER_CONFIGURATION["orca_time_horizon"] != ORCAParams().time_horizon


def test_old_import_places_name_the_same_class():
    from crowdnav.sim import ORCAParams as from_sim
    from crowdnav.sim.humans import ORCAParams as from_humans
    from crowdnav.sim.humans.orca import ORCAParams as from_module

    assert from_sim is from_humans is from_module is ORCAParams


@pytest.mark.parametrize("field", ["time_horizon", "time_horizon_obst", "neighbor_dist",
                                   "max_neighbors"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), True])
def test_invalid_fields_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        ORCAParams(**{field: value})


def test_padding_may_be_zero_but_not_negative():
    assert ORCAParams(radius_padding=0.0).radius_padding == 0.0
    with pytest.raises(ValueError, match="radius_padding"):
        ORCAParams(radius_padding=-0.01)
