"""A self-contained HTML replay of one episode: `write_replay(record, path)`.

The page is one file with no network access and no build step: the record is embedded as the
JSON of `EpisodeRecord.to_dict()` and drawn on a ``<canvas>`` by vanilla JavaScript (template:
``replay.html`` next to this module). It shows walls, the robot (yellow, with its heading), the
humans (grey, numbered by their index in the record), the robot goal (green star), the current
MPC plan (blue) and predicted human paths (green) when the record has them, a clock that is
negative and labelled during the humans' head start, the step's decision time and policy
statistics when recorded, a legend, play/pause, a time slider, a speed choice and toggles for
plans and predictions.

For tests and the console the page exposes ``window.replay``: ``step``, ``setStep(k)``,
``play()``, ``pause()``, ``setSpeed(s)``, ``toCanvas(x, y)`` (world -> canvas CSS pixels) and
``drawn`` (the world coordinates drawn at the current step: ``robot``, ``humans``, ``plan``,
``predictions``, ``time``, ``clock``, ``info``).
"""

from __future__ import annotations

import html
import json
import re
from importlib.resources import files
from pathlib import Path

from crowdnav.sim.record import EpisodeRecord, RecordError

TEMPLATE = "replay.html"


def _checked_record(record: EpisodeRecord | dict) -> EpisodeRecord:
    """The record validated, with the per-step plan and prediction shapes the page draws."""
    if isinstance(record, dict):
        record = EpisodeRecord.from_dict(record)
    elif not isinstance(record, EpisodeRecord):
        raise TypeError(f"record must be an EpisodeRecord or its dict form, got "
                        f"{type(record).__name__}")
    n = record.n_humans
    for k, plan in enumerate(record.plans or []):
        if plan is not None and (plan.ndim != 2 or plan.shape[1] != 2):
            raise RecordError(f"plans[{k}] must be H x 2 robot positions, got shape "
                              f"{plan.shape}")
    for k, pred in enumerate(record.predictions or []):
        if pred is not None and (pred.ndim != 3 or pred.shape[0] != n or pred.shape[2] != 2):
            raise RecordError(f"predictions[{k}] must be N x H x 2 with N = {n} humans, got "
                              f"shape {pred.shape}")
    return record


def _default_title(record: EpisodeRecord) -> str:
    meta = record.meta
    parts = [str(meta[k]) for k in ("policy", "planner", "scenario") if meta.get(k)]
    return "Episode replay" + (": " + ", ".join(parts) if parts else "")


def _script_json(data: dict) -> str:
    """JSON safe inside a <script> element: '<', '>' and '&' as \\u escapes (same value)."""
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def replay_html(record: EpisodeRecord | dict, title: str | None = None) -> str:
    """The replay page of `record` as an HTML string (see the module docstring)."""
    record = _checked_record(record)
    if title is not None and not isinstance(title, str):
        raise TypeError(f"title must be a string or None, got {type(title).__name__}")
    fill = {
        "__TITLE__": html.escape(title if title is not None else _default_title(record)),
        "__DATA__": _script_json(record.to_dict()),
    }
    template = files("crowdnav.viz").joinpath(TEMPLATE).read_text(encoding="utf-8")
    # one pass, so that a title containing "__DATA__" stays text
    return re.sub("__TITLE__|__DATA__", lambda m: fill[m.group(0)], template)


def write_replay(record: EpisodeRecord | dict, path: str | Path,
                 title: str | None = None) -> Path:
    """Write the self-contained HTML replay of `record` (an `EpisodeRecord` or its `to_dict()`
    form) to `path` and return the path. The parent folder is created if needed.

    Raises `RecordError` (a ValueError) naming the key or step for a malformed record.
    """
    text = replay_html(record, title)
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a directory, expected the HTML file to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def embedded_record(page: str) -> dict:
    """The record dict embedded in a replay page (the inverse of the embedding)."""
    match = re.search(r'<script type="application/json" id="episode-data">(.*?)</script>',
                      page, re.S)
    if match is None:
        raise ValueError("not a replay page: no embedded episode data")
    return json.loads(match.group(1))


__all__ = ["embedded_record", "replay_html", "write_replay"]
