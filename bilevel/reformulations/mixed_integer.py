"""The mixed-integer strategies: `global`, `big_m` and `sos1`, one reduction CanonicalMPCC ->
`MixedIntegerProgram`.

They apply to MPCCs whose rows g and complementarity sides G, H are affine in the variables z
and whose objective is a convex quadratic in z (coefficients may be any functions of the
parameters p). A bilevel problem is in that class when every lower level has an LP or convex-QP
objective with linear constraints (y-coefficients independent of the upper-level variables)
and the upper level is linear or convex quadratic with linear constraints. Its KKT system is
then necessary and sufficient (linear constraints need no Slater point), so a global optimum of
the MIP is a global optimum of the (optimistic) bilevel problem.

Each pair 0 <= G_i _|_ H_i >= 0 becomes a disjunction solved by a MIP backend
(`bilevel.mixed_integer_solver`): `big_m` (Fortuny-Amat and McCarl) with a binary u_i and
G_i <= M_G u_i, H_i <= M_H (1 - u_i), the M from LP bound tightening at the parameters solved
for; `sos1` with slacks s_G = G_i, s_H = H_i in an SOS1 set (no bound needed, SCIP only);
`global` picks per pair: big-M where both bounds were found, SOS1 elsewhere. The apply step
checks the class and refuses, naming the expression, what is outside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np
import scipy.sparse as sp

from ..errors import DeclarationError, ProblemClassError
from ..mip_backends import MIP_BACKENDS
from ..mpcc import CanonicalMPCC
from ..symbols import casadi_name
from .base import InverseData, PrefixReduction, StrategyOptions, check_ranges

#: How each pair becomes integer terms, per strategy ("auto": big-M where bounded, else SOS1).
FORMULATIONS = {"global": "auto", "big_m": "big_m", "sos1": "sos1"}

_SHOW = 160  # characters of an expression quoted in a refusal


@dataclass
class MixedIntegerOptions(StrategyOptions):
    """Options of the mixed-integer strategies, validated at construction.

    backend: "auto" (HiGHS for MILPs whose pairs all got a big-M, SCIP otherwise), "highs" or
    "scip"; mip_gap: relative gap at which the solver may stop (0: prove optimality);
    bound_margin: derived big-M values are the LP bound times (1 + margin) plus margin, so the
    LP solver's tolerance cannot cut off a feasible point; tightening_rounds: rounds of bound
    tightening (a side found to be 0 on every feasible point fixes its pair, which tightens the
    next round); polish: solve the LP/QP of the found branch (each pair's smaller side fixed at
    0) for exact complementarity; threads and seed of the MIP solver (deterministic by default).
    """

    backend: str = "auto"
    mip_gap: float = 0.0
    bound_margin: float = 1e-6
    tightening_rounds: int = 3
    polish: bool = True
    threads: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.backend not in MIP_BACKENDS:
            raise DeclarationError(
                f"invalid option backend = {self.backend!r} (must be one of {list(MIP_BACKENDS)})")
        check_ranges(self, {
            "mip_gap": (0 <= self.mip_gap < 1, "in [0, 1)"),
            "bound_margin": (0 <= self.bound_margin <= 1, "in [0, 1]"),
            "tightening_rounds": (self.tightening_rounds >= 1, ">= 1"),
            "threads": (self.threads >= 1, ">= 1"),
            "seed": (self.seed >= 0, ">= 0"),
        })


@dataclass
class MIPData:
    """The numbers of a `MixedIntegerProgram` at one parameter value (see its docstring)."""

    Q: np.ndarray
    c: np.ndarray
    c0: float
    A: sp.csr_matrix
    a: np.ndarray
    JG: sp.csr_matrix
    g0: np.ndarray
    JH: sp.csr_matrix
    h0: np.ndarray
    lbz: np.ndarray
    ubz: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray

    @property
    def n_z(self) -> int:
        return int(self.c.size)

    @property
    def n_comp(self) -> int:
        return int(self.g0.size)

    @property
    def quadratic(self) -> bool:
        return bool(np.any(self.Q))

    def sides(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G(z), H(z))."""
        return self.JG @ z + self.g0, self.JH @ z + self.h0


