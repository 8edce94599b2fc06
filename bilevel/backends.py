"""NLP and QP backends: CasADi nlpsol / conic factories with solver profiles.

`build_nlp_solver` builds one nlpsol for a `RelaxedNLP` (kernels assembled per kernel, see
`bilevel.kernels`); `IPOPT_PROFILES` name how IPOPT instances are set up along a homotopy;
`build_qp_solver` is the conic counterpart for QP subproblems.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from typing import Any

import casadi as ca

from .errors import OptionError, UnknownStrategyError
from .kernels import KernelRows, check_kernel_rows, structured_derivatives
from .reformulations.base import RelaxedNLP
from .symbols import casadi_name

log = logging.getLogger(__name__)

NLP_BACKENDS = ("ipopt", "sqpmethod", "fatrop")

_DEFAULT_NLP_OPTIONS: dict[str, dict[str, Any]] = {
    "ipopt": {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": 3000,
        "ipopt.tol": 1e-9,
        "ipopt.acceptable_tol": 1e-7,
    },
    "sqpmethod": {
        "print_time": False,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
        "convexify_strategy": "regularize",
        "max_iter": 200,
        "error_on_fail": False,
    },
    "fatrop": {
        "print_time": False,
        "structure_detection": "none",
        "fatrop.print_level": 0,
    },
}


# IPOPT options for the homotopy steps after the first: start from the previous primal-dual point
# (warm_start_init_point) with a small barrier parameter, and do not push it back into the
# interior. With the defaults (mu_init = 0.1) each step re-centres the point and IPOPT spends
# thousands of iterations walking back to the active set of the previous step.
WARM_IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-4,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}

# IPOPT options of the exact branch NLP (`bilevel.active_set`): it starts at the homotopy's answer,
# so keep that point (small barrier, no push into the interior). With the defaults IPOPT
# re-centres and can slide along a degenerate branch to a far-away infimum (MPECLib dempe:
# 28.25 at a multiplier of 1e8 instead of the attained 31.25).
BRANCH_IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.mu_init": 1e-4,
    "ipopt.bound_push": 1e-9,
    "ipopt.bound_frac": 1e-9,
}

# How the IPOPT instances are set up along the homotopy (`MPCCSolver(..., ipopt_profile=...)`):
#   "default": one solver with the backend defaults for every step (the original behaviour);
#   "warm":    the first step with the defaults, later steps with WARM_IPOPT_OPTIONS;
#   "warm_all": every step, the first included, with WARM_IPOPT_OPTIONS (small mu_init from w0).
IPOPT_PROFILES = ("default", "warm", "warm_all")


def build_nlp_solver(
    nlp: RelaxedNLP,
    backend: str = "ipopt",
    options: dict[str, Any] | None = None,
    name: str = "bilevel_nlp",
    *,
    kernels: Sequence[KernelRows] | None = None,
    compile_kernels: bool = False,
    kernel_cache: str | None = None,
) -> ca.Function:
    """A CasADi nlpsol for `nlp` with the backend defaults overridden by `options`.

    With kernels (default `nlp.kernels`; pass ``()`` to ignore them) and IPOPT, the constraint
    Jacobian and Lagrangian Hessian are assembled per kernel instead of by flat expansion; their
    rows are checked first. `compile_kernels` compiles the kernels' derivatives to C (cached
    under `kernel_cache`); when that fails (no gcc) the same problem runs in CasADi's VM, with
    a warning.
    """
    kernels = tuple(nlp.kernels if kernels is None else kernels)
    if backend not in NLP_BACKENDS:
        raise UnknownStrategyError(
            f"unknown NLP backend {backend!r}; available: {list(NLP_BACKENDS)}"
        )
    opts = dict(_DEFAULT_NLP_OPTIONS[backend])
    user = dict(options or {})
    if not ca.has_nlpsol(backend):
        raise OptionError(f"NLP backend {backend!r} is not available in this CasADi build")
    qpsol = user.get("qpsol")
    if backend == "sqpmethod" and qpsol is not None and not (
        isinstance(qpsol, str) and ca.has_conic(qpsol)
    ):
        known = [q for q in QP_BACKENDS if ca.has_conic(q)]
        raise OptionError(
            f"nlp option qpsol = {qpsol!r} is not a CasADi QP solver available here; "
            f"available: {known}"
        )
    name = casadi_name(name)
    if backend == "sqpmethod" and user.get("qpsol", "qrqp") != "qrqp":
        opts.pop("qpsol_options")  # the defaults are qrqp's; other QP solvers take their own
    if backend == "fatrop":
        # fatrop must know which rows are equalities (its structure detection relies on it)
        opts["equality"] = [bool(lo == hi) for lo, hi in zip(nlp.lbg, nlp.ubg, strict=True)]
    for key, value in user.items():
        if isinstance(value, dict) and isinstance(opts.get(key), dict):
            opts[key] = {**opts[key], **value}
        else:
            opts[key] = value
    if kernels and backend == "ipopt":
        check_kernel_rows(kernels, nlp.x, nlp.p, nlp.g, name)
        st = kernel_derivatives(nlp, kernels, compile_kernels, kernel_cache, name)
        return _nlpsol(name, backend, st.problem, {**opts, **st.options()}, user)
    problem = {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}
    return _nlpsol(name, backend, problem, opts, user)


def kernel_derivatives(nlp: RelaxedNLP, kernels: Sequence[KernelRows], compile_kernels: bool,
                       kernel_cache: str | None, name: str):
    """`structured_derivatives` of `nlp`, compiled when asked (without gcc in CasADi's VM,
    with a warning: `bilevel.kernels.compiled_or_vm`)."""
    return structured_derivatives(nlp.x, nlp.p, nlp.f, nlp.g, list(kernels),
                                  compile=compile_kernels, cache_dir=kernel_cache, name=name)


def _nlpsol(name: str, backend: str, problem: dict, opts: dict, user: dict) -> ca.Function:
    """ca.nlpsol, with CasADi's errors about options turned into one readable line."""
    try:
        return ca.nlpsol(name, backend, problem, opts)
    except RuntimeError as exc:
        raise OptionError(
            f"NLP backend {backend!r} rejected the options {user}: {casadi_error_text(exc)}"
        ) from exc


