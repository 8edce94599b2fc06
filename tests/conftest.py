"""Shared test fixtures: where the read-only `../shared` folder is."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_path() -> Path:
    """The `shared` folder beside the repository (override with SICNAV_SHARED)."""
    return Path(os.environ.get("SICNAV_SHARED", REPO_ROOT.parent / "shared")).resolve()


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    path = shared_path()
    if not path.is_dir():
        pytest.skip(f"../shared not found at {path}; set SICNAV_SHARED to run data tests")
    return path


# Hypothesis: deterministic by default (same examples every run, as CI needs); set
# HYPOTHESIS_PROFILE=explore to draw fresh random examples.
from hypothesis import settings as _hyp_settings  # noqa: E402

_hyp_settings.register_profile("deterministic", derandomize=True, database=None)
_hyp_settings.register_profile("explore", derandomize=False)
_hyp_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