@dataclass
class MixedIntegerProgram:
    """min 0.5 z'Qz + c'z + c0  s.t.  lbg <= A z + a <= ubg,  lbz <= z <= ubz,
    pair i: 0 <= JG_i z + g0_i  _|_  JH_i z + h0_i >= 0; the numbers depend on the parameters
    (`numbers(p)`). `formulation` is the strategy's ("auto", "big_m", "sos1")."""

    source: CanonicalMPCC
    formulation: str
    data: ca.Function  # p -> (Q, c, c0, A, a, JG, g0, JH, h0)
    hessian_is_constant: bool  # Q does not depend on p (then convexity was checked at apply)
    variable_names: tuple[str, ...]
    row_names: tuple[str, ...]
    pair_names: tuple[str, ...]
    name: str = "mpcc"

    @property
    def n_z(self) -> int:
        return int(self.source.z.numel())

    @property
    def n_comp(self) -> int:
        return self.source.n_comp

    def numbers(self, p: np.ndarray) -> MIPData:
        """The data at parameters p; refuses a Hessian that is not PSD there."""
        cm = self.source
        out = self.data(np.asarray(p, dtype=float))
        Q = np.array(out[0], dtype=float)
        Q = 0.5 * (Q + Q.T)
        if not self.hessian_is_constant:
            _check_psd(Q, self, f" at parameters p = {np.round(np.asarray(p, float), 6).tolist()}")
        vec = lambda v: np.array(v, dtype=float).ravel()
        mat = lambda v: sp.csr_matrix(np.array(v, dtype=float))
        return MIPData(Q, vec(out[1]), float(vec(out[2])[0]) if vec(out[2]).size else 0.0,
                       mat(out[3]), vec(out[4]), mat(out[5]), vec(out[6]), mat(out[7]),
                       vec(out[8]), cm.lbz.copy(), cm.ubz.copy(), cm.lbg.copy(), cm.ubg.copy())


def _short(expr: ca.SX) -> str:
    text = str(expr)
    return text if len(text) <= _SHOW else text[:_SHOW] + "..."


def _check_psd(Q: np.ndarray, prog: MixedIntegerProgram, where: str = "") -> None:
    """Refuse a Hessian with a negative eigenvalue, naming the directions' variables."""
    if not Q.size:
        return
    vals, vecs = np.linalg.eigh(Q)
    scale = max(1.0, float(np.max(np.abs(vals))))
    if vals[0] >= -1e-9 * scale:
        return
    v = vecs[:, 0]
    top = np.argsort(-np.abs(v))[:3]
    v = v * np.sign(v[top[0]])  # the largest component positive
    along = " + ".join(f"{v[j]:.3g} {prog.variable_names[j]}" for j in top if abs(v[j]) > 1e-6)
    raise ProblemClassError(
        f"{prog.name}: the objective is not convex{where}: its Hessian has eigenvalue "
        f"{vals[0]:.4g} along {along}; the global strategies need a convex quadratic objective "
        f"(objective: {_short(prog.source.f)})")


def check_class(cm: CanonicalMPCC) -> list[str]:
    """What puts `cm` outside the class of the mixed-integer strategies, one line each."""
    z = cm.z
    problems = []
    if not ca.is_quadratic(cm.f, z):
        problems.append(f"the objective is not quadratic in the variables: {_short(cm.f)}")
    row_names = cm.row_names or tuple(f"g[{i}]" for i in range(int(cm.g.numel())))
    for i in range(int(cm.g.numel())):
        if not ca.is_linear(cm.g[i], z):
            problems.append(f"constraint '{row_names[i]}' is not linear in the variables: "
                            f"{_short(cm.g[i])}")
    pair_names = cm.pair_names or tuple(f"pair[{i}]" for i in range(cm.n_comp))
    for i in range(cm.n_comp):
        for side, expr in (("G", cm.G[i]), ("H", cm.H[i])):
            if not ca.is_linear(expr, z):
                problems.append(f"complementarity pair '{pair_names[i]}' has a side {side} that "
                                f"is not linear in the variables: {_short(expr)}")
    return problems


