"""DWA on hand-made situations, against a plain-loop reference of the same rules."""

from __future__ import annotations

import math

import numpy as np
import pytest
from crowdnav.policies import DWAParams, DWAPolicy, PolicyError
from crowdnav.policies.dwa import evaluate
from crowdnav.robot import UnicycleLimits, step_unicycle
from crowdnav.sim import CrowdNavEnv
from crowdnav.sim.observation import Observation

from .helpers import doorway_actions, observation

P = DWAParams()
R, RH = 0.25, 0.3  # robot and human radii of the hand-made observations


def decide(obs, limits=None, **changes):
    policy = DWAPolicy(limits=limits, **changes)
    policy.act(obs)
    return policy.last


def _arc(x, y, th, v, w, goal, p=P):
    """States of one arc, step by step as the module docstring describes (stops near the goal)."""
    out = [(x, y, th)]
    for _ in range(p.steps):
        if math.hypot(goal[0] - x, goal[1] - y) <= p.goal_stop:
            break
        if abs(w) < 0.01:
            th += w * p.dt
            x, y = x + v * math.cos(th) * p.dt, y + v * math.sin(th) * p.dt
        else:
            th2 = th + w * p.dt
            x += v / w * (math.sin(th2) - math.sin(th))
            y += v / w * (math.cos(th) - math.cos(th2))
            th = th2
        out.append((x, y, th))
    return out


def _seg_dist(px, py, seg):
    (ax, ay), (bx, by) = seg
    ex, ey = bx - ax, by - ay
    lam = min(1.0, max(0.0, ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)))
    return math.hypot(px - ax - lam * ex, py - ay - lam * ey)


def _free(gap, reach, step):
    """Arc length to the first point k >= 1 within reach that approaches (gap[k] < gap[k-1])."""
    for k in range(1, len(gap)):
        g0, g1 = gap[k - 1], gap[k]
        if g1 < reach and g1 < g0 - 1e-9:
            return step * (k - 1 + min(1.0, max(0.0, (g0 - reach) / (g0 - g1))))
    return math.inf


def reference(obs, p=P):
    """(speeds, yaw rates, dist, heading, admissible) by loops over arcs, states and obstacles,
    with p's dist measure."""
    o = Observation.from_dict(obs)
    v0, w0 = o.robot_command
    lim = UnicycleLimits()
    v_lo = max(p.v_min, lim.v_min, v0 - p.acceleration * p.dt)
    v_hi = min(p.v_max, lim.v_max, v0 + p.acceleration * p.dt)
    w_lo = max(-p.yaw_rate_max, w0 - p.yaw_acceleration * p.dt)
    w_hi = min(p.yaw_rate_max, w0 + p.yaw_acceleration * p.dt)
    speeds = np.arange(v_lo, v_hi + 1e-3, p.v_resolution)
    rates = np.arange(w_lo, w_hi + 1e-3, p.yaw_rate_resolution)
    shape = (len(speeds), len(rates))
    dist, heading, ok = np.zeros(shape), np.zeros(shape), np.zeros(shape, bool)
    x0, y0 = o.robot_position
    for i, v in enumerate(speeds):
        for j, w in enumerate(rates):
            states = _arc(x0, y0, o.robot_heading, v, w, o.robot_goal, p)
            d = p.max_d
            if p.dist_measure == "free":  # the states and the chords' midpoints
                points = [states[0][:2]]
                for (xa, ya, _), (xb, yb, _) in zip(states, states[1:], strict=False):
                    points += [((xa + xb) / 2, (ya + yb) / 2), (xb, yb)]
                step = abs(v) * p.dt / 2
                for (hx, hy), rh in zip(o.human_positions, o.human_radii, strict=True):
                    gap = [math.hypot(x - hx, y - hy) for x, y in points]
                    d = min(d, _free(gap, o.robot_radius + rh + 0.01, step))
                for seg in o.obstacles:
                    gap = [_seg_dist(x, y, seg) for x, y in points]
                    d = min(d, _free(gap, o.robot_radius + 0.02, step))
            for x, y, _ in states if p.dist_measure == "centre" else ():
                for (hx, hy), rh in zip(o.human_positions, o.human_radii, strict=True):
                    if math.hypot(x - hx, y - hy) < o.robot_radius + rh + 0.01:
                        d = min(d, math.hypot(x0 - hx, y0 - hy))
                for seg in o.obstacles:
                    if _seg_dist(x, y, seg) < o.robot_radius + 0.02:
                        d = min(d, _seg_dist(x0, y0, seg))
            x, y, th = states[-1]
            err = math.atan2(o.robot_goal[1] - y, o.robot_goal[0] - x) - th
            heading[i, j] = math.pi - abs(math.atan2(math.sin(err), math.cos(err)))
            dist[i, j] = d
            ok[i, j] = v <= math.sqrt(2 * d * p.acceleration) and abs(w) <= math.sqrt(
                2 * d * p.yaw_acceleration)
    return speeds, rates, dist, heading, ok


