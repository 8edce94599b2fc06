"""The README's ORCA example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[3]


def test_readme_orca_snippet_runs(capsys) -> None:
    text = (REPO / "README.md").read_text()
    section = text[text.index("## ORCA\n"):]
    section = section[: section.find("\n## ", 1) if "\n## " in section[1:] else None]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    v, r = namespace["v"], namespace["r"]
    n = len(namespace["pos"])
    assert v.shape == (n, 2) and np.all(np.isfinite(v))
    assert r.velocities.shape == (n, 2) and r.converged.all()
    # both agents are within each other's neighbour range: the relaxation is exercised
    # and the relaxed answer is close to exact ORCA (error O(1/M), M = 1e6)
    np.testing.assert_allclose(r.velocities, v, atol=1e-4)
    assert capsys.readouterr().out
