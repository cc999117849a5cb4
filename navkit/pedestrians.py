"""Reading recorded pedestrian trajectories in the ETH/UCY ``obsmat`` format, and finding
the instants of a recording at which a region is busy.

Each row: ``frame pedestrian_id pos_x pos_z pos_y v_x v_z v_y`` (metres, metres per
second, ground plane; the z columns are unused). navkit reads such files; it ships none.

Time is frame / frame rate. The ETH/UCY sets annotate every 0.4 s, but their frame
numbers count video frames: ETH (``eth``) steps by 6 frames of 15 fps video, the others
(``hotel``, ``univ``, ``zara01``, ``zara02``) by 10 frames of 25 fps. Given the
annotation interval instead of the frame rate, :func:`read_obsmat` infers the rate from
the file's frame step, so the two cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from navkit.errors import ConfigError

#: A frame rate and an annotation interval agree when frame step / frame rate is within
#: this fraction of the interval (15 and 25 fps differ by 40 %).
RATE_TOLERANCE = 0.01


@dataclass(frozen=True, eq=False)
class Recording:
    """Pedestrian tracks of one recording.

    ids: (P,) pedestrian ids, sorted. tracks: per pedestrian, times (n,) [s] and
    positions (n, 2) [m] of its annotations, in time order. frame_rate_hz [Hz]: the rate
    that turned frames into times. frame_step: the most common step, in frames, between
    consecutive annotations of one pedestrian (0 when none is annotated twice).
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
            # A nanosecond of slack: sample instants k * period carry rounding error.
            inside = (times >= t[0] - 1e-9) & (times <= t[-1] + 1e-9)
            out[p, inside, 0] = np.interp(times[inside], t, xy[:, 0])
            out[p, inside, 1] = np.interp(times[inside], t, xy[:, 1])
        return out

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
        raise ConfigError(str(path), "frame_rate_hz", "expected frame_rate_hz [Hz] or annotation_step_s [s] (ETH/UCY: annotation_step_s = 0.4), found neither")
    for key, value in (("frame_rate_hz", frame_rate_hz), ("annotation_step_s", annotation_step_s)):
        if value is not None and not (value > 0 and math.isfinite(value)):
            raise ConfigError(str(path), key, f"expected a finite positive number, found {value!r}")
    try:
        data = np.loadtxt(path, ndmin=2)
    except FileNotFoundError:
        raise ConfigError(str(path), "", "no such recording file") from None
    except ValueError as exc:
        raise ConfigError(str(path), "", f"not an obsmat file (8 numeric columns per row): {exc}") from None
    if data.shape[1] != 8 or data.shape[0] == 0:
        raise ConfigError(str(path), "", f"expected rows of 8 numbers (frame id x z y vx vz vy), found shape {data.shape}")
    frame, ped, x, y = data[:, 0], data[:, 1].astype(np.int64), data[:, 2], data[:, 4]
    wanted = None if pedestrians is None else set(int(i) for i in pedestrians)
    ids = np.unique(ped) if wanted is None else np.array(sorted(wanted), dtype=np.int64)
    orders = []
    for i in ids:
        rows = np.flatnonzero(ped == i)
        if rows.size == 0:
            raise ConfigError(str(path), "", f"pedestrian {i} is not in the recording")
        orders.append(rows[np.argsort(frame[rows], kind="stable")])
    step = frame_step(frame, ped)  # of the whole file, not the kept pedestrians: the rate is the file's
    rate = _frame_rate(path, step, frame_rate_hz, annotation_step_s)
    tracks = tuple((frame[order] / rate, np.column_stack([x[order], y[order]])) for order in orders)
    return Recording(ids, tracks, rate, step)


def _frame_rate(path: Path, step: float, frame_rate_hz: float | None, annotation_step_s: float | None) -> float:
    if annotation_step_s is None:
        assert frame_rate_hz is not None
        return float(frame_rate_hz)
    if step == 0:
        raise ConfigError(str(path), "annotation_step_s", "cannot infer the frame rate from the frame step: no pedestrian is annotated twice; give frame_rate_hz")
    if frame_rate_hz is None:
        return step / annotation_step_s
    implied = step / frame_rate_hz
    if abs(implied - annotation_step_s) > RATE_TOLERANCE * annotation_step_s:
        raise ConfigError(
            str(path), "frame_rate_hz",
            f"frame_rate_hz = {frame_rate_hz:g} Hz makes the file's frame step of {step:g} frames an annotation interval of {implied:.4g} s, "
            f"expected annotation_step_s = {annotation_step_s:g} s (a frame rate of {step / annotation_step_s:g} Hz); give one of the two",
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


def busy_instants(recording: Recording, region: BusyRegion, *, duration_s: float, min_gap_s: float = 0.0) -> NDArray[np.float64]:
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
    found = f"of the {times.size} annotated instants from t = {times[0]:.2f} to {times[-1]:.2f} s, the busiest had {int(count.max())} people in the region (at t = {times[np.argmax(count)]:.2f} s)"
    if region.clear_of is not None and region.clear_radius_m > 0:
        if clear.any():
            best = np.flatnonzero(clear)[np.argmax(count[clear])]
            found += f", the busiest with nobody within {region.clear_radius_m:g} m of the robot's start {int(count[best])} (at t = {times[best]:.2f} s)"
        else:
            found += f"; at every one someone was within {region.clear_radius_m:g} m of the robot's start"
    return found


def _census(recording: Recording, region: BusyRegion, duration_s: float) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """The candidate instants (K,) [s], the people in the box at each (K,) and whether the
    robot's start is clear at each (K,)."""
    annotated = recording.annotated_times_s()
    if annotated.size == 0:
        return annotated, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    times = annotated[annotated + duration_s <= annotated[-1] + 1e-9]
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