def test_free_corridor_drives_at_the_largest_admissible_speed_towards_the_goal():
    d = decide(observation(command=(0.5, 0.0), goal=(5.0, 0.0)))
    assert d.reason == "arc" and d.admissible.all()
    assert d.command[0] == pytest.approx(d.speeds.max()) == pytest.approx(0.575)
    assert abs(d.command[1]) <= P.yaw_rate_resolution  # the sample nearest to straight


def test_free_corridor_closed_loop_reaches_the_goal_at_full_speed():
    obs = observation(goal=(6.0, 0.0))
    policy, lim, v, w = DWAPolicy(), UnicycleLimits(), 0.0, 0.0
    state = np.zeros(3)
    speeds = []
    for _ in range(60):
        obs = observation(position=state[:2], heading=state[2], command=(v, w), goal=(6.0, 0.0))
        v, w = policy.act(obs)
        speeds.append(v)
        state = state + [0.25 * v * math.cos(state[2] + 0.25 * w),
                         0.25 * v * math.sin(state[2] + 0.25 * w), 0.25 * w]
        if math.hypot(6.0 - state[0], state[1]) < lim.radius:
            break
    assert math.hypot(6.0 - state[0], state[1]) < lim.radius
    assert max(speeds) >= lim.v_max - P.v_resolution  # up to the robot's limit, not DWA's 1.0
    assert max(speeds) <= lim.v_max


def _pass_standing_human(policy, ahead):
    """(closest centre distance, distance left to the goal) from rest towards a goal 6 m ahead
    with a standing human `ahead` m ahead on the line."""
    state, v, w = np.zeros(3), 0.0, 0.0
    closest = math.inf
    for _ in range(100):
        obs = observation(position=state[:2], heading=state[2], command=(v, w), goal=(6.0, 0.0),
                          humans=[(ahead, 0.0)])
        v, w = policy.act(obs)
        state = step_unicycle(state, v, w, 0.25)
        closest = min(closest, math.hypot(state[0] - ahead, state[1]))
        if math.hypot(6.0 - state[0], state[1]) < R:
            break
    return closest, math.hypot(6.0 - state[0], state[1])


@pytest.mark.parametrize("ahead", [2.0, 3.0])
def test_human_straight_ahead_is_avoided(ahead):
    closest, left = _pass_standing_human(DWAPolicy(), ahead)
    assert closest >= R + RH  # never touches the human ...
    assert left < R  # ... and arrives


def test_original_centre_distance_drives_into_a_human_3m_ahead():
    # the original's rule (docs/baselines.md): 2 m ahead it passes, 3 m ahead it drives into it
    assert _pass_standing_human(DWAPolicy(dist_measure="centre"), 2.0)[0] >= R + RH
    assert _pass_standing_human(DWAPolicy(dist_measure="centre"), 3.0)[0] < R + RH


def test_constant_velocity_prediction_sees_a_crossing_human():
    # a human crossing from the left meets the straight arc only if predicted to move
    obs = observation(command=(0.9, 0.0), goal=(8.0, 0.0), humans=[(1.75, 1.5)],
                      human_velocities=[(0.0, -1.0)])
    static, cv = decide(obs), decide(obs, prediction="cv")
    straight = int(np.argmin(np.abs(static.yaw_rates)))
    assert static.dist[-1, straight] == P.max_d
    assert cv.dist[-1, straight] < P.max_d


