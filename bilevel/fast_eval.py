"""Fast repeated evaluation of CasADi functions from numpy (for MPC loops)."""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np


class BufferedFunction:
    """A CasADi function evaluated into preallocated numpy arrays (`Function.buffer`).

    Calling it copies the arguments into fixed buffers, evaluates, and returns the list of
    result buffers: flat arrays of each output's structural nonzeros (column-major), reused by
    the next call (copy what you keep). About 1 us of overhead against ~25 us for a plain call
    plus the DM -> numpy conversions: worth it for the small functions of an MPC loop. Densify
    outputs (``ca.densify``) that should be read as matrices. Not thread-safe: one instance
    per thread.
    """

    def __init__(self, fun: ca.Function):
        for i in range(fun.n_in()):
            if not fun.sparsity_in(i).is_dense():
                raise ValueError(f"BufferedFunction({fun.name()!r}): input {fun.name_in(i)!r} "
                                 "is sparse; inputs must be dense")
        self.fun = fun
        self.args = [np.zeros(fun.nnz_in(i)) for i in range(fun.n_in())]
        self.res = [np.zeros(fun.nnz_out(i)) for i in range(fun.n_out())]
        self._buf, self._trigger = fun.buffer()
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    # copies and pickles get buffers of their own (CasADi's buffer object cannot be copied)
    def __getstate__(self) -> dict:
        return {"fun": self.fun}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["fun"])

    def __copy__(self) -> BufferedFunction:
        return BufferedFunction(self.fun)

    def __deepcopy__(self, memo: dict) -> BufferedFunction:
        return BufferedFunction(copy.deepcopy(self.fun, memo))

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for dst, src in zip(self.args, args, strict=True):
            dst[:] = src
        self._trigger()
        return self.res
