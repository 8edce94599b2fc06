"""Planner defaults: the values the quality docs measured, and a model of the simulated humans
that matches the simulator's."""

from __future__ import annotations

import pytest
from crowdnav.orca import ORCAParams
from crowdnav.planners import CONFIGURATIONS, SICNavPlanner, make_planner
from crowdnav.planners.config import PAPER_CONFIGURATION, PlannerConfig


def test_the_planner_pads_radii_as_the_simulated_orca_humans_do():
    """docs/planner_quality.md: a planner padding of 0.01 against the simulator's 0.02 made
    SICNav-p stand still in 8.6 % of its steps."""
    assert PlannerConfig().orca_radius_padding == ORCAParams().radius_padding == 0.02
    assert PlannerConfig().orca_time_horizon == ORCAParams().time_horizon
    assert PlannerConfig().orca_time_horizon_obst == ORCAParams().time_horizon_obst


def test_sicnav_np_uses_the_originals_goal_estimate():
    cfg = make_planner("sicnav-np").config
    assert (cfg.goal_lookahead, cfg.assumed_speed, cfg.privileged) == (2.0, 0.5, False)
    old = make_planner("sicnav-np", goal_lookahead=3.0, assumed_speed=1.5).config
    assert (old.goal_lookahead, old.assumed_speed) == (3.0, 1.5)


def test_the_paper_configuration_is_a_named_starting_point():
    cfg = make_planner("sicnav-p", configuration="paper").config
    for key, value in PAPER_CONFIGURATION.items():
        assert getattr(cfg, key) == value
    assert cfg.privileged and cfg.predictions == "orca"
    changed = make_planner("mpc-cvmm", configuration="paper", human_margin=0.1).config
    assert changed.human_margin == 0.1 and changed.predictions == "cvmm"
    assert changed.orca_time_horizon == 2.5
    with pytest.raises(ValueError, match="needs a planner name"):
        SICNavPlanner(PlannerConfig(), configuration="paper")
    assert set(CONFIGURATIONS) == {"default", "paper"}
    with pytest.raises(ValueError, match="unknown configuration 'fast'"):
        make_planner("sicnav-p", configuration="fast")


def test_human_pref_rule_is_validated():
    assert PlannerConfig().human_pref_rule == "arrive"
    with pytest.raises(ValueError, match="human_pref_rule"):
        PlannerConfig(human_pref_rule="teleport")


def test_every_field_has_one_part_and_the_build_key_follows_from_them():
    from dataclasses import fields

    from crowdnav.planners.config import PARTS, fields_of, structure_fields

    names = [f.name for f in fields(PlannerConfig)]
    parts = [fields_of(p) for p in PARTS]
    assert sorted(sum(parts, ())) == sorted(names)  # each field in exactly one part
    assert set(structure_fields("model")) == set(fields_of("model"))
    assert structure_fields("scene") == ()
    assert {"strategy", "sigma", "nlp_options"} <= set(structure_fields("solver"))
    assert "solve_mode" not in structure_fields("solver")  # chosen per call, no rebuild
    assert PlannerConfig().part("scene")["assumed_speed"] == 0.5
    with pytest.raises(ValueError, match="part must be one of .* got 'costs'"):
        fields_of("costs")


def test_only_structure_fields_rebuild():
    import gymnasium as gym
    from crowdnav.planners import built_structures, clear_built_structures

    env = gym.make("crowdnav/Doorway-v0", humans=3, split="test")
    obs, info = env.reset(options={"scenario": 0})
    clear_built_structures()

    def built(**changes):
        make_planner("sicnav-p", **changes)(obs, info)
        return len(built_structures())

    assert built() == 1
    assert built(solve_mode="active_set", certify=False, goal_lookahead=3.0) == 1
    assert built(carrot_speed=0.5, realtime_iterations=3) == 1
    assert built(r_w=0.2) == 2  # a model constant: a new symbolic problem
    assert built(max_iter=50) == 3  # an NLP build option


def test_each_preset_solves_with_its_documented_mode():
    """SICNav-p and -np default to the implicit mode, MPC-CVMM (no lower levels) to the
    real-time mode; an explicit solve_mode wins over the preset's."""
    assert make_planner("sicnav-p").config.solve_mode == "implicit"
    assert make_planner("sicnav-np").config.solve_mode == "implicit"
    assert make_planner("mpc-cvmm").config.solve_mode == "realtime"
    assert make_planner("mpc-cvmm", solve_mode="implicit").config.solve_mode == "implicit"
    assert make_planner("mpc-cvmm", configuration="paper").config.solve_mode == "realtime"