def mixed_integer_program(cm: CanonicalMPCC, formulation: str) -> MixedIntegerProgram:
    """The MIP template of `cm`, or ProblemClassError naming what is outside the class."""
    name = cm.source.name
    problems = check_class(cm)
    if problems:
        more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
        raise ProblemClassError(
            f"{name}: outside the class of the global strategies (linear constraints and "
            "complementarity sides, convex quadratic objective): " + "; ".join(problems[:3])
            + more)
    z, p = cm.z, cm.p
    n_z = int(z.numel())
    zero = ca.DM.zeros(n_z)
    Q = ca.hessian(cm.f, z)[0] if n_z else ca.SX(0, 0)
    exprs = [Q, ca.gradient(cm.f, z), cm.f, ca.jacobian(cm.g, z), cm.g, ca.jacobian(cm.G, z),
             cm.G, ca.jacobian(cm.H, z), cm.H]
    at_zero = ca.Function("at_zero", [z, p], exprs)(zero, p)
    data = ca.Function(casadi_name(name, "mip_data"), [p], list(at_zero))
    constant = not ca.depends_on(Q, p) if n_z and p.numel() else True
    prog = MixedIntegerProgram(
        source=cm, formulation=formulation, data=data, hessian_is_constant=constant,
        variable_names=tuple(z[j].name() for j in range(n_z)),
        row_names=cm.row_names or tuple(f"g[{i}]" for i in range(int(cm.g.numel()))),
        pair_names=cm.pair_names or tuple(f"pair[{i}]" for i in range(cm.n_comp)),
        name=name,
    )
    if constant and n_z:
        Qn = np.array(data(np.zeros(int(p.numel())))[0], dtype=float)
        _check_psd(0.5 * (Qn + Qn.T), prog)
    return prog


@dataclass
class MixedInteger(PrefixReduction):
    """CanonicalMPCC -> MixedIntegerProgram (see the module docstring); the MIP's continuous
    variables are z itself, so `lift` is the identity and `invert` a truncation."""

    name: ClassVar[str] = "global"
    description: ClassVar[str] = (
        "global optimum by a MIP: big-M where LP bound tightening bounds a pair, SOS1 elsewhere "
        "(HiGHS or SCIP); linear constraints, convex quadratic objective")
    global_optimal: ClassVar[bool] = True
    options: MixedIntegerOptions = field(default_factory=MixedIntegerOptions)

    @property
    def formulation(self) -> str:
        return FORMULATIONS[self.name]

    def apply(self, cm: CanonicalMPCC) -> tuple[MixedIntegerProgram, InverseData]:
        prog = mixed_integer_program(cm, self.formulation)
        return prog, InverseData(int(cm.z.numel()), int(cm.g.numel()), cm, prog)

    def lift(self, z: np.ndarray, p: np.ndarray | None, inverse: InverseData) -> np.ndarray:
        return np.asarray(z, dtype=float).ravel()


@dataclass
class BigM(MixedInteger):
    name: ClassVar[str] = "big_m"
    description: ClassVar[str] = (
        "global optimum by a MIP with big-M (Fortuny-Amat) pairs, M from LP bound tightening; "
        "HiGHS for MILPs, SCIP for MIQPs")


@dataclass
class SOS1(MixedInteger):
    name: ClassVar[str] = "sos1"
    description: ClassVar[str] = (
        "global optimum by a MIP with SOS1 pairs (no bounds needed), SCIP")
