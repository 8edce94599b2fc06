"""Small helpers that validate and normalise CasADi SX symbols and expressions."""

from __future__ import annotations

import re
from collections.abc import Sequence

import casadi as ca
import numpy as np

from .errors import DeclarationError

ExprLike = ca.SX | float | int | Sequence["ExprLike"]


def as_symbol_vector(value: ca.SX | None, what: str) -> ca.SX:
    """Return `value` as a column of purely symbolic SX entries (empty if None)."""
    if value is None:
        return ca.SX(0, 1)
    if isinstance(value, (list, tuple)):
        value = ca.vertcat(*value) if value else ca.SX(0, 1)
    if not isinstance(value, ca.SX):
        raise DeclarationError(
            f"{what} must be a casadi.SX symbol vector, got {type(value).__name__}"
        )
    if value.numel() == 0:
        return ca.SX(0, 1)
    value = ca.vec(value)
    if not value.is_valid_input():
        raise DeclarationError(
            f"{what} must consist of pure symbols (casadi.SX.sym), got the expression {value}"
        )
    names = [value[i].name() for i in range(value.numel())]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise DeclarationError(f"{what} contains repeated symbols {dup}")
    return value


def as_expression_vector(value: ExprLike | None, what: str) -> ca.SX:
    """Return `value` (an SX, a number, or a list of them) as an SX column (empty if None)."""
    if value is None:
        return ca.SX(0, 1)
    if isinstance(value, (list, tuple)):
        parts = [as_expression_vector(v, what) for v in value]
        return ca.vertcat(*parts) if parts else ca.SX(0, 1)
    if isinstance(value, (int, float, np.ndarray, ca.DM)):
        value = ca.SX(ca.DM(value))
    if isinstance(value, ca.MX):
        raise DeclarationError(f"{what} must be built from casadi.SX symbols, not MX")
    if not isinstance(value, ca.SX):
        raise DeclarationError(f"{what} must be a casadi.SX expression, got {type(value).__name__}")
    return ca.vec(value) if value.numel() else ca.SX(0, 1)


def check_depends_only_on(expr: ca.SX, allowed: Sequence[ca.SX], what: str) -> None:
    """Raise DeclarationError naming the foreign symbols if `expr` uses undeclared symbols."""
    if expr.numel() == 0:
        return
    f = ca.Function("check", list(allowed), [expr], {"allow_free": True})
    if f.has_free():
        free = [str(s) for s in f.free_sx()]
        raise DeclarationError(
            f"{what} depends on undeclared symbols {free}; declare them as variables or "
            f"parameters (expression: {_short(expr)})"
        )


def _short(expr: ca.SX, limit: int = 200) -> str:
    text = str(expr)
    return text if len(text) <= limit else text[:limit] + "..."


def as_bounds(value: object, n: int, default: float, what: str) -> np.ndarray:
    """Broadcast a bound to a float64 vector of length n; NaN raises, +-1e20 means infinity."""
    if value is None:
        arr = np.full(n, default, dtype=float)
    else:
        arr = np.asarray(value, dtype=float).reshape(-1)
        if arr.size == 1 and n != 1:
            arr = np.full(n, float(arr[0]))
        if arr.size != n:
            raise DeclarationError(f"{what} must have {n} entries, got {arr.size}")
        arr = arr.copy()
    if np.isnan(arr).any():
        raise DeclarationError(
            f"{what} contains NaN at index {int(np.flatnonzero(np.isnan(arr))[0])}"
        )
    arr[arr >= 1e20] = np.inf
    arr[arr <= -1e20] = -np.inf
    return arr


def single_variable_terms(
    expr: ca.SX, z: ca.SX
) -> tuple[np.ndarray, np.ndarray, np.ndarray, ca.SX]:
    """Split each entry of ``expr`` as ``coef * z[var] + rest`` where that is structural.

    Returns ``(var, coef, n_vars, rest)``: per entry the index of the one variable it depends
    on with a constant coefficient (-1 otherwise), that coefficient (nan where var is -1), the
    number of variables of z it depends on structurally, and ``rest = expr`` at ``z = 0``
    (exact for entries affine in z). Shared by sign-bound detection, side slacks, the
    planner's pair indices and kernel argument selection.
    """
    n = int(expr.numel())
    var = np.full(n, -1, dtype=int)
    coef = np.full(n, np.nan)
    if n == 0:
        return var, coef, np.zeros(0, dtype=int), ca.SX(0, 1)
    jac = ca.jacobian(expr, z)
    sp = jac.sparsity()
    rows = np.array(sp.row(), dtype=int)
    cols = np.array(sp.get_col(), dtype=int)
    counts = np.bincount(rows, minlength=n)
    nz = jac.nonzeros()
    for k, (r, c) in enumerate(zip(rows, cols, strict=True)):
        if counts[r] == 1 and nz[k].is_constant():
            var[r], coef[r] = int(c), float(nz[k])
    rest = ca.substitute(expr, z, ca.DM.zeros(z.numel()))
    return var, coef, counts, rest


class SymbolIndex:
    """Positions of symbols in a symbol vector, by expression: ``index(expr)`` returns the
    position of every entry of ``expr`` (each must be one of the vector's symbols)."""

    def __init__(self, vector: ca.SX, what: str = "vector") -> None:
        self.what = what
        self._pos = {vector[i].name(): i for i in range(int(vector.numel()))}
        self._ids = {i: vector[i] for i in range(int(vector.numel()))}

    def __call__(self, expr: ca.SX) -> np.ndarray:
        e = as_expression_vector(expr, f"{self.what}: index_of argument")
        out = np.empty(int(e.numel()), dtype=int)
        for k in range(out.size):
            ek = e[k]
            i = self._pos.get(ek.name()) if ek.is_symbolic() else None
            if i is None or not ca.is_equal(ek, self._ids[i]):
                raise DeclarationError(f"{self.what}: {ek} is not one of its symbols")
            out[k] = i
        return out


_RESERVED_NAMES = {"null", "jac", "hess"}


def casadi_name(*parts: object) -> str:
    """A valid CasADi Function name from user text (letters, digits, single underscores, starting
    with a letter): ``casadi_name("2d-problem", "scholtes") == "n2d_problem_scholtes"``.

    Only the internal name changes; messages and outputs keep the user's name.
    """
    text = "_".join(str(p) for p in parts)
    text = re.sub(r"[^A-Za-z0-9]+", "_", text)
    text = re.sub(r"_+", "_", text).strip("_")
    if not text or not text[0].isalpha():
        text = "n" + text if text else "unnamed"
    if text in _RESERVED_NAMES:
        text += "_f"
    return text


def bound_violation(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Entrywise distance of x outside [lower, upper] (0 inside; infinite bounds allowed)."""
    return np.maximum(lower - x, 0.0) + np.maximum(x - upper, 0.0)


def finite_vector(value: object, n: int, what: str) -> np.ndarray:
    """`value` as a float (n,) vector of finite numbers, else DeclarationError naming `what`, the
    index and the value."""
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise DeclarationError(f"{what} must be {n} numbers, got {value!r}") from None
    if arr.size != n:
        raise DeclarationError(f"{what} must have {n} entries, got {arr.size}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise DeclarationError(f"{what}[{i}] is {arr[i]} (must be finite)")
    return arr
