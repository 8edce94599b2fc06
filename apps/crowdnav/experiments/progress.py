"""A progress line for long runs: episodes done, rate and ETA (one line rewritten on a
terminal, a line every few seconds otherwise)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    seconds = int(max(seconds, 0))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


class ProgressLine:
    """Call as ``progress(done, total, errors)``; the rate and ETA count only the episodes
    run by this process (not those skipped as already stored)."""

    def __init__(self, label: str = "episodes", stream: TextIO | None = None,
                 every: float = 5.0) -> None:
        self.label = label
        self.stream = stream or sys.stderr
        self.every = every
        self._t0 = time.perf_counter()
        self._start: int | None = None
        self._last = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: int, total: int, errors: int) -> None:
        now = time.perf_counter()
        if self._start is None:
            self._start, self._t0 = done, now
        ran = done - self._start
        elapsed = now - self._t0
        rate = ran / elapsed if elapsed > 0 and ran else 0.0
        eta = (total - done) / rate if rate else float("nan")
        end = done >= total
        if not (self._tty or end or now - self._last >= self.every or ran == 0):
            return
        self._last = now
        text = (f"[{done}/{total} {self.label}] {100.0 * done / max(total, 1):5.1f}%  "
                f"{rate:.2f}/s  elapsed {_clock(elapsed)}  "
                f"ETA {_clock(eta) if eta == eta else '-'}  errors {errors}")
        if self._tty:
            self.stream.write("\r" + text + ("\n" if end else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