@pytest.mark.parametrize("measure", ["centre", "free"])
@pytest.mark.parametrize("seed", range(6))
def test_scores_match_the_loop_reference(seed, measure):
    rng = np.random.default_rng(seed)
    humans = rng.uniform([0.4, -1.5], [3.0, 1.5], (3, 2))
    obs = observation(position=(0.0, 0.0), heading=rng.uniform(-0.5, 0.5),
                      command=(rng.uniform(-0.5, 0.95), rng.uniform(-0.6, 0.6)),
                      goal=(rng.uniform(0.5, 4.0), rng.uniform(-2, 2)), humans=humans,
                      obstacles=[[(-1.0, -0.8), (4.0, -0.8)], [(1.0, 0.9), (1.0, 3.0)]])
    d = decide(obs, dist_measure=measure)
    speeds, rates, dist, heading, ok = reference(obs, DWAParams(dist_measure=measure))
    np.testing.assert_allclose(d.speeds, speeds, atol=1e-12)
    np.testing.assert_allclose(d.yaw_rates, rates, atol=1e-12)
    np.testing.assert_allclose(d.dist, dist, atol=1e-9)
    np.testing.assert_allclose(d.heading, heading, atol=1e-9)
    np.testing.assert_array_equal(d.admissible, ok)
    score = np.where(ok, 0.5 * heading / math.pi + 2 * dist / 2.0 + speeds[:, None], -np.inf)
    if ok.any():
        i, j = np.unravel_index(np.argmax(score), score.shape)
        assert d.command == pytest.approx((speeds[i], rates[j]))


@pytest.mark.parametrize("measure", ["centre", "free"])
@pytest.mark.parametrize("seed", range(6))
def test_scores_match_the_loop_reference_when_arcs_stop_at_the_goal(seed, measure):
    """The goal just short of a human or the wall ahead: arcs end at the goal, before the
    obstacle (only the points inside an arc may hit)."""
    rng = np.random.default_rng(100 + seed)
    ahead = rng.uniform(0.9, 1.6)
    humans = [(ahead, rng.uniform(-0.2, 0.2)), *rng.uniform([0.4, -1.5], [3.0, 1.5], (2, 2))]
    goal = (ahead - rng.uniform(0.35, 0.6), rng.uniform(-0.05, 0.05)) if seed % 2 else \
        (0.55, rng.uniform(-0.05, 0.05))  # odd: short of the human; even: of the wall x = 0.9
    obs = observation(position=(0.0, 0.0), heading=rng.uniform(-0.1, 0.1),
                      command=(rng.uniform(0.3, 0.6), rng.uniform(-0.1, 0.1)), goal=goal,
                      humans=humans, obstacles=[[(0.9, -3.0), (0.9, 3.0)]] if seed % 2 == 0
                      else [[(-1.0, -0.8), (4.0, -0.8)]])
    d = decide(obs, dist_measure=measure)
    assert (d.ends < P.steps).any()  # some arcs do stop at the goal
    _, _, dist, heading, ok = reference(obs, DWAParams(dist_measure=measure))
    np.testing.assert_allclose(d.dist, dist, atol=1e-9)
    np.testing.assert_allclose(d.heading, heading, atol=1e-9)
    np.testing.assert_array_equal(d.admissible, ok)


def test_cost_formula_on_one_arc_by_hand():
    # w0 = 0.26 puts the window's first yaw-rate sample at exactly 0: a straight arc
    obs = observation(command=(0.5, 1.04 * 0.25), goal=(5.0, 1.0))
    d = decide(obs)
    assert d.yaw_rates[0] == 0.0 and d.speeds[2] == pytest.approx(0.575)
    end = 0.575 * 2.5  # ten Euler steps of 0.25 s along the x axis
    np.testing.assert_allclose(d.arcs[2, 0, -1], [end, 0.0, 0.0], atol=1e-12)
    heading = math.pi - math.atan2(1.0, 5.0 - end)
    assert d.score[2, 0] == pytest.approx(0.5 * heading / math.pi + 2 * 2.0 / 2.0 + 0.575 / 1.0)


