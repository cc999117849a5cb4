"""Progress of long runs: a bar with the rate and the time left on a terminal, a line every
few seconds otherwise (a log file, a CI job).

The estimate counts only the work done by this run: units resumed from a run folder are
shown as done but do not make the rate look faster than it is.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, TextIO

#: Seconds between two lines when the stream is not a terminal.
LINE_EVERY_S = 5.0
#: Seconds between two redraws of the bar on a terminal.
REDRAW_EVERY_S = 0.1


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"2 h 07 min"``."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"


class Progress:
    """A progress display for ``total`` units (``unit``: "trials", "episodes").

    Call it with ``(done, total)`` as units finish. ``clock`` [s] is injectable for tests.
    On a terminal the bar is redrawn in place, at most every :data:`REDRAW_EVERY_S`
    seconds; otherwise a line is written at most every :data:`LINE_EVERY_S` seconds. The
    last unit is always shown, unless the whole took less than ``silent_for_s`` [s]:
    nothing is shown before then, so quick work says nothing. Calling it for every tick of
    a long loop costs little.
    """

    def __init__(
        self, unit: str = "trials", stream: TextIO | Any = None, clock: Callable[[], float] = time.monotonic,
        silent_for_s: float = 0.0,
    ) -> None:
        self.unit = unit
        self.silent_for_s = silent_for_s
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.interactive = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._start_time = clock()
        self._start_done: int | None = None
        self._last_line = -float("inf")

    def text(self, done: int, total: int) -> str:
        """The status: ``done/total unit``, the rate and the time left once both are known."""
        if self._start_done is None:
            self._start_done = done  # the first call: what was done before this run
        elapsed = self.clock() - self._start_time
        ran = done - self._start_done
        parts = [f"{done}/{total} {self.unit}"]
        if ran > 0 and elapsed > 0:
            rate = ran / elapsed
            parts.append(f"{rate:.2f}/s" if rate < 10 else f"{rate:.0f}/s")
            if done < total:
                parts.append(f"ETA {format_duration((total - done) / rate)}")
            else:
                parts.append(f"in {format_duration(elapsed)}")
        return "  ".join(parts)

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        if self._start_done is None:
            self.text(done, total)  # the first call: remember what was done before this run
        if now - self._start_time < self.silent_for_s:
            return
        if done < total and now - self._last_line < (REDRAW_EVERY_S if self.interactive else LINE_EVERY_S):
            return
        self._last_line = now
        status = self.text(done, total)
        if self.interactive:
            filled = int(30 * done / total) if total else 30
            self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {status}\033[K")
            if done >= total:
                self.stream.write("\n")
            self.stream.flush()
            return
        self.stream.write(status + "\n")
        self.stream.flush()
