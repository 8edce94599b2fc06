"""bilevel: bilevel optimisation with convex lower levels, on CasADi.

Declare a parametric convex lower level (`ConvexLowerLevel`), attach any number of instances to an
upper level (`BilevelProblem.add_lower_level`), and `solve` the KKT-reformulated MPCC with a
strategy (direct, scholtes, penalty, fischer_burmeister) on a CasADi NLP backend. Results carry
certificates that re-solve each lower level independently.
"""

from . import registry
from .bilevel_solver import BilevelResult, BilevelSolver, solve
from .errors import (
    BilevelError,
    DeclarationError,
    MPCCFormatError,
    NonConvexError,
    QualificationWarning,
    UnknownStrategyError,
)
from .kkt import KKTSystem, derive_kkt
from .lower_level import ConvexLowerLevel
from .mpcc import MPCC, PairKind
from .problem import BilevelProblem, LowerLevelHandle
from .qualification import QualificationReport, check_licq, check_lower_level, check_slater
from .reformulations import STRATEGIES, HomotopyOptions, make_strategy
from .solve import MPCCResult, MPCCSolver, solve_mpcc
from .verify import Certificate, certify_lower_level

__all__ = [
    "MPCC",
    "STRATEGIES",
    "BilevelError",
    "BilevelProblem",
    "BilevelResult",
    "BilevelSolver",
    "Certificate",
    "ConvexLowerLevel",
    "DeclarationError",
    "HomotopyOptions",
    "KKTSystem",
    "LowerLevelHandle",
    "MPCCFormatError",
    "MPCCResult",
    "MPCCSolver",
    "NonConvexError",
    "PairKind",
    "QualificationReport",
    "QualificationWarning",
    "UnknownStrategyError",
    "certify_lower_level",
    "check_licq",
    "check_lower_level",
    "check_slater",
    "derive_kkt",
    "make_strategy",
    "registry",
    "solve",
    "solve_mpcc",
]
