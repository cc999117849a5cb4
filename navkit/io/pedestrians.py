"""Reading recorded pedestrian trajectories in the ETH/UCY ``obsmat`` format, and finding
the instants of a recording at which a region is busy.

Each row: ``frame pedestrian_id pos_x pos_z pos_y v_x v_z v_y`` (metres, metres per
second, ground plane; the z columns are unused). navkit reads such files; it ships none.

A recording is checked as it is read, and refused (a :class:`ConfigError` naming the file
and the line) unless it is a regular file of at most :data:`MAX_RECORDING_BYTES` bytes
whose every line is blank, a ``#`` comment, or 8 decimal numbers; every cell finite;
frames and ids whole numbers from 0 to :data:`MAX_FRAME` and :data:`MAX_PEDESTRIAN_ID`;
positions within :data:`MAX_ABS_POSITION_M` and velocities within
:data:`MAX_ABS_VELOCITY_M_S` in magnitude; at most one row per (frame, pedestrian). Rows
may come in any order: each pedestrian's annotations are sorted by frame, so that its
frames strictly increase.

Time is frame / frame rate. The ETH/UCY sets annotate every 0.4 s, but their frame
numbers count video frames: ETH (``eth``) steps by 6 frames of 15 fps video, the others
(``hotel``, ``univ``, ``zara01``, ``zara02``) by 10 frames of 25 fps. Given the
annotation interval instead of the frame rate, :func:`read_obsmat` infers the rate from
the file's frame step, so the two cannot disagree.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from navkit.errors import ConfigError
from navkit.io.files import read_regular_file

#: A frame rate and an annotation interval agree when frame step / frame rate is within
#: this fraction of the interval (15 and 25 fps differ by 40 %).
RATE_TOLERANCE = 0.01

#: The columns of an obsmat row, in order.
COLUMNS = ("frame", "pedestrian_id", "pos_x", "pos_z", "pos_y", "v_x", "v_z", "v_y")

#: The largest recording read [bytes]; the ETH/UCY files take 0.6-2.8 MB.
MAX_RECORDING_BYTES = 256 * 1024**2

#: The largest frame number [frames] (11.6 days of 1000 fps video), so that frame / rate
#: keeps far finer than a millisecond; ETH/UCY's largest is 18061.
MAX_FRAME = 10**9

#: The largest pedestrian id, a whole number read exactly; ETH/UCY's largest is 473.
MAX_PEDESTRIAN_ID = 10**9

#: The largest |pos_x|, |pos_z|, |pos_y| [m] of a recording: 100 km from its origin;
#: ETH/UCY's positions are within 21 m.
MAX_ABS_POSITION_M = 1e5

#: The largest |v_x|, |v_z|, |v_y| [m/s] of a recording, beyond anything that walks or
#: drives; ETH/UCY's are within 3.7 m/s.
MAX_ABS_VELOCITY_M_S = 1e3

#: [s] The slack with which a time is inside a pedestrian's or a recording's annotated
#: span: sample instants k * period carry rounding error.
TIME_SLACK_S = 1e-9

# One cell as the format writes it: a decimal number, or nan / inf (refused as not finite,
# with a message saying so).
_NUMBER = r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)"
_CELL = re.compile(_NUMBER, re.IGNORECASE | re.ASCII)
_ROW = re.compile(rf"{_NUMBER}(?: {_NUMBER}){{{len(COLUMNS) - 1}}}", re.IGNORECASE | re.ASCII)


@dataclass(frozen=True, eq=False)
class Recording:
    """Pedestrian tracks of one recording.

    ids: (P,) pedestrian ids, sorted. tracks: per pedestrian, times (n,) [s] and
    positions (n, 2) [m] of its annotations, in time order (from :func:`read_obsmat`:
    finite, times strictly increasing). frame_rate_hz [Hz]: the rate that turned frames
    into times. frame_step: the most common step, in frames, between consecutive
    annotations of one pedestrian (0 when none is annotated twice).
    """

    ids: NDArray[np.int64]
    tracks: tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]
    frame_rate_hz: float = math.nan
    frame_step: float = 0.0

    def positions_at(self, times_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """(P, T, 2) positions at ``times_s`` (T,), linearly interpolated between
        annotations, NaN before a pedestrian's first and after its last annotation."""
        times = np.asarray(times_s, dtype=float)
        out = np.full((len(self.ids), len(times), 2), np.nan)
        for p, (t, xy) in enumerate(self.tracks):  # per pedestrian, once per trial
            inside = (times >= t[0] - TIME_SLACK_S) & (times <= t[-1] + TIME_SLACK_S)
            out[p, inside, 0] = np.interp(times[inside], t, xy[:, 0])
            out[p, inside, 1] = np.interp(times[inside], t, xy[:, 1])
        return out

    def span_s(self) -> tuple[float, float]:
        """[s] The first and the last instant at which some pedestrian is annotated."""
        times = self.annotated_times_s()
        return (float(times[0]), float(times[-1])) if times.size else (math.nan, math.nan)

    def annotated_times_s(self) -> NDArray[np.float64]:
        """(K,) [s] every instant at which some pedestrian is annotated, sorted, once each."""
        if not self.tracks:
            return np.zeros(0)
        return np.unique(np.concatenate([t for t, _ in self.tracks]))


