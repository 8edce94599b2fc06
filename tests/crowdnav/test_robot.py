"""Unicycle model and kinodynamic limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from crowdnav.robot import (
    DEFAULT_ACCELERATION,
    DEFAULT_DECELERATION,
    DEFAULT_V_MAX,
    DEFAULT_W_MAX,
    HolonomicLimits,
    UnicycleLimits,
    clip_holonomic,
    clip_to_limits,
    rollout_unicycle,
    step_unicycle,
    wrap_angle,
)

DT = 0.25


def test_step_matches_the_documented_discretisation():
    state = np.array([0.3, -1.2, 0.7])
    v, w = 0.8, -0.5
    out = step_unicycle(state, v, w, DT)
    heading = 0.7 + DT * w
    assert out[0] == 0.3 + DT * v * math.cos(heading)
    assert out[1] == -1.2 + DT * v * math.sin(heading)
    assert out[2] == heading


def test_rollout_chains_steps():
    controls = np.array([[0.5, 0.1], [0.6, -0.2], [0.0, 1.0]])
    states = rollout_unicycle(np.zeros(3), controls, DT)
    assert states.shape == (4, 3)
    manual = np.zeros(3)
    for v, w in controls:
        manual = step_unicycle(manual, v, w, DT)
    np.testing.assert_array_equal(states[-1], manual)


def test_within_limits_is_not_clipped():
    lim = UnicycleLimits()
    res = clip_to_limits(0.1, 0.2, lim, v_prev=0.0, w_prev=0.0, dt=DT)
    assert not res.clipped and res.applied == (0.1, 0.2) and res.reasons == ()


def test_box_limits_are_clipped_and_reported():
    lim = UnicycleLimits()
    res = clip_to_limits(5.0, -3.0, lim)
    assert res.applied == (DEFAULT_V_MAX, -DEFAULT_W_MAX)
    assert set(res.reasons) == {"v_max", "w_max"}
    assert res.requested == (5.0, -3.0)


def test_acceleration_and_deceleration_limits():
    lim = UnicycleLimits()
    up = clip_to_limits(0.9, 0.0, lim, v_prev=0.0, dt=DT)
    assert up.applied[0] == pytest.approx(DEFAULT_ACCELERATION * DT)
    assert up.reasons == ("acceleration",)
    down = clip_to_limits(-0.9, 0.0, lim, v_prev=0.5, dt=DT)
    assert down.applied[0] == pytest.approx(0.5 - DEFAULT_DECELERATION * DT)
    assert down.reasons == ("deceleration",)
    lo, hi = lim.velocity_bounds(0.5, DT)
    assert (lo, hi) == pytest.approx((0.5 - DEFAULT_DECELERATION * DT, 0.5 + 0.5 * DT))


def test_optional_angular_acceleration():
    lim = UnicycleLimits(angular_acceleration=1.0)
    res = clip_to_limits(0.0, 1.0, lim, v_prev=0.0, w_prev=0.0, dt=DT)
    assert res.applied[1] == pytest.approx(0.25)
    assert res.reasons == ("angular_acceleration",)
    # default: no angular-acceleration limit
    res = clip_to_limits(0.0, 1.0, UnicycleLimits(), v_prev=0.0, w_prev=-1.0, dt=DT)
    assert not res.clipped


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_action_raises(bad):
    with pytest.raises(ValueError, match="finite"):
        clip_to_limits(bad, 0.0, UnicycleLimits())
    with pytest.raises(ValueError, match="finite"):
        clip_holonomic(0.0, bad, HolonomicLimits())


@pytest.mark.parametrize(
    "field,value", [("radius", 0.0), ("v_max", -1.0), ("w_max", math.nan), ("v_min", 0.5),
                    ("acceleration", 0.0), ("deceleration", -2.0)]
)  # fmt: skip
def test_invalid_limits_name_field_and_value(field, value):
    with pytest.raises(ValueError, match=field) as err:
        UnicycleLimits(**{field: value})
    assert repr(value) in str(err.value)


def test_holonomic_speed_clip_keeps_direction():
    res = clip_holonomic(3.0, 4.0, HolonomicLimits(v_max=1.0))
    assert res.clipped and res.reasons == ("v_max",)
    assert res.applied == pytest.approx((0.6, 0.8))
    assert not clip_holonomic(0.3, 0.4, HolonomicLimits()).clipped


def test_defaults_match_the_issue():
    lim = UnicycleLimits()
    assert (lim.radius, lim.v_min, lim.v_max, lim.w_max) == (0.25, -0.95, 0.95, 1.047)
    assert (lim.acceleration, lim.deceleration, lim.angular_acceleration) == (0.5, 1.5, None)
    assert DEFAULT_DECELERATION == 1.5


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert -math.pi <= wrap_angle(math.pi) < math.pi