def test_admissibility_rule_on_a_close_human():
    # a human 0.57 m ahead-left (not touching: > r + r_h + 0.01): every arc hits it, dist 0.57,
    # so v must be <= sqrt(2 * 0.57 * 0.5) = 0.755: the window [0.775, 0.95] is too fast ...
    fast = decide(observation(command=(0.9, 0.0), humans=[(0.3, 0.4845)]), dist_measure="centre")
    assert np.allclose(fast.dist, 0.57, atol=1e-3) and not fast.admissible.any()
    assert fast.reason == "no_admissible_arc"
    # ... while from 0.6 m/s the window [0.475, 0.725] is slow enough, and |w| <= 1.09 always
    slow = decide(observation(command=(0.6, 0.0), humans=[(0.3, 0.4845)]), dist_measure="centre")
    assert slow.admissible.all() and slow.reason == "arc"


def test_free_distance_to_a_wall_straight_ahead_is_the_gap():
    # w0 = 0.26 puts the first yaw-rate sample at 0: straight arcs of 0.94-1.56 m towards a wall
    # 1 m ahead; the robot's edge plus the 0.02 clearance reaches it after 1 - 0.25 - 0.02 m
    obs = observation(command=(0.5, 1.04 * 0.25), obstacles=[[(1.0, -2.0), (1.0, 2.0)]])
    free, centre = decide(obs), decide(obs, dist_measure="centre")
    assert free.yaw_rates[0] == 0.0
    np.testing.assert_allclose(free.dist[:, 0], 1.0 - R - 0.02, atol=1e-12)
    np.testing.assert_allclose(centre.dist[:, 0], 1.0)  # the original: the centre distance


def test_free_distance_to_a_human_straight_ahead_is_the_gap():
    # a standing human 1.8 m ahead, straight arcs of 1.94-2.375 m
    obs = observation(command=(0.9, 1.04 * 0.25), humans=[(1.8, 0.0)])
    free, centre = decide(obs), decide(obs, dist_measure="centre")
    assert free.yaw_rates[0] == 0.0
    np.testing.assert_allclose(free.dist[:, 0], 1.8 - R - RH - 0.01, atol=1e-12)
    np.testing.assert_allclose(centre.dist[:, 0], 1.8)


def test_free_distance_does_not_stop_arcs_leaving_a_near_wall():
    # a wall 0.26 m to the right (inside r + 0.02, not touching): every arc hits it at its start,
    # so the original gives all of them dist 0.26; the free measure stops only the right turns
    obs = observation(command=(0.5, 0.0), obstacles=[[(-2.0, -0.26), (4.0, -0.26)]])
    free, centre = decide(obs), decide(obs, dist_measure="centre")
    np.testing.assert_allclose(centre.dist, 0.26)
    left, right = free.yaw_rates > 0, free.yaw_rates < 0
    assert left.any() and right.any()
    assert (free.dist[:, left] == P.max_d).all() and free.admissible[:, left].all()
    assert (free.dist[:, right] == 0.0).all() and not free.admissible[:, right].any()
    assert free.command[1] > 0.0


def test_free_distance_sees_a_corner_passed_between_two_states():
    # the straight 0.875 m/s arc's first chord (0 -> 0.219 m) passes a wall's corner at 0.248 m
    # (touching: < r) while both states are 0.271 m from it (> r + 0.02)
    corner = (0.875 * P.dt / 2, -0.248)
    obs = observation(command=(0.9, 1.04 * 0.25), obstacles=[[corner, (corner[0], -2.0)]])
    free, centre = decide(obs), decide(obs, dist_measure="centre")
    assert free.yaw_rates[0] == 0.0 and free.speeds[1] == pytest.approx(0.875)
    assert centre.dist[1, 0] == P.max_d  # the states miss it
    assert free.dist[1, 0] < 0.01 and not free.admissible[1, 0]


def test_free_distance_ignores_turning_in_place():
    # forward-only: v = 0 turns in place next to a wall and an overlapping human; they do not
    # approach either, so only the v = 0.1 arcs into the human are stopped
    limits = UnicycleLimits(v_min=0.0)
    obs = observation(command=(0.0, 0.0), humans=[(0.3, 0.0)],
                      obstacles=[[(-2.0, -0.26), (4.0, -0.26)]])
    d = decide(obs, limits=limits)
    assert d.speeds[0] == 0.0 and (d.dist[0] == P.max_d).all()
    assert (d.dist[1] < 0.1 * P.dt).all()


