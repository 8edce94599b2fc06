"""Where crowdnav finds data that lives outside the package (the read-only `shared` folder)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def shared_dir() -> Path:
    """Return the `shared` data folder: $SICNAV_SHARED, else `../shared` beside the repository.

    Raises FileNotFoundError naming the path that was tried.
    """
    path = Path(os.environ.get("SICNAV_SHARED", REPO_ROOT.parent / "shared")).resolve()
    if not path.is_dir():
        raise FileNotFoundError(
            f"shared data folder not found at {path}; set SICNAV_SHARED to its location"
        )
    return path
