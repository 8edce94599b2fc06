"""Bad input raises ValueError naming the argument (and the value)."""

from __future__ import annotations

import numpy as np
import pytest
from crowdnav.orca import compute_velocities, relaxed_velocities

POS = np.array([[0.0, 0.0], [2.0, 0.0]])
VEL = np.zeros((2, 2))
PREF = np.array([[1.0, 0.0], [-1.0, 0.0]])
KW = dict(time_horizon=2.0, time_horizon_obst=2.0, dt=0.25)


def call(fn=compute_velocities, **over):
    args = dict(positions=POS, velocities=VEL, pref_velocities=PREF, radii=0.3,
                max_speeds=1.0, obstacles=[])
    kw = dict(KW)
    for k, v in over.items():
        (args if k in args else kw)[k] = v
    return fn(args.pop("positions"), args.pop("velocities"), args.pop("pref_velocities"),
              args.pop("radii"), args.pop("max_speeds"), args.pop("obstacles"), **kw)


@pytest.mark.parametrize("fn", [compute_velocities, relaxed_velocities])
@pytest.mark.parametrize(
    ("over", "pattern"),
    [
        (dict(velocities=np.zeros((3, 2))), r"velocities must have shape \(2, 2\)"),
        (dict(pref_velocities=np.zeros(4)), r"pref_velocities must have shape"),
        (dict(positions=np.zeros((2, 3))), r"positions must have shape \(n, 2\)"),
        (dict(radii=np.array([0.3, -0.1])), r"radii must be non-negative, got -0.1"),
        (dict(radii=np.ones(3)), r"radii must be a scalar or have shape \(2,\)"),
        (dict(max_speeds=-1.0), r"max_speeds must be non-negative"),
        (dict(positions=np.array([[0.0, np.nan], [2.0, 0.0]])),
         r"positions has a non-finite value at \(0, 1\)"),
        (dict(velocities=np.array([[np.inf, 0.0], [0.0, 0.0]])), r"velocities has a non-finite"),
        (dict(obstacles=[np.array([[1.0, 1.0], [1.0, 1.0]])]),
         r"obstacles\[0\] has a zero-length edge at vertex 0"),
        (dict(obstacles=[np.zeros((2, 2)) + [[0, 0], [1, 0]], np.array([[0.0, 0.0]])]),
         r"obstacles\[1\] must be a \(k, 2\) vertex array"),
        (dict(obstacles=[np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0]])]),
         r"obstacles\[0\] has a zero-length edge at vertex 1"),
        (dict(dt=0.0), r"dt must be a finite positive number, got 0.0"),
        (dict(dt=-0.25), r"dt must be a finite positive number"),
        (dict(time_horizon=0.0), r"time_horizon must be"),
        (dict(time_horizon_obst=float("nan")), r"time_horizon_obst must be"),
        (dict(max_neighbors=-1), r"max_neighbors must be a non-negative integer, got -1"),
        (dict(neighbor_dist=-1.0), r"neighbor_dist must be"),
    ],
)
def test_bad_input_names_the_argument(fn, over, pattern) -> None:
    with pytest.raises(ValueError, match=pattern):
        call(fn, **over)


def test_valid_input_runs() -> None:
    v = call()
    assert v.shape == (2, 2) and np.all(np.isfinite(v))
    assert call(obstacles=None).shape == (2, 2)
    assert call(positions=np.zeros((0, 2)), velocities=np.zeros((0, 2)),
                pref_velocities=np.zeros((0, 2))).shape == (0, 2)
