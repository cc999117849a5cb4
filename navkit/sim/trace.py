"""What an episode keeps of its ticks: the trace of poses, commands and obstacles (in
memory or spilled to disk), and the planning times, summed exactly.
"""

from __future__ import annotations

import math
import tempfile
import weakref
from typing import Any

import numpy as np
from numpy.typing import NDArray

TRACE_FIELDS = (
    "time_s",
    "robot",
    "command",
    "braking",
    "fallback",
    "admissible",
    "true_positions",
    "observed_positions",
    "predicted_positions",
    "nearest_surface_m",
)
"""The per-tick arrays of an :class:`EpisodeTrace`, in the order of docs/formats.md."""


class EpisodeTrace:
    """Per-tick record of an episode (see docs/formats.md). T ticks, M obstacles, H steps.

    time_s (T,); robot (T, 5) x, y, theta, v, omega at the start of each tick;
    command (T, 2); braking (T,) bool; fallback (T,) str, "" or the fallback that ran
    ("escape", "brake", "manoeuvre"); admissible (T,) candidates admissible;
    true_positions (T, M, 2) NaN where absent; observed_positions (T, M, 2) NaN where
    not observed; predicted_positions (T, M, H, 2) NaN where not predicted;
    nearest_surface_m (T,) least surface distance during the tick; final robot pose
    ``final_robot`` (5,); obstacle_ids (M,) and obstacle_radii (M,) [m].

    The ticks are not kept in memory: each is one fixed-size row (:attr:`row_bytes`),
    appended through a fixed write buffer to an anonymous temporary file
    (``tempfile.TemporaryFile``, in ``TMPDIR``), which is deleted by :meth:`close` or when
    the trace is garbage-collected. So an episode's memory stays flat however long it runs,
    and the file grows by ``row_bytes`` per tick (docs/memory.md). :meth:`arrays` and the
    per-tick attributes (``trace.robot``, ...) map the file back (``numpy.memmap``,
    copy-on-write: writable, with changes private to that call's arrays).
    """

    def __init__(self, obstacle_ids: NDArray[np.int64], obstacle_radii: NDArray[np.float64], horizon: int) -> None:
        m = len(obstacle_ids)
        self.obstacle_ids = obstacle_ids
        self.obstacle_radii = obstacle_radii
        self.final_robot: NDArray[np.float64] | None = None
        self.ticks = 0
        # Floats first, the bool last and the row padded to 8 bytes, so every field of every row is aligned.
        self._dtype = np.dtype(
            [
                ("time_s", "<f8"),
                ("robot", "<f8", (5,)),
                ("command", "<f8", (2,)),
                ("admissible", "<i8"),
                ("nearest_surface_m", "<f8"),
                ("true_positions", "<f8", (m, 2)),
                ("observed_positions", "<f8", (m, 2)),
                ("predicted_positions", "<f8", (m, horizon, 2)),
                ("fallback", "<U6"),
                ("braking", "?"),
            ],
            align=True,
        )
        self._row = np.zeros((), self._dtype)
        self._file: Any = tempfile.TemporaryFile(prefix="navkit-trace-")
        self._closer = weakref.finalize(self, self._file.close)

    @property
    def row_bytes(self) -> int:
        """Bytes one tick adds to the trace's file."""
        return self._dtype.itemsize

    def append(
        self,
        *,
        time_s: float,
        robot: NDArray[np.float64],
        command: tuple[float, float],
        braking: bool,
        fallback: str,
        admissible: int,
        true_positions: NDArray[np.float64],
        observed_ids: NDArray[np.int64],
        observed_positions: NDArray[np.float64],
        predicted_ids: NDArray[np.int64],
        predicted_positions: NDArray[np.float64],
        nearest_surface_m: float,
    ) -> None:
        """Write one tick: observations and predictions by id into rows of ``obstacle_ids``, NaN elsewhere."""
        row = self._row
        row["time_s"] = time_s
        row["robot"] = robot
        row["command"] = command
        row["braking"] = braking
        row["fallback"] = fallback
        row["admissible"] = admissible
        row["true_positions"] = true_positions
        observed, predicted = row["observed_positions"], row["predicted_positions"]
        observed.fill(np.nan)
        observed[np.searchsorted(self.obstacle_ids, observed_ids)] = observed_positions
        predicted.fill(np.nan)
        predicted[np.searchsorted(self.obstacle_ids, predicted_ids)] = predicted_positions
        row["nearest_surface_m"] = nearest_surface_m
        self._file.write(row.tobytes())
        self.ticks += 1

    def _rows(self) -> NDArray[Any]:
        if not self.ticks:
            return np.zeros(0, self._dtype)
        self._file.flush()
        return np.memmap(self._file, dtype=self._dtype, mode="c", shape=(self.ticks,))

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The trace as arrays, ready for ``numpy.savez_compressed`` (which writes them in chunks)."""
        rows = self._rows()
        return {
            **{name: rows[name] for name in TRACE_FIELDS},
            "final_robot": np.asarray(self.final_robot),
            "obstacle_ids": np.asarray(self.obstacle_ids),
            "obstacle_radii": np.asarray(self.obstacle_radii),
        }

    def close(self) -> None:
        """Delete the trace's file now rather than when the trace is collected (arrays already
        mapped stay readable; the trace's attributes and :meth:`arrays` no longer are)."""
        self._closer()

    def __getattr__(self, name: str) -> NDArray[Any]:
        if name in TRACE_FIELDS:
            return self._rows()[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


class ExactSum:
    """A running sum of floats, correctly rounded whatever their number and order: Shewchuk's
    non-overlapping partials (those of ``math.fsum``), a handful of floats however many are
    added. Non-finite terms are summed apart and dominate, as they would in any float sum."""

    __slots__ = ("_partials", "_special")

    def __init__(self) -> None:
        self._partials: list[float] = []
        self._special = 0.0

    def add(self, x: float) -> None:
        x = float(x)
        if not math.isfinite(x):
            self._special += x
            return
        i = 0
        partials = self._partials
        for y in partials:
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo:
                partials[i] = lo
                i += 1
            x = hi
        partials[i:] = [x]

    def value(self) -> float:
        return self._special if self._special else math.fsum(self._partials)  # NaN is true


class PlanningTimes:
    """Median and 95th percentile of an episode's ``plan()`` times in fixed memory: a
    histogram of logarithmic bins 1% wide from 0.1 us to 1000 s (2,315 counts, whatever the
    episode's length; times outside go to the end bins). A quantile is that of
    ``numpy.percentile`` (linear between order statistics) with each order statistic taken
    as its bin's geometric centre: within 0.5% of the exact figure."""

    LOW_S = 1e-7
    HIGH_S = 1e3
    RATIO = 1.01

    def __init__(self) -> None:
        self._log_ratio = math.log(self.RATIO)
        self._bins = math.ceil(math.log(self.HIGH_S / self.LOW_S) / self._log_ratio)
        self._counts = np.zeros(self._bins, dtype=np.int64)
        self.count = 0

    def add(self, seconds: float) -> None:
        k = math.floor(math.log(seconds / self.LOW_S) / self._log_ratio) if seconds > self.LOW_S else 0
        self._counts[min(max(k, 0), self._bins - 1)] += 1
        self.count += 1

    def quantile_s(self, q: float) -> float:
        """The ``q``-th percentile (0..100) [s]; 0 without a time."""
        if not self.count:
            return 0.0
        h = (self.count - 1) * q / 100.0
        lo = math.floor(h)
        occupied = np.flatnonzero(self._counts)  # a few hundred bins at most: no array of every bin's cumulative count
        bins = occupied[
            np.searchsorted(np.cumsum(self._counts[occupied]), [lo, min(lo + 1, self.count - 1)], side="right")
        ]
        x_lo, x_hi = (self.LOW_S * self.RATIO ** (int(k) + 0.5) for k in bins)
        return x_lo + (h - lo) * (x_hi - x_lo)
