"""`crowdnav.crowd_rules` is the one home of the door rule and the preferred velocity: the
simulator, the planner and the ORCA robot use its functions, and nothing else defines them."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from crowdnav import crowd_rules
from crowdnav.crowd_rules import door_target, must_pass_door, preferred_velocity
from crowdnav.planners import scene
from crowdnav.sim.scenarios import doorway
from crowdnav.sim.humans.goals import preferred_velocities

APP = Path(crowd_rules.__file__).parent
RULES = crowd_rules.PREFERRED_VELOCITY_RULES


def test_nothing_else_defines_the_rules_constants():
    names = {"DOOR_WAYPOINT_RADIUS", "RELAX_SPEED_MARGIN", "PREF_EPS"}
    found = []
    for path in sorted(APP.rglob("*.py")):
        if path.name == "crowd_rules.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Assign | ast.AnnAssign):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                found += [f"{path.name}: {t.id}" for t in targets
                          if isinstance(t, ast.Name) and t.id in names]
            if isinstance(node, ast.FunctionDef) and node.name == "preferred_velocity":
                found.append(f"{path.name}: def preferred_velocity")
    assert not found


def test_the_planner_uses_the_shared_function():
    from crowdnav.planners import model, warm_start

    assert model.preferred_velocity is warm_start.preferred_velocity is preferred_velocity


@pytest.mark.parametrize("rule", RULES)
def test_simulator_and_planner_get_the_same_preferred_velocity(rule):
    """The simulator's humans (no waypoints, beyond the goal tolerance) and the planner's
    numeric and symbolic models on the same inputs."""
    rng = np.random.default_rng(3)
    p = rng.uniform(-3.0, 3.0, (40, 2))
    goals = rng.uniform(-3.0, 3.0, (40, 2))
    speeds = rng.uniform(0.5, 1.5, 40)
    dt = 0.25
    far = np.hypot(*(goals - p).T) >= 0.1
    p, goals, speeds = p[far], goals[far], speeds[far]
    n = len(p)
    sim = preferred_velocities(p, goals, (np.zeros((0, 2)),) * n, np.zeros(n, int), speeds, dt,
                               rule=rule)
    np.testing.assert_array_equal(preferred_velocity(p, goals, speeds, dt, rule), sim)
    x = ca.SX.sym("x", 2)
    for j in range(n):
        f = ca.Function("f", [x], [preferred_velocity(x, ca.DM(goals[j]), speeds[j], dt, rule,
                                                      xp=ca)])
        np.testing.assert_allclose(np.array(f(p[j])).ravel(), sim[j], atol=1e-9)


def test_rule_profiles():
    goal, speed, dt = np.array([0.0, 0.0]), 1.0, 0.25
    assert preferred_velocity([0.0, 3.0], goal, speed, dt, "arrive") == pytest.approx([0, -1])
    assert preferred_velocity([0.0, 0.1], goal, speed, dt, "arrive") == pytest.approx([0, -0.4])
    assert preferred_velocity([0.0, 0.1], goal, speed, dt, "full_speed") == pytest.approx(
        [0, -1])
    assert preferred_velocity([0.0, 0.5], goal, speed, dt, "relax") == pytest.approx([0, -0.5])
    assert preferred_velocity([0.0, 2.0], goal, speed, dt, "relax") == pytest.approx(
        [0, -(1 - crowd_rules.RELAX_SPEED_MARGIN)])
    for rule in RULES:
        assert np.all(preferred_velocity(goal, goal, speed, dt, rule) == 0.0)
    with pytest.raises(ValueError, match="rule"):
        preferred_velocity(goal, goal, speed, dt, "teleport")


def _old_doorway_target(position, goal, band=doorway.DOOR_BAND):
    """The doorway generator's rule before it moved here (pins the behaviour)."""
    y, gy = position[1], goal[1]
    cross = min(y, gy) < doorway.DOOR_Y - band and max(y, gy) > doorway.DOOR_Y + band
    far = math.hypot(position[0], position[1] - doorway.DOOR_Y) > crowd_rules.DOOR_WAYPOINT_RADIUS
    return (0.0, doorway.DOOR_Y) if cross and far else goal


def test_door_target_is_the_doorway_and_planner_rule():
    rng = np.random.default_rng(5)
    door = doorway.DOOR_CENTRE, doorway.DOOR_NORMAL
    for _ in range(500):
        p, g = tuple(rng.uniform(-1.0, 1.0, 2)), tuple(rng.uniform(-2.0, 2.0, 2))
        np.testing.assert_array_equal(doorway.door_target(p, g), _old_doorway_target(p, g))
        # the planner's prediction: the same rule without a band
        np.testing.assert_array_equal(scene.human_targets([p], [g], door)[0],
                                      _old_doorway_target(p, g, band=0.0))


def test_must_pass_door_respects_the_band():
    c, n = np.zeros(2), np.array([0.0, 1.0])
    assert must_pass_door([0.0, 0.3], c, n, [0.0, -1.0], band=0.2)
    assert not must_pass_door([0.0, 0.2], c, n, [0.0, -1.0], band=0.2)
    assert not must_pass_door([0.0, 0.3], c, n, [0.0, 1.0])
    assert door_target([0.0, 0.4], [0.0, -1.0], c, n).tolist() == [0.0, -1.0]  # near the door
    assert door_target([0.0, 0.6], [0.0, -1.0], c, n).tolist() == [0.0, 0.0]
