"""Optional numba JIT for the scalar ORCA kernels.

The kernels in this package are written in plain scalar Python (floats, loops, small
float64 arrays) so that the same source is both the readable reference and, when numba
is importable, the compiled fast path. Set ``CROWDNAV_ORCA_JIT=0`` to run the pure-Python
reference (slow, but line-by-line debuggable).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED: bool
try:  # pragma: no cover - depends on the environment
    import numba as _numba

    JIT_ENABLED = os.environ.get("CROWDNAV_ORCA_JIT", "1") != "0"
except ImportError:  # pragma: no cover
    _numba = None
    JIT_ENABLED = False


def jit(func: F) -> F:
    """Compile ``func`` with ``numba.njit(cache=True)`` when JIT is enabled, else return it."""
    if JIT_ENABLED and _numba is not None:
        return _numba.njit(cache=True, fastmath=False)(func)  # type: ignore[return-value]
    return func
