"""The documentation site builds with `mkdocs build --strict` (broken links, anchors, nav
entries and docstrings griffe cannot read are errors), and every page is in the nav."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _mkdocs() -> list[str]:
    pytest.importorskip("mkdocs", reason="mkdocs is not installed (pip install -e '.[docs]')")
    pytest.importorskip("material", reason="mkdocs-material is not installed")
    pytest.importorskip("mkdocstrings_handlers.python", reason="mkdocstrings[python] is not "
                        "installed")
    return [sys.executable, "-m", "mkdocs"]


def test_site_builds_strictly(tmp_path):
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run([*_mkdocs(), "build", "--strict", "--site-dir", str(site)], cwd=REPO,
                         capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 0, run.stderr[-4000:]
    assert "WARNING" not in run.stderr, run.stderr[-4000:]
    for page in ("index.html", "getting-started/index.html", "bilevel/index.html",
                 "api/bilevel/index.html", "api/crowdnav-sim/index.html"):
        assert (site / page).is_file(), page
    # the API pages were generated from docstrings, not left empty
    api = (site / "api" / "bilevel" / "index.html").read_text()
    assert 'id="bilevel.ConvexLowerLevel"' in api and 'id="bilevel.solve"' in api
    sim = (site / "api" / "crowdnav-sim" / "index.html").read_text()
    assert 'id="crowdnav.sim.EpisodeRecord"' in sim


def test_every_docs_page_is_in_the_nav():
    yaml = pytest.importorskip("yaml")
    config = yaml.safe_load((REPO / "mkdocs.yml").read_text())

    def pages(entry):
        if isinstance(entry, str):
            yield entry
        elif isinstance(entry, dict):
            for value in entry.values():
                yield from pages(value)
        else:
            for item in entry:
                yield from pages(item)

    in_nav = set(pages(config["nav"]))
    on_disk = {str(p.relative_to(REPO / "docs")) for p in (REPO / "docs").rglob("*.md")}
    assert on_disk - in_nav == set(), "pages missing from mkdocs.yml's nav"
    assert in_nav - on_disk == set(), "nav entries without a page"
