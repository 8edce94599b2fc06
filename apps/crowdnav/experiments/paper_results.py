"""The paper's Tables I and II (SICNav, T-RO: 500 doorway test scenarios per N), as data, so our
tables can be printed next to them: (sim, N, policy) -> (success rate, average navigation time
(s), collision frequency, frozen frequency)."""

from __future__ import annotations

PAPER_TABLES: dict[tuple[str, int, str], tuple[float, float, float, float]] = {
    # Table I: ORCA humans
    ("orca", 3, "sicnav-p"): (1.00, 4.24, 0.00, 0.01),
    ("orca", 3, "sicnav-np"): (1.00, 4.37, 0.00, 0.01),
    ("orca", 3, "mpc-cvmm"): (0.98, 7.06, 0.01, 0.05),
    ("orca", 3, "orca"): (1.00, 10.26, 0.01, 0.07),
    ("orca", 3, "sarl"): (0.73, 27.21, 0.01, 0.26),
    ("orca", 3, "rgl"): (0.95, 8.20, 0.01, 0.06),
    ("orca", 3, "dwa"): (0.57, 52.09, 0.01, 0.55),
    ("orca", 5, "sicnav-p"): (1.00, 6.35, 0.01, 0.03),
    ("orca", 5, "sicnav-np"): (1.00, 6.27, 0.01, 0.02),
    ("orca", 5, "mpc-cvmm"): (1.00, 7.47, 0.05, 0.07),
    ("orca", 5, "orca"): (1.00, 14.98, 0.02, 0.09),
    ("orca", 5, "sarl"): (0.97, 6.45, 0.05, 0.04),
    ("orca", 5, "rgl"): (0.50, 46.86, 0.03, 0.48),
    ("orca", 5, "dwa"): (0.68, 48.45, 0.03, 0.50),
    # Table II: SFM humans
    ("sfm", 3, "sicnav-p"): (1.00, 4.84, 0.01, 0.01),
    ("sfm", 3, "sicnav-np"): (1.00, 4.81, 0.01, 0.01),
    ("sfm", 3, "mpc-cvmm"): (0.99, 6.25, 0.02, 0.03),
    ("sfm", 3, "orca"): (1.00, 6.10, 0.01, 0.01),
    ("sfm", 3, "sarl"): (0.64, 34.82, 0.02, 0.36),
    ("sfm", 3, "rgl"): (0.95, 7.49, 0.02, 0.05),
    ("sfm", 3, "dwa"): (0.96, 16.66, 0.00, 0.10),
    ("sfm", 5, "sicnav-p"): (1.00, 5.42, 0.03, 0.02),
    ("sfm", 5, "sicnav-np"): (1.00, 5.14, 0.02, 0.01),
    ("sfm", 5, "mpc-cvmm"): (0.98, 7.30, 0.05, 0.05),
    ("sfm", 5, "orca"): (1.00, 7.83, 0.03, 0.02),
    ("sfm", 5, "sarl"): (0.92, 10.27, 0.03, 0.08),
    ("sfm", 5, "rgl"): (0.17, 75.56, 0.01, 0.80),
    ("sfm", 5, "dwa"): (0.95, 20.78, 0.01, 0.14),
}
"""Only the doorway family: the paper has no head-on experiments."""
