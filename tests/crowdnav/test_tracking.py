"""The human tracker: better velocities than finite differences, new / lost tracks, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.experiments import rollout
from crowdnav.policies import make_policy
from crowdnav.sim import CrowdNavEnv, SimConfig, episode_metrics
from crowdnav.sim.errors import ConfigError
from crowdnav.tracking import FilteredPolicy, HumanTracker


def _walkers(steps=80, dt=0.25, noise=0.05, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None, None] * dt
    v = np.array([[1.0, 0.2], [-0.4, 0.9], [0.0, 0.0]])
    truth = np.array([[0.0, 0.0], [2.0, -1.0], [1.0, 1.0]]) + t * v
    return truth, v, truth + noise * rng.standard_normal(truth.shape)


def _velocity_rms(acceleration_std, seed=0):
    truth, v, detections = _walkers(seed=seed)
    tracker = HumanTracker(dt=0.25, position_std=0.05, acceleration_std=acceleration_std)
    est_p, est_v = zip(*(tracker.update(z) for z in detections), strict=True)
    est_p, est_v = np.array(est_p)[20:], np.array(est_v)[20:]  # after the filter settles
    fd = (detections[1:] - detections[:-1])[19:] / 0.25
    rms = lambda e: float(np.sqrt(np.mean(np.sum(e ** 2, axis=-1))))
    return rms(est_v - v), rms(fd - v), rms(est_p - truth[20:]), rms(detections[20:] - truth[20:])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_velocities_beat_finite_differences_and_positions_beat_the_detections(seed):
    """5 cm detections at 4 Hz: finite differences carry ~0.4 m/s of velocity noise; the
    default filter (walkers may accelerate at 1 m/s^2) halves it, a steady-walker model
    (0.3 m/s^2) cuts it four times; positions are better than the raw detections."""
    kf, fd, kf_p, raw_p = _velocity_rms(1.0, seed)
    assert kf < fd / 1.8 and kf_p < raw_p
    assert _velocity_rms(0.3, seed)[0] < fd / 4.0


def test_tracks_by_id_start_at_rest_and_are_dropped_when_lost():
    tracker = HumanTracker(dt=0.25, max_missed=1)
    p, v = tracker.update(np.array([[0.0, 0.0], [1.0, 1.0]]), ids=["a", "b"])
    np.testing.assert_array_equal(p, [[0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_array_equal(v, 0.0)  # a new track has no velocity yet
    p, _ = tracker.update(np.array([[1.25, 1.0]]), ids=["b"])  # "a" missed once: kept
    assert tracker.ids == ["a", "b"] and p.shape == (1, 2)
    tracker.update(np.array([[1.5, 1.0]]), ids=["b"])  # "a" missed twice: dropped
    assert tracker.ids == ["b"]


def test_bad_input_names_the_problem():
    with pytest.raises(ConfigError, match="dt must be .* got -1"):
        HumanTracker(dt=-1)
    with pytest.raises(ConfigError, match="position_std must be .* got 0"):
        HumanTracker(dt=0.25, position_std=0)
    tracker = HumanTracker(dt=0.25)
    with pytest.raises(ConfigError, match="positions must be finite"):
        tracker.update(np.array([[np.nan, 0.0]]))
    with pytest.raises(ConfigError, match=r"shape \(3,\)"):
        tracker.update(np.zeros(3))
    with pytest.raises(ConfigError, match="ids must be distinct"):
        tracker.update(np.zeros((2, 2)), ids=[1, 1])


def test_a_filtered_policy_drives_through_noisy_detections():
    env = CrowdNavEnv("doorway", humans=3, config=SimConfig(observation_noise_std=0.05))
    policy = FilteredPolicy(make_policy("dwa"), HumanTracker(dt=0.25, position_std=0.05))
    record = rollout(env, policy, 0, seed=3)
    assert record.meta["policy"] == "dwa+tracker"
    assert episode_metrics(record).success