def casadi_error_text(exc: Exception) -> str:
    """The informative part of a CasADi error message, on one line."""
    keep = []
    for line in str(exc).splitlines():
        line = re.sub(r"^.*?\.(?:cpp|hpp):\d+: ", "", line.strip())
        if not line or line.startswith((">", "Error calling", "Did you mean", "Use print_options")):
            continue
        keep.append(line)
    text = " ".join(keep) or str(exc).strip().splitlines()[-1]
    return text[:300]


QP_BACKENDS = ("qrqp", "osqp", "qpoases", "proxqp", "hpipm", "clarabel", "highs", "daqp",
               "ipqp")


def build_qp_solver(
    h: ca.Sparsity, a: ca.Sparsity, backend: str = "qrqp", options: dict[str, Any] | None = None,
    name: str = "bilevel_qp",
) -> ca.Function:
    """A CasADi conic solver for QPs with Hessian sparsity `h` and constraint sparsity `a`."""
    if backend not in QP_BACKENDS:
        raise UnknownStrategyError(
            f"unknown QP backend {backend!r}; available: {list(QP_BACKENDS)}"
        )
    opts = {"error_on_fail": False, **(options or {})}
    return ca.conic(casadi_name(name), backend, {"h": h, "a": a}, opts)


def solver_stats(solver: ca.Function) -> tuple[bool, int, str]:
    """(success, iterations, return status) of the last call of an nlpsol."""
    st = solver.stats()
    return bool(st.get("success", False)), int(st.get("iter_count", 0)), str(
        st.get("return_status", ""))
