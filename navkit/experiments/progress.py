"""Progress of long runs: a bar with the rate and the time left on a terminal, a line every
few seconds otherwise (a log file, a CI job).

The estimate counts only the work done by this run: units resumed from a run folder are
shown as done but do not make the rate look faster than it is. It is measured from the
first unit this run finishes on, not from the start: that unit bears the start-up (worker
processes, a Dask cluster, imports), and with several workers the others finish in the
same burst, so a rate taken from it is far off either way. Until
:data:`ETA_AFTER_UNITS` more units have finished over at least :data:`ETA_AFTER_S`,
the time left reads ``ETA estimating...``. Inside a unit, an episode
that runs long shows how far into it it is (:meth:`Progress.episode`): where the episodes
run in this process (one job), and in the worker processes of a local pool, which post
their ticks on a :class:`TickBoard` in shared memory; not on Dask, whose ticks do not
reach this process.
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

#: Seconds between two lines when the stream is not a terminal.
LINE_EVERY_S = 5.0
#: Seconds between two redraws of the bar on a terminal.
REDRAW_EVERY_S = 0.1
#: Seconds an episode runs before the status says how far into it it is.
EPISODE_SHOWN_AFTER_S = 2.0
#: Units finished after this run's first one before the rate and the time left are shown.
ETA_AFTER_UNITS = 3
#: Seconds [of the clock] after this run's first unit before the rate and the time left are shown.
ETA_AFTER_S = 5.0


def format_duration(seconds: float) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"2 h 07 min"``."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    if seconds < 3600:
        return f"{int(seconds // 60)} min {int(seconds % 60):02d} s"
    return f"{int(seconds // 3600)} h {int(seconds % 3600 // 60):02d} min"


def _rate_text(rate: float) -> str:
    """A rate [units/s] as the status shows it: ``"1.31/s"``, ``"42/s"``."""
    return f"{rate:.2f}/s" if rate < 10 else f"{rate:.0f}/s"


class Progress:
    """A progress display for ``total`` units (``unit``: "trials", "episodes").

    Call it with ``(done, total)`` as units finish. ``clock`` [s] is injectable for tests.
    On a terminal the bar is redrawn in place, at most every :data:`REDRAW_EVERY_S`
    seconds; otherwise a line is written at most every :data:`LINE_EVERY_S` seconds. The
    last unit is always shown, unless the whole took less than ``silent_for_s`` [s]:
    nothing is shown before then, so quick work says nothing. Calling it for every tick of
    a long loop costs little. :meth:`episode`, called after every tick of the episode
    running now, adds how far into it it is once it has run for :data:`EPISODE_SHOWN_AFTER_S`.
    """

    def __init__(
        self,
        unit: str = "trials",
        stream: TextIO | Any = None,
        clock: Callable[[], float] = time.monotonic,
        silent_for_s: float = 0.0,
    ) -> None:
        self.unit = unit
        self.silent_for_s = silent_for_s
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.interactive = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._start_time = clock()
        self._start_done: int | None = None
        self._first_unit: tuple[float, int] | None = None  # (when [s of clock], done) at this run's first unit
        self._last_line = -float("inf")
        self._units: tuple[int, int] | None = None  # the latest (done, total)
        self._episode: tuple[str, float] | None = None  # what runs now, and since when [s of clock]
        self._episode_ticks = (0, 0)

    def text(self, done: int, total: int) -> str:
        """The status: ``done/total unit``, then the rate and the time left once they can be
        estimated (``ETA estimating...`` before), or at the end the whole's rate and time."""
        now = self.clock()
        self._count(now, done)
        elapsed = now - self._start_time
        ran = done - (self._start_done or 0)
        parts = [f"{done}/{total} {self.unit}"]
        if done >= total and ran > 0 and elapsed > 0:  # the whole: its rate and how long it took
            parts += [_rate_text(ran / elapsed), f"in {format_duration(elapsed)}"]
        elif ran > 0:
            rate = self._rate(now, done)
            parts += (
                ["ETA estimating..."]
                if rate is None
                else [_rate_text(rate), f"ETA {format_duration((total - done) / rate)}"]
            )
        return "  ".join(parts + self._episode_part())

    def _count(self, now: float, done: int) -> None:
        """Note ``done`` units at ``now`` [s of clock]: the first call's are what was done
        before this run; the first call with more is this run's first unit."""
        if self._start_done is None:
            self._start_done = done
        elif self._first_unit is None and done > self._start_done:
            self._first_unit = (now, done)

    def _rate(self, now: float, done: int) -> float | None:
        """Units per second [1/s] since this run's first unit finished, once
        :data:`ETA_AFTER_UNITS` more have finished over at least :data:`ETA_AFTER_S`; else None."""
        if self._first_unit is None:
            return None
        since, then = now - self._first_unit[0], done - self._first_unit[1]
        if then < ETA_AFTER_UNITS or since < ETA_AFTER_S:
            return None
        return then / since

    def _episode_part(self) -> list[str]:
        """``["trial 3, enhanced: tick 120/1200"]`` once the episode running now has run for
        :data:`EPISODE_SHOWN_AFTER_S`, else nothing."""
        if self._episode is None or self.clock() - self._episode[1] < EPISODE_SHOWN_AFTER_S:
            return []
        ticks, total = self._episode_ticks
        return [f"{self._episode[0]}: tick {ticks}/{total}"]

    def episode(self, what: str, ticks: int, total: int) -> None:
        """After each tick of the episode running now: ``what`` names it (``"trial 3,
        enhanced"``), ``ticks`` of ``total`` (its time limit's) have run. A new ``what``, or
        fewer ticks than before, is a new episode. Shown with the units' status, as often."""
        now = self.clock()
        if self._episode is None or self._episode[0] != what or ticks < self._episode_ticks[0]:
            self._episode = (what, now)
        self._episode_ticks = (ticks, total)
        if now - self._episode[1] < EPISODE_SHOWN_AFTER_S or now - self._last_line < self._interval():
            return
        self._last_line = now
        if self._units is None:  # no unit reported yet: the episode alone
            self._write(0, 0, "  ".join(self._episode_part()), last=False)
        else:
            self._write(*self._units, self.text(*self._units), last=False)

    def _interval(self) -> float:
        return REDRAW_EVERY_S if self.interactive else LINE_EVERY_S

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        self._count(now, done)
        self._units = (done, total)
        self._episode = None  # a unit ended: so did the episode in it
        if now - self._start_time < self.silent_for_s:
            return
        if done < total and now - self._last_line < self._interval():
            return
        self._last_line = now
        self._write(done, total, self.text(done, total), last=done >= total)

    def _write(self, done: int, total: int, status: str, last: bool) -> None:
        if self.interactive:
            filled = int(30 * done / total) if total else (30 if last else 0)
            self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {status}\033[K")
            if last:
                self.stream.write("\n")
            self.stream.flush()
            return
        self.stream.write(status + "\n")
        self.stream.flush()


#: Bytes of an episode's description (``"trial 3, enhanced"``) a worker posts on a board.
BOARD_TEXT_BYTES = 160


class TickBoard:
    """How far into its episode each worker process of a local pool is, for the parent's
    progress line: one slot per worker in shared memory, posted after every tick with
    (what runs, ticks run, the time limit's ticks) and cleared when the episode ends. Made
    in the parent before the pool; each worker claims a slot as it starts
    (:func:`board_worker_init` in ``navkit.experiments.compare``).

    No lock is shared: a worker killed while it posts (SIGTERM, SIGKILL, the OOM killer)
    must never leave one taken, which would stop the parent. Each slot has one writer,
    which makes a slot's sequence number odd while it writes and even when done; a reader
    skips a slot being written or written to while it read (a seqlock)."""

    def __init__(self, slots: int) -> None:

        self.slots = slots
        self._text = multiprocessing.Array("c", slots * BOARD_TEXT_BYTES, lock=False)
        # Per slot: ticks run (-1: no episode), the time limit's ticks, when it began [s, monotonic].
        self._numbers = multiprocessing.Array("d", [-1.0, 0.0, 0.0] * slots, lock=False)
        self._sequence = multiprocessing.Array("q", slots, lock=False)
        self._claimed = multiprocessing.Value("i", 0)  # its own lock, held only while a worker starts

    def claim(self) -> int | None:
        """A slot for the calling worker, taken in turn (a restarted pool's workers reuse
        them); None if the claim cannot be made within a second (the worker then posts nothing)."""
        lock = self._claimed.get_lock()
        if not lock.acquire(timeout=1.0):
            return None
        try:
            slot = self._claimed.value % self.slots
            self._claimed.value += 1
        finally:
            lock.release()
        return slot

    def post(self, slot: int, what: str, ticks: int, total: int) -> None:
        """``ticks`` of ``total`` have run of the episode ``what`` in the worker of ``slot``."""
        text = what.encode()[:BOARD_TEXT_BYTES].ljust(BOARD_TEXT_BYTES, b"\0")
        start = slot * BOARD_TEXT_BYTES
        numbers = self._numbers
        new = numbers[3 * slot] < 0 or ticks < numbers[3 * slot] or self._text[start : start + BOARD_TEXT_BYTES] != text
        self._sequence[slot] += 1  # odd: being written
        if new:
            numbers[3 * slot + 2] = time.monotonic()
        self._text[start : start + BOARD_TEXT_BYTES] = text
        numbers[3 * slot], numbers[3 * slot + 1] = ticks, total
        self._sequence[slot] += 1  # even: whole

    def clear(self, slot: int | None = None) -> None:
        """The episode in the worker of ``slot`` has ended (None: every slot, before a pool
        starts, so that no worker that has gone is shown)."""
        for s in range(self.slots) if slot is None else (slot,):
            self._sequence[s] += 1
            self._numbers[3 * s] = -1.0
            self._sequence[s] += 1
            if slot is None and self._sequence[s] % 2:
                self._sequence[s] += 1  # a worker killed while it wrote left it odd

    def longest(self) -> tuple[str, int, int] | None:
        """(what, ticks, total) of the episode that has run longest of those running now, or
        None when no worker is inside one (a slot being written is passed over)."""
        best = None
        for slot in range(self.slots):
            before = self._sequence[slot]
            if before % 2:
                continue
            ticks, total, began = self._numbers[3 * slot : 3 * slot + 3]
            text = bytes(self._text[slot * BOARD_TEXT_BYTES : (slot + 1) * BOARD_TEXT_BYTES])
            if self._sequence[slot] != before or ticks < 0:
                continue
            if best is None or began < best[0]:
                best = (began, text.rstrip(b"\0").decode(errors="replace"), int(ticks), int(total))
        return None if best is None else best[1:]


class TickPoster:
    """A worker's slot on its pool's :class:`TickBoard`: call it as
    :meth:`Progress.episode` is called, and :meth:`clear` it when the episode ends."""

    def __init__(self, board: TickBoard, slot: int) -> None:
        self.board, self.slot = board, slot

    def __call__(self, what: str, ticks: int, total: int) -> None:
        self.board.post(self.slot, what, ticks, total)

    def clear(self) -> None:
        self.board.clear(self.slot)


_POSTER: TickPoster | None = None


def set_worker_board(board: TickBoard) -> None:
    """In a pool's worker process as it starts: claim a slot of ``board`` (none, if it cannot)."""
    global _POSTER
    slot = board.claim()
    _POSTER = None if slot is None else TickPoster(board, slot)


def worker_ticks() -> TickPoster | None:
    """This worker process's slot on its pool's board, or None (not a pool's worker, or a
    pool without a board)."""
    return _POSTER