def frame_step(frames: NDArray[np.float64], pedestrian_ids: NDArray[np.int64]) -> float:
    """The most common step between consecutive frames (n,) of one pedestrian (the
    smallest on ties), over every pedestrian of ``pedestrian_ids`` (n,); 0 if none is
    annotated twice."""
    order = np.lexsort((frames, pedestrian_ids))
    f, p = frames[order], pedestrian_ids[order]
    steps = np.diff(f)[p[1:] == p[:-1]]
    steps = steps[steps > 0]
    if steps.size == 0:
        return 0.0
    values, counts = np.unique(steps, return_counts=True)
    return float(values[np.argmax(counts)])


def read_obsmat(
    path: str | Path,
    *,
    frame_rate_hz: float | None = None,
    annotation_step_s: float | None = None,
    pedestrians: Iterable[int] | None = None,
) -> Recording:
    """Read an ``obsmat`` file; time = frame / frame rate. ``pedestrians`` keeps only those ids.

    Give ``frame_rate_hz`` [Hz], or ``annotation_step_s`` [s] to infer the rate as the
    file's :func:`frame_step` / ``annotation_step_s``, or both to have them checked
    against each other (within :data:`RATE_TOLERANCE`); neither is an error.
    """
    path = Path(path)
    if frame_rate_hz is None and annotation_step_s is None:
        raise ConfigError(
            str(path),
            "frame_rate_hz",
            "expected frame_rate_hz [Hz] or annotation_step_s [s] (ETH/UCY: annotation_step_s = 0.4), found neither",
        )
    for key, value in (("frame_rate_hz", frame_rate_hz), ("annotation_step_s", annotation_step_s)):
        if value is not None and not (value > 0 and math.isfinite(value)):
            raise ConfigError(str(path), key, f"expected a finite positive number, found {value!r}")
    data = read_obsmat_rows(path)
    frame, ped, x, y = data[:, 0], data[:, 1].astype(np.int64), data[:, 2], data[:, 4]
    ids = np.unique(ped)
    if pedestrians is not None:
        wanted = sorted(set(int(i) for i in pedestrians))
        present = set(ids.tolist())
        missing = [i for i in wanted if i not in present]
        if missing:
            raise ConfigError(
                str(path),
                "",
                f"pedestrian {missing[0]} is not in the recording (its {ids.size} ids run from {ids[0]} to {ids[-1]})",
            )
        ids = np.array(wanted, dtype=np.int64)
    orders = []
    for i in ids:  # per pedestrian, once per read
        rows = np.flatnonzero(ped == i)
        orders.append(rows[np.argsort(frame[rows], kind="stable")])
    step = frame_step(frame, ped)  # of the whole file, not the kept pedestrians: the rate is the file's
    rate = _frame_rate(path, step, frame_rate_hz, annotation_step_s)
    with np.errstate(over="ignore"):
        last_s = frame.max() / rate
    if not math.isfinite(last_s):
        key = "frame_rate_hz" if annotation_step_s is None else "annotation_step_s"
        raise ConfigError(
            str(path),
            key,
            f"a frame rate of {rate:g} Hz makes frame {frame.max():.0f} an infinite time: "
            "expected a video's frame rate",
        )
    tracks = tuple((frame[order] / rate, np.column_stack([x[order], y[order]])) for order in orders)
    return Recording(ids, tracks, rate, step)


