"""Built-in obstacle motion models: ``constant_velocity``, ``random_heading`` (Case II of
Hahn 2025), ``waypoints`` and ``replay`` (recorded pedestrian trajectories).

Trajectories are generated once per trial, before any planner runs, so the loops over
time here are not part of a planning tick; each step is vectorised over the group.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from navkit.errors import ConfigError
from navkit.io.pedestrians import (
    TIME_SLACK_S,
    BusyRegion,
    busy_instants,
    describe_busiest,
    read_obsmat,
)
from navkit.plugin import MotionModel, check_obstacle_speed, hookimpl


def _arena_bounds(world: dict[str, Any]) -> tuple[float, float, float, float] | None:
    arena = world.get("arena")
    return None if arena is None else tuple(arena.bounds)  # type: ignore[return-value]


@dataclass(frozen=True)
class ConstantVelocity(MotionModel):
    """Every obstacle of the group moves at the one velocity ``velocity_m_s`` for ever."""

    name = "constant_velocity"
    velocity_m_s: tuple[float, float] = (0.0, 0.0)
    """[m/s] The velocity [vx, vy] of every obstacle of the group; (0, 0) keeps them still. Both finite, its
    magnitude at most ``MAX_OBSTACLE_SPEED_M_S`` (10 m/s)."""

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in self.velocity_m_s):
            raise ValueError(f"velocity_m_s must be finite, found {self.velocity_m_s!r}")
        check_obstacle_speed("velocity_m_s's magnitude", math.hypot(*self.velocity_m_s))

    def generate(self, start_positions, times_s, rng, **world):
        elapsed = np.asarray(times_s, dtype=float) - times_s[0]
        return start_positions[:, None, :] + elapsed[None, :, None] * np.asarray(self.velocity_m_s)[None, None, :]


#: Up to this many obstacles, :func:`_overlaps` compares every pair; beyond, it asks a k-d
#: tree (scipy's) for the pairs close enough to overlap. Both give the same bits.
_DENSE_UP_TO = 64


def _overlaps(
    points: NDArray[np.float64], radii: NDArray[np.float64], contact: NDArray[np.float64] | None
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """For each of the (M, 2) discs of ``radii`` (M,) at ``points``: the least surface gap [m]
    to another disc when that gap is negative (they overlap), else +inf or a non-negative
    gap, and the disc it belongs to (the first on ties; only meaningful where the gap is
    negative). The gap is ``sqrt(dx^2 + dy^2) - (r_i + r_j)``, as ``np.linalg.norm`` of the
    (M, M, 2) differences computes it. ``contact`` (M, M) = r_i + r_j for the dense pass
    (M <= :data:`_DENSE_UP_TO`), None for the k-d tree: only pairs nearer than twice the
    largest radius can overlap, so the others are never formed."""
    m = points.shape[0]
    if m < 2:
        return np.full(m, np.inf), np.zeros(m, dtype=np.intp)
    if contact is not None:
        gap = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=2) - contact
        np.fill_diagonal(gap, np.inf)
        return gap.min(axis=1), np.argmin(gap, axis=1)

    reach = 2.0 * float(radii.max())
    pairs = cKDTree(points).query_pairs(reach * (1 + 1e-9) + 1e-12, output_type="ndarray")
    least, nearest = np.full(m, np.inf), np.zeros(m, dtype=np.intp)
    if len(pairs) == 0:
        return least, nearest
    a = np.concatenate([pairs[:, 0], pairs[:, 1]])
    b = np.concatenate([pairs[:, 1], pairs[:, 0]])
    d = points[a] - points[b]
    s = d * d
    gap = np.sqrt(s[:, 0] + s[:, 1]) - (radii[a] + radii[b])
    order = np.lexsort((b, gap, a))  # by disc, then gap, then the other disc's index
    a, b, gap = a[order], b[order], gap[order]
    first = np.flatnonzero(np.r_[True, a[1:] != a[:-1]])
    least[a[first]], nearest[a[first]] = gap[first], b[first]
    return least, nearest


@dataclass(frozen=True)
class RandomHeading(MotionModel):
    """Every obstacle moves at a constant speed and takes a new random heading every
    ``heading_period_s`` (Hahn 2025, Case II).

    Two obstacles whose next step would overlap turn to opposite directions: each heads
    straight away from the other. An obstacle whose next step would leave the arena has
    the offending velocity component reflected; one still hemmed in after turning stays
    put for that step. The first heading is drawn uniformly in [-pi, pi) at the first
    instant.
    """

    name = "random_heading"
    speed_m_s: float = 1.05
    """[m/s] The speed of every obstacle of the group; a finite number >= 0, at most ``MAX_OBSTACLE_SPEED_M_S``
    (10 m/s)."""
    heading_period_s: float = 0.5
    """[s] How often each obstacle's heading is renewed (Hahn 2025, Case II: 0.5 s); a finite positive
    number."""
    max_turn_rad: float | None = None
    """[rad] How a renewed heading is drawn. None, the default (leave the key out), draws a uniformly
    random absolute heading in [-pi, pi), independent of the old one (a mean turn of 90 degrees). A number
    b in (0, pi] draws the old heading (as the obstacle last moved, after any turn away from another
    obstacle or reflection at a wall) plus a turn uniform in [-b, +b]: pi/4 turns by at most 45 degrees
    per renewal."""

    def __post_init__(self) -> None:
        if not (self.speed_m_s >= 0 and math.isfinite(self.speed_m_s)):
            raise ValueError(f"speed_m_s must be a finite number >= 0, found {self.speed_m_s!r}")
        check_obstacle_speed("speed_m_s", self.speed_m_s)
        if not (self.heading_period_s > 0 and math.isfinite(self.heading_period_s)):
            raise ValueError(f"heading_period_s must be a finite positive number, found {self.heading_period_s!r}")
        turn = self.max_turn_rad
        if turn is not None and (
            isinstance(turn, bool)
            or not isinstance(turn, (int, float))
            or not (math.isfinite(turn) and 0 < turn <= math.pi)
        ):
            raise ValueError(
                "max_turn_rad must be a finite number of radians in (0, pi], or None for a uniform heading, "
                f"found {turn!r}"
            )

    def generate(self, start_positions, times_s, rng, **world):
        times = np.asarray(times_s, dtype=float)
        m = start_positions.shape[0]
        radii = np.broadcast_to(np.asarray(world.get("radii", 0.0), dtype=float), (m,))
        bounds = _arena_bounds(world)
        out = np.empty((m, len(times), 2))
        position = np.array(start_positions, dtype=float)
        out[:, 0] = position
        heading = rng.uniform(-math.pi, math.pi, m)
        period_index = 0
        contact = radii[:, None] + radii[None, :] if m <= _DENSE_UP_TO else None
        for i in range(1, len(times)):
            dt = times[i] - times[i - 1]
            current_period = int(math.floor((times[i - 1] - times[0]) / self.heading_period_s + 1e-9))
            if current_period != period_index:
                if self.max_turn_rad is None:
                    heading = rng.uniform(-math.pi, math.pi, m)
                else:  # the old heading plus a bounded turn, wrapped to [-pi, pi)
                    turned = heading + rng.uniform(-self.max_turn_rad, self.max_turn_rad, m)
                    heading = np.mod(turned + math.pi, 2 * math.pi) - math.pi
                period_index = current_period
            step = self.speed_m_s * dt * np.column_stack([np.cos(heading), np.sin(heading)])
            nxt = position + step
            # Pairs that would overlap turn away from each other.
            least, nearest = _overlaps(nxt, radii, contact)
            conflicted = least < 0
            if conflicted.any():
                away = position - position[nearest]
                heading = np.where(conflicted, np.arctan2(away[:, 1], away[:, 0]), heading)
            if bounds is not None:
                vx, vy = np.cos(heading), np.sin(heading)
                nx = position[:, 0] + self.speed_m_s * dt * vx
                ny = position[:, 1] + self.speed_m_s * dt * vy
                vx = np.where((nx - radii < bounds[0]) & (vx < 0) | (nx + radii > bounds[2]) & (vx > 0), -vx, vx)
                vy = np.where((ny - radii < bounds[1]) & (vy < 0) | (ny + radii > bounds[3]) & (vy > 0), -vy, vy)
                heading = np.arctan2(vy, vx)
            nxt = position + self.speed_m_s * dt * np.column_stack([np.cos(heading), np.sin(heading)])
            # Still overlapping after turning (hemmed in): stay put this step. Holding one
            # obstacle back can put it in a neighbour's way, so repeat until none overlaps
            # (at worst every obstacle stays where it was, which overlaps nothing).
            if m > 1:
                stuck = np.zeros(m, dtype=bool)
                for _ in range(m):
                    newly = (_overlaps(nxt, radii, contact)[0] < 0) & ~stuck
                    if not newly.any():
                        break
                    stuck |= newly
                    nxt[stuck] = position[stuck]
            position = nxt
            out[:, i] = position
        return out


@dataclass(frozen=True)
class Waypoints(MotionModel):
    """Each obstacle walks from its start through ``points`` at ``speed_m_s``; at the last
    point it stops, or with ``loop`` returns to its start and goes round again."""

    name = "waypoints"
    points: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    """[m] The waypoints [[x, y], ...] every obstacle of the group walks through in order, after its own
    start position; at least one."""
    speed_m_s: float = 1.0
    """[m/s] The walking speed along the path; a finite positive number, at most ``MAX_OBSTACLE_SPEED_M_S`` (10 m/s)."""
    loop: bool = False
    """Whether an obstacle that reaches the last point returns to its start and goes round again (True) or
    stops there (False)."""

    def __post_init__(self) -> None:
        if not self.points:
            raise ValueError("points needs at least one [x, y]")
        if not (self.speed_m_s > 0 and math.isfinite(self.speed_m_s)):
            raise ValueError(f"speed_m_s must be a finite positive number, found {self.speed_m_s!r}")
        check_obstacle_speed("speed_m_s", self.speed_m_s)

    def generate(self, start_positions, times_s, rng, **world):
        times = np.asarray(times_s, dtype=float)
        distance = self.speed_m_s * (times - times[0])  # (T,)
        out = np.empty((start_positions.shape[0], len(times), 2))
        for j, start in enumerate(start_positions):  # per obstacle of the group, at generation
            path = np.vstack([start, np.asarray(self.points, dtype=float)] + ([start[None]] if self.loop else []))
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
            s = np.mod(distance, arc[-1]) if (self.loop and arc[-1] > 0) else np.minimum(distance, arc[-1])
            out[j, :, 0] = np.interp(s, arc, path[:, 0])
            out[j, :, 1] = np.interp(s, arc, path[:, 1])
        return out


@dataclass(frozen=True)
class Replay(MotionModel):
    """Obstacles replay recorded trajectories from an ETH/UCY ``obsmat`` file.

    The recording supplies the obstacles and their start positions. Positions between
    annotations are interpolated linearly; before a pedestrian's first and after its last
    annotation it is absent (NaN), and a pedestrian absent over the whole episode is left out.

    The recording's time that becomes t = 0 is ``start_s``, or, with ``busy_region``, one
    drawn for each trial from its random stream: an annotated instant at which at least
    ``min_people`` replayed pedestrians are in the region and nobody is within
    ``clear_radius_m`` of the robot's start, with the whole episode inside the recording;
    the qualifying instants, in time order and kept at least ``min_gap_s`` apart, are the
    candidates, and the trial picks one uniformly. :meth:`start_time_s` gives it, and
    :func:`navkit.sim.motion.replay_start_times` a trial's for every replay group of a scenario.
    """

    name = "replay"
    supplies_starts = True
    file: str
    """The path of the ``obsmat`` recording, relative to the scenario file's folder unless absolute;
    required."""
    pedestrians: tuple[int, ...] = ()
    """The ids of the pedestrians to replay, each of which must be in the recording; empty replays every
    pedestrian present during the episode."""
    start_s: float | None = None
    """[s] The recording's time (frame / frame rate) that becomes the episode's t = 0, the same in every
    trial. None (left out): 0, or drawn for each trial when ``busy_region`` is given (not both). The start
    (0 when left out) must lie within the replayed pedestrians' annotations, from the first to the last
    annotated instant, else the recording is refused when the trial's motion is generated."""
    frame_rate_hz: float | None = None
    """[Hz] The video frames per second that turn the recording's frame numbers into times: ETH (eth) 15,
    hotel and UCY (univ, zara01, zara02) 25. A finite positive number; give it, or ``annotation_step_s``,
    or both (then checked against each other)."""
    annotation_step_s: float | None = None
    """[s] The interval between consecutive annotations of one pedestrian (ETH/UCY: 0.4). With it, the
    frame rate is the file's most common frame step between consecutive annotations of one pedestrian
    divided by this (ETH 6 / 0.4 = 15 Hz, the others 10 / 0.4 = 25 Hz); with ``frame_rate_hz`` too, the
    two must agree within 1 %, else the recording is refused. A finite positive number."""
    offset_m: tuple[float, float] = (0.0, 0.0)
    """[m] The shift [dx, dy] added to every position, to place the recording in the arena."""
    busy_region: tuple[float, float, float, float] | None = None
    """[m] The region [x_min, y_min, x_max, y_max], in the arena's coordinates (recording + ``offset_m``),
    that must hold at least ``min_people`` pedestrians at the start instant; given, each trial draws its
    start instead of using ``start_s``. None (left out): the start is ``start_s``."""
    min_people: int = 1
    """[people] The fewest replayed pedestrians inside ``busy_region`` (edges included) at a drawn start
    instant; an int >= 1. Only with ``busy_region``."""
    min_gap_s: float = 0.0
    """[s] The least time between two candidate start instants, so trials overlap less: the qualifying
    instants are taken in time order, each kept if at least this long after the last kept; 0 keeps every
    one. A finite number >= 0. Only with ``busy_region``."""
    clear_radius_m: float = 0.0
    """[m] At a drawn start instant, no replayed pedestrian's centre is nearer than this to the robot's
    start; 0 does not check. A finite number >= 0. Only with ``busy_region``."""

    def __post_init__(self) -> None:
        if not self.file:
            raise ValueError("file: expected the path of an obsmat recording, found an empty string")
        if self.frame_rate_hz is None and self.annotation_step_s is None:
            raise ValueError(
                "expected frame_rate_hz [Hz] or annotation_step_s [s] (ETH/UCY: annotation_step_s = 0.4), found neither"
            )
        for key in ("frame_rate_hz", "annotation_step_s"):
            value = getattr(self, key)
            if value is not None and not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite positive number, found {value!r}")
        if self.start_s is not None and not math.isfinite(self.start_s):
            raise ValueError(f"start_s must be finite, found {self.start_s!r}")
        if self.busy_region is None:
            drawn = [
                k
                for k, default in (("min_people", 1), ("min_gap_s", 0.0), ("clear_radius_m", 0.0))
                if getattr(self, k) != default
            ]
            if drawn:
                raise ValueError(
                    f"{', '.join(drawn)}: used only to draw start times, expected busy_region too, found none"
                )
            return
        if self.start_s is not None:
            raise ValueError(
                "expected start_s (a fixed start) or busy_region (drawn starts), "
                f"found both (start_s = {self.start_s!r})"
            )
        x_min, y_min, x_max, y_max = self.busy_region
        if not all(math.isfinite(v) for v in self.busy_region) or not (x_min < x_max and y_min < y_max):
            raise ValueError(
                f"busy_region must be [x_min, y_min, x_max, y_max], finite, min < max, found {list(self.busy_region)!r}"
            )
        if isinstance(self.min_people, bool) or not isinstance(self.min_people, int) or self.min_people < 1:
            raise ValueError(f"min_people must be an int >= 1, found {self.min_people!r}")
        for key in ("min_gap_s", "clear_radius_m"):
            value = getattr(self, key)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite number >= 0, found {value!r}")

    def input_files(self, folder: str) -> tuple[Path, ...]:
        """The recording: ``file``, under ``folder`` (the scenario file's) unless absolute."""
        path = Path(self.file)
        return (path if path.is_absolute() else Path(folder) / path,)

    def check_input_files(self, folder: str) -> None:
        """The recording read and checked (:func:`navkit.io.pedestrians.read_obsmat`), and a
        fixed start inside its span, as :meth:`generate` would check them."""
        read = self._recording({"scenario_dir": folder})
        if self.busy_region is None:
            self._check_start(read, 0.0 if self.start_s is None else float(self.start_s))

    def _recording(self, world: dict[str, Any]):
        (path,) = self.input_files(world.get("scenario_dir", "."))
        return path, read_obsmat(
            path,
            frame_rate_hz=self.frame_rate_hz,
            annotation_step_s=self.annotation_step_s,
            pedestrians=self.pedestrians or None,
        )

    def start_time_s(self, times_s, rng, **world) -> float:
        """[s] The recording's time that becomes t = 0 in the trial whose motion is generated at
        ``times_s`` (T,) [s] from ``rng`` (``world`` as for :meth:`generate`, with ``robot_start`` for
        ``clear_radius_m``): ``start_s``, or a drawn candidate (one draw from ``rng``)."""
        if self.busy_region is None:
            return 0.0 if self.start_s is None else float(self.start_s)
        return self._draw_start(self._recording(world), times_s, rng, world)

    def _check_start(self, read, start: float) -> None:
        """Refuse a fixed start [s] outside the replayed pedestrians' annotated span, which
        would replay nobody (after the last annotation) or a recording not yet begun."""
        path, recording = read
        first, last = recording.span_s()
        if first - TIME_SLACK_S <= start <= last + TIME_SLACK_S:
            return
        given = f"{start:g} s" if self.start_s is not None else "left out, so the start is 0 s, which"
        where = "after the last annotation" if start > last else "before the first annotation"
        whose = "the replayed pedestrians'" if self.pedestrians else "the recording's"
        raise ConfigError(
            str(path),
            "start_s",
            f"{given} is {where}: expected a start inside {whose} annotated span, t = {first:g} to {last:g} s "
            f"(frames {first * recording.frame_rate_hz:.0f} to {last * recording.frame_rate_hz:.0f} "
            f"at {recording.frame_rate_hz:g} Hz)",
        )

    def _draw_start(self, read, times_s, rng, world: dict[str, Any]) -> float:
        path, recording = read
        dx, dy = self.offset_m
        x_min, y_min, x_max, y_max = self.busy_region  # type: ignore[misc]
        robot = world.get("robot_start")
        if self.clear_radius_m > 0 and robot is None:
            raise ConfigError(
                str(path),
                "clear_radius_m",
                "expected the robot's start from the simulator (world['robot_start']), found none",
            )
        region = BusyRegion(
            (x_min - dx, y_min - dy, x_max - dx, y_max - dy),
            self.min_people,
            None if robot is None else (float(robot[0]) - dx, float(robot[1]) - dy),
            self.clear_radius_m,
        )
        times = np.asarray(times_s, dtype=float)
        duration = float(times[-1] - times[0])
        candidates = busy_instants(recording, region, duration_s=duration, min_gap_s=self.min_gap_s)
        if candidates.size == 0:
            wanted = f"busy_region = {list(self.busy_region)} (after offset_m), min_people = {self.min_people}"  # type: ignore[arg-type]
            if self.clear_radius_m > 0:
                wanted += f", clear_radius_m = {self.clear_radius_m:g}"
            raise ConfigError(
                str(path),
                "busy_region",
                f"expected an annotated instant with {wanted} and {duration:g} s of recording after it, found none: "
                f"{describe_busiest(recording, region, duration_s=duration)}",
            )
        return float(candidates[rng.integers(candidates.size)])

    def generate(self, start_positions, times_s, rng, **world):
        read = self._recording(world)
        if self.busy_region is None:
            start = 0.0 if self.start_s is None else float(self.start_s)
            self._check_start(read, start)
        else:
            start = self._draw_start(read, times_s, rng, world)
        times = np.asarray(times_s, dtype=float) + start
        positions = read[1].positions_at(times)  # (P, T, 2), NaN where absent
        keep = np.isfinite(positions[:, :, 0]).any(axis=1)
        return positions[keep] + np.asarray(self.offset_m)


@hookimpl
def register_motion_models() -> list[type[MotionModel]]:
    return [ConstantVelocity, RandomHeading, Waypoints, Replay]