def test_no_admissible_arc_stops_within_the_robot_limits():
    # a human on the robot's centre: dist 0 admits only w = 0 exactly, which is not sampled
    d = decide(observation(command=(0.5, 0.0), humans=[(0.0, 0.0)]), dist_measure="centre")
    assert not d.admissible.any() and d.reason == "no_admissible_arc"
    assert d.command == pytest.approx((0.5 - 1.5 * 0.25, 0.0))  # the robot's deceleration


def test_unstuck_rule_turns_in_place_only_when_stopped():
    # forward-only robot (v_min = 0): samples v in {0, 0.1}; an overlapping human (dist 0.005)
    # admits v <= 0.071, so the chosen speed is 0
    limits = UnicycleLimits(v_min=0.0)
    stuck = decide(observation(command=(0.0, 0.0), humans=[(0.005, 0.0)]), limits=limits,
                   dist_measure="centre")
    assert stuck.reason == "unstuck" and stuck.command == (0.0, -1.04)
    moving = decide(observation(command=(0.05, 0.0), humans=[(0.005, 0.0)]), limits=limits,
                    dist_measure="centre")
    assert moving.reason == "arc" and moving.command[0] == 0.0 and moving.command[1] != -1.04


def test_window_is_intersected_with_the_robot_limits():
    d = decide(observation(command=(0.95, 0.0)))
    assert d.speeds.max() <= UnicycleLimits().v_max  # DWA's box allows 1.0
    slow = UnicycleLimits(w_max=0.3)
    d = decide(observation(command=(0.5, 0.2)), limits=slow)
    assert d.yaw_rates.max() <= 0.3 + 1e-12 and d.yaw_rates.min() >= 0.2 - 0.26 - 1e-12


def test_arcs_stop_near_the_goal():
    d = decide(observation(command=(0.5, 0.0), goal=(0.6, 0.0)))
    straight = int(np.argmin(np.abs(d.yaw_rates)))
    end = d.arcs[-1, straight, d.ends[-1, straight], :2]
    assert d.ends[-1, straight] < P.steps and np.linalg.norm(end - [0.6, 0.0]) <= P.goal_stop


def _wall_contact_steps(policy, scenario):
    env = CrowdNavEnv("doorway", humans=3, split="test")
    obs, info = env.reset(options={"scenario": scenario})
    touching = 0
    for _ in range(env.config.max_steps):
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        touching += bool(info["wall_contacts"]["robot"])
        if terminated or truncated:
            break
    return touching


@pytest.mark.parametrize("scenario", range(20))
def test_never_touches_a_wall_in_doorway_scenes(scenario):
    assert _wall_contact_steps(DWAPolicy(), scenario) == 0


def test_original_centre_distance_drives_into_a_wall():
    # the original's rule: a segment within r + 0.02 at the arc's start gives every arc the
    # same dist, so the wall no longer discriminates (docs/baselines.md)
    assert _wall_contact_steps(DWAPolicy(dist_measure="centre"), 4) > 0


def test_deterministic_with_prediction():
    a, _ = doorway_actions(DWAPolicy(prediction="cv"), 5, humans=5)
    b, _ = doorway_actions(DWAPolicy(prediction="cv"), 5, humans=5)
    np.testing.assert_array_equal(a, b)


def test_bad_parameters_are_named():
    with pytest.raises(PolicyError, match="v_resolution"):
        DWAPolicy(v_resolution=0.0)
    with pytest.raises(ValueError, match="prediction"):
        DWAPolicy(prediction="social")
    with pytest.raises(ValueError, match="dist_measure"):
        DWAPolicy(dist_measure="fox")
    with pytest.raises(PolicyError, match="unknown DWA parameter"):
        DWAPolicy(speed=1.0)
    with pytest.raises(PolicyError, match="params"):
        DWAPolicy(params={"horizon": 2.0})
    assert evaluate(Observation.from_dict(observation()), DWAParams(horizon=0.5)).arcs.shape[2] == 3