def read_obsmat_rows(path: str | Path) -> NDArray[np.float64]:
    """The (n, 8) rows of an ``obsmat`` file, in file order, each checked (module
    docstring): a file that breaks a rule is a :class:`ConfigError` naming it, the line
    (1-based, counting blank and comment lines) and the column, what was expected and
    what was found; for two rows of one (frame, pedestrian), both lines."""
    path = Path(path)
    raw = read_regular_file(path, "recording", MAX_RECORDING_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            str(path),
            "",
            f"expected a text file of numbers, found byte 0x{raw[exc.start]:02x} at offset {exc.start}, "
            "which is not UTF-8 text",
        ) from None
    lines, numbers = [], []
    for number, line in enumerate(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"), start=1):  # once per read
        cells = line.split("#", 1)[0].split()
        if not cells:
            continue
        row = " ".join(cells)
        if len(cells) != len(COLUMNS) or not _ROW.fullmatch(row):
            _refuse_row(path, number, cells)
        lines.append(row)
        numbers.append(number)
    if not lines:
        raise ConfigError(str(path), "", f"expected rows of {len(COLUMNS)} numbers ({' '.join(COLUMNS)}), found none")
    data = np.loadtxt(
        lines, dtype=np.float64, comments=None, ndmin=2
    )  # every row checked above: numpy's own reading of the numbers
    line_of = np.asarray(numbers)
    with np.errstate(invalid="ignore"):
        counts = data[:, :2]
        whole = (counts == np.floor(counts)) & (counts >= 0) & (counts <= [MAX_FRAME, MAX_PEDESTRIAN_ID])
        bounds = [MAX_ABS_POSITION_M] * 3 + [MAX_ABS_VELOCITY_M_S] * 3
        within = np.abs(data[:, 2:]) <= bounds
    ok = np.column_stack([whole, within])  # (n, 8); False for every non-finite cell too
    if not ok.all():
        r, c = np.argwhere(~ok)[0]  # the first, in file order
        found = lines[r].split()[c]
        if not math.isfinite(data[r, c]):
            expected = "a finite number"
        elif c < 2:
            expected = f"a whole number from 0 to {(MAX_FRAME, MAX_PEDESTRIAN_ID)[c]}"
        else:
            expected = (
                f"a {'position' if c < 5 else 'velocity'} of at most {bounds[c - 2]:g} "
                f"{'m' if c < 5 else 'm/s'} in magnitude"
            )
        raise ConfigError(str(path), f"line {line_of[r]}, {COLUMNS[c]}", f"expected {expected}, found {found}")
    order = np.lexsort((np.arange(len(data)), data[:, 0], data[:, 1]))  # by pedestrian, frame, then file order
    repeated = np.flatnonzero((np.diff(data[order, 0]) == 0) & (np.diff(data[order, 1]) == 0))
    if repeated.size:
        later = order[repeated + 1]
        k = np.argmin(later)  # the repeat that comes first in the file
        first, again = order[repeated[k]], later[k]
        raise ConfigError(
            str(path),
            f"lines {line_of[first]} and {line_of[again]}",
            f"both annotate pedestrian {int(data[first, 1])} at frame {int(data[first, 0])}: "
            "expected at most one row per (frame, pedestrian_id)",
        )
    return data


def _refuse_row(path: Path, number: int, cells: list[str]) -> None:
    """Raise the ConfigError for line ``number``, whose ``cells`` are not 8 numbers."""
    if len(cells) != len(COLUMNS):
        raise ConfigError(
            str(path),
            f"line {number}",
            f"expected {len(COLUMNS)} numbers ({' '.join(COLUMNS)}), found {len(cells)} cells",
        )
    c = next(c for c, cell in enumerate(cells) if not _CELL.fullmatch(cell))
    raise ConfigError(str(path), f"line {number}, {COLUMNS[c]}", f"expected a decimal number, found {cells[c][:40]!r}")


def _frame_rate(path: Path, step: float, frame_rate_hz: float | None, annotation_step_s: float | None) -> float:
    if annotation_step_s is None:
        assert frame_rate_hz is not None
        return float(frame_rate_hz)
    if step == 0:
        raise ConfigError(
            str(path),
            "annotation_step_s",
            "cannot infer the frame rate from the frame step: no pedestrian is annotated twice; give frame_rate_hz",
        )
    if frame_rate_hz is None:
        return step / annotation_step_s
    implied = step / frame_rate_hz
    if abs(implied - annotation_step_s) > RATE_TOLERANCE * annotation_step_s:
        raise ConfigError(
            str(path),
            "frame_rate_hz",
            f"frame_rate_hz = {frame_rate_hz:g} Hz makes the file's frame step of {step:g} frames "
            f"an annotation interval of {implied:.4g} s, "
            f"expected annotation_step_s = {annotation_step_s:g} s "
            f"(a frame rate of {step / annotation_step_s:g} Hz); give one of the two",
        )
    return float(frame_rate_hz)


@dataclass(frozen=True)
class BusyRegion:
    """What makes an instant of a recording a start: at least ``min_people`` pedestrians
    in ``box`` (x_min, y_min, x_max, y_max) [m], none within ``clear_radius_m`` [m] of
    ``clear_of`` (x, y) [m] (the robot's start), all in the recording's coordinates."""

    box: tuple[float, float, float, float]
    min_people: int = 1
    clear_of: tuple[float, float] | None = None
    clear_radius_m: float = 0.0


def busy_instants(
    recording: Recording, region: BusyRegion, *, duration_s: float, min_gap_s: float = 0.0
) -> NDArray[np.float64]:
    """(K,) [s] the annotated instants t at which ``region`` holds, from which the
    recording lasts ``duration_s`` more (t + duration_s <= its last annotation), taken in
    time order, each kept only if at least ``min_gap_s`` after the last one kept.

    Empty when none holds; :func:`describe_busiest` says what was found instead.
    """
    times, count, clear = _census(recording, region, duration_s)
    chosen: list[float] = []
    for t in times[(count >= region.min_people) & clear]:  # once per trial, over the annotated instants
        if not chosen or t - chosen[-1] >= min_gap_s - 1e-9:
            chosen.append(float(t))
    return np.asarray(chosen, dtype=float)


def describe_busiest(recording: Recording, region: BusyRegion, *, duration_s: float) -> str:
    """What the recording offers where :func:`busy_instants` found nothing, in words:
    the span of the instants considered, the busiest of them and the busiest with the
    robot's start clear."""
    times, count, clear = _census(recording, region, duration_s)
    annotated = recording.annotated_times_s()
    if times.size == 0:
        span = 0.0 if annotated.size == 0 else float(annotated[-1] - annotated[0])
        return f"the recording spans {span:.1f} s, shorter than the episode's {duration_s:g} s"
    found = (
        f"of the {times.size} annotated instants from t = {times[0]:.2f} to {times[-1]:.2f} s, "
        f"the busiest had {int(count.max())} people in the region (at t = {times[np.argmax(count)]:.2f} s)"
    )
    if region.clear_of is not None and region.clear_radius_m > 0:
        if clear.any():
            best = np.flatnonzero(clear)[np.argmax(count[clear])]
            found += (
                f", the busiest with nobody within {region.clear_radius_m:g} m of the robot's start "
                f"{int(count[best])} (at t = {times[best]:.2f} s)"
            )
        else:
            found += f"; at every one someone was within {region.clear_radius_m:g} m of the robot's start"
    return found


def _census(
    recording: Recording, region: BusyRegion, duration_s: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """The candidate instants (K,) [s], the people in the box at each (K,) and whether the
    robot's start is clear at each (K,)."""
    annotated = recording.annotated_times_s()
    if annotated.size == 0:
        return annotated, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    times = annotated[annotated + duration_s <= annotated[-1] + TIME_SLACK_S]
    at = recording.positions_at(times)  # (P, K, 2), NaN where absent
    x, y = at[:, :, 0], at[:, :, 1]
    x_min, y_min, x_max, y_max = region.box
    with np.errstate(invalid="ignore"):
        inside = (x >= x_min) & (x <= x_max) & (y >= y_min) & (y <= y_max)
        count = inside.sum(axis=0)
        if region.clear_of is None or region.clear_radius_m <= 0:
            clear = np.ones(times.size, dtype=bool)
        else:
            near = np.hypot(x - region.clear_of[0], y - region.clear_of[1]) < region.clear_radius_m
            clear = ~near.any(axis=0)
    return times, count, clear
