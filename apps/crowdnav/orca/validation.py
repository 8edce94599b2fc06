"""Input checks for the ORCA entry points: every error names the argument and the value."""

from __future__ import annotations

import math

import numpy as np


def as_points(name: str, value: object, n: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 (n, 2) array, else ValueError naming ``name``."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (n, 2), got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(
            f"{name} must have shape ({n}, 2) to match positions, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(k) for k in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"{name} has a non-finite value at {bad}: {arr[bad]}")
    return np.ascontiguousarray(arr)


def as_per_agent(name: str, value: object, n: int, *, positive: bool = False) -> np.ndarray:
    """A scalar or (n,) array as a finite, non-negative float64 (n,) array."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive, got {arr[arr <= 0.0][0]}")
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be non-negative, got {arr[arr < 0.0][0]}")
    return np.ascontiguousarray(arr)


def positive_scalar(name: str, value: object) -> float:
    """A finite positive float, else ValueError naming ``name``."""
    x = _finite_scalar(name, value, "positive")
    if x <= 0.0:
        raise ValueError(f"{name} must be a finite positive number, got {value!r}")
    return x


def non_negative_scalar(name: str, value: object) -> float:
    """A finite non-negative float, else ValueError naming ``name``."""
    x = _finite_scalar(name, value, "non-negative")
    if x < 0.0:
        raise ValueError(f"{name} must be a finite non-negative number, got {value!r}")
    return x


def _finite_scalar(name: str, value: object, kind: str) -> float:
    """``value`` as a finite float; a bool is refused (True would read as 1)."""
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be a {kind} number, got {value!r}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a {kind} number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be a finite {kind} number, got {value!r}")
    return x


def non_negative_int(name: str, value: object) -> int:
    """A non-negative int, else ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)
