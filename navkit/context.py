"""The per-tick context that constraints and cost terms read. One immutable object per tick."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.obstacles import ObstacleObservations, Prediction
from navkit.angles import wrap_angle
from navkit.robot import RobotLimits, RobotState
from navkit.window import DynamicWindow


#: Sweep distances are computed exactly below this surface distance [m] (see TickContext).
SWEEP_EXACT_BELOW_M = 1.0
#: Elements of one block of candidate x step x obstacle temporaries in
#: :meth:`TickContext.nearest_obstacle` (2^17 float64: 1 MiB, within a core's L2 cache;
#: the default 231 candidates x 20 steps x 12 obstacles make one block).
_BLOCK_ELEMENTS = 1 << 17


def _frozen_throughout(a: object) -> bool:
    """Whether ``a`` is a float array that neither it nor any array it views can write to."""
    if not (isinstance(a, np.ndarray) and a.dtype == float):
        return False
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    return True


def _read_only(a: NDArray) -> NDArray:
    """A read-only view of ``a`` whose owner is read-only too, so that the flag cannot be
    turned back on through the view."""
    owner = a
    while isinstance(owner.base, np.ndarray):
        owner = owner.base
    owner.setflags(write=False)
    view = a.view()
    view.setflags(write=False)
    return view


def check_prediction_widening(inflation_sigmas: float, growth: float, growth_max_m: float) -> None:
    """The parameters of :meth:`TickContext.widen_prediction`, checked: each a finite number >= 0."""
    for name, value in (("inflation_sigmas", inflation_sigmas), ("growth", growth), ("growth_max_m", growth_max_m)):
        if not (value >= 0 and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number >= 0, found {value!r}")


def _centre_distance(trajectories: NDArray, obstacle_x: NDArray, obstacle_y: NDArray) -> NDArray:
    """(K, H, N) distances from rollout positions (K, H, 3) to obstacle centres given as
    (N, 1, 1) or (N, 1, H) coordinates.

    Computed obstacle-major, (N, K, H) in memory, and returned as a (K, H, N) view:
    reductions over obstacles then run over contiguous slabs, several times faster than
    over a short last axis.
    """
    dx = trajectories[None, :, :, 0] - obstacle_x
    dy = trajectories[None, :, :, 1] - obstacle_y
    dx *= dx
    dy *= dy
    dx += dy
    return np.moveaxis(np.sqrt(dx, out=dx), 0, 2)


@dataclass(frozen=True, eq=False)
class TickContext:
    """Everything one planning tick knows, shared read-only by every constraint and cost term.

    Attributes
    ----------
    now_s: the tick's instant [s].
    state: the robot's state now.
    limits: the robot's limits.
    goal: (2,) goal position x, y [m].
    candidates: (K, 2) each candidate's first command, v [m/s], omega [rad/s].
    time_axis: (H,) rollout instants as seconds after ``now_s``.
    trajectories: (K, H, 3) rolled-out poses x [m], y [m], theta [rad] at ``time_axis``.
    controls: (K, H, 2) each candidate's control sequence, v [m/s], omega [rad/s], row h
        held during step h (ending at time_axis[h]). None (default): each candidate holds
        its first command, as the DWA generators' candidates do.
    obstacles: the predictor's tracks now (see ``Predictor.tracked``): the observed
        obstacles, then any coasted ones, at its estimate of their current positions; N.
    prediction: the predictor's output on ``now_s + time_axis``: positions (N, H, 2).
    window: the dynamic window the candidates were sampled from.
    static_geometry: a shapely geometry of walls and fixed objects, or None.

    Derived arrays (computed on first use, then shared by every component) are read-only:
    ``distance_to_current`` and ``distance_to_predicted``, both (K, H, N) surface-to-surface
    distances [m] (centre distance minus robot radius minus obstacle radius), and their
    minimum over obstacles, ``nearest_current`` and ``nearest_predicted`` (K, H); the
    closest approach during each rollout step, ``sweep_distance_to_current`` and
    ``sweep_distance_to_predicted`` (K, H, N); ``goal_distance_along_rollout`` (K, H);
    bearings and distances at the rollout's final instant, ``final_bearing_to_predicted``
    and ``final_centre_distance_to_predicted`` (K, N); ``predicted_speed`` (N,) and
    :meth:`look_ahead_margin` (1, H, N), how far a prediction may be off.
    """

    now_s: float
    state: RobotState
    limits: RobotLimits
    goal: NDArray[np.float64]
    candidates: NDArray[np.float64]
    time_axis: NDArray[np.float64]
    trajectories: NDArray[np.float64]
    obstacles: ObstacleObservations
    prediction: Prediction
    window: DynamicWindow
    static_geometry: Any = None
    controls: Any = None

    def __post_init__(self) -> None:
        for name in ("goal", "candidates", "time_axis", "trajectories", "controls"):
            a = getattr(self, name)
            if name == "controls" and a is None:  # each candidate holds its first command
                a = np.broadcast_to(self.candidates[:, None, :], (self.candidates.shape[0], self.time_axis.shape[0], 2))
            # An array whose memory is already read-only throughout is shared, not copied again.
            if not _frozen_throughout(a):
                a = np.array(a, dtype=float, copy=True)
            object.__setattr__(self, name, _read_only(a))
        k, h = self.candidates.shape[0], self.time_axis.shape[0]
        if self.trajectories.shape != (k, h, 3):
            raise ValueError(f"TickContext.trajectories: expected shape {(k, h, 3)}, found {self.trajectories.shape}")
        if self.controls.shape != (k, h, 2):
            raise ValueError(f"TickContext.controls: expected shape {(k, h, 2)}, found {self.controls.shape}")
        if len(self.prediction) != len(self.obstacles) or self.prediction.positions.shape[1] != h:
            raise ValueError(
                f"TickContext.prediction: expected positions of shape {(len(self.obstacles), h, 2)}, "
                f"found {self.prediction.positions.shape}"
            )

    @property
    def d_safe(self) -> float:
        """Safety distance d_safe [m] of the robot (v_max / 4 unless set)."""
        return self.limits.d_safe

    @property
    def final_poses(self) -> NDArray[np.float64]:
        """(K, 3) each rollout's last pose."""
        return self.trajectories[:, -1, :]

    @cached_property
    def static_sweep_distance(self) -> NDArray[np.float64]:
        """(K, H) distance [m] from the robot's surface to the static geometry during each
        rollout step (the segment from the previous pose, or the start, to pose h), from
        shapely's vectorised distance; +inf everywhere when there is no static geometry."""
        k, h, _ = self.trajectories.shape
        if self.static_geometry is None:
            return _read_only(np.full((k, h), np.inf))
        ends = self.trajectories[:, :, :2]
        starts = np.concatenate([np.broadcast_to(self.state.position, (k, 1, 2)), ends[:, :-1]], axis=1)
        segments = shapely.linestrings(np.stack([starts, ends], axis=2).reshape(k * h, 2, 2))
        distance = shapely.distance(segments, self.static_geometry).reshape(k, h) - self.limits.radius_m
        return _read_only(distance)

    @cached_property
    def mean_speed(self) -> NDArray[np.float64]:
        """(K,) time-weighted mean commanded speed v [m/s] of each candidate over the horizon;
        exactly the first command's for a candidate that holds it (computed as the first
        value plus the mean change from it)."""
        v = self.controls[:, :, 0]
        dt = np.diff(np.concatenate([[0.0], self.time_axis]))
        return _read_only(v[:, 0] + np.average(v - v[:, :1], axis=1, weights=dt))

    @cached_property
    def goal_distance_along_rollout(self) -> NDArray[np.float64]:
        """(K, H) distance [m] from each rollout pose to the goal."""
        return _read_only(np.hypot(self.trajectories[:, :, 0] - self.goal[0], self.trajectories[:, :, 1] - self.goal[1]))

    @cached_property
    def contact_distance(self) -> NDArray[np.float64]:
        """(N,) centre distance [m] at which the robot touches each obstacle."""
        return _read_only(self.limits.radius_m + self.obstacles.radii)

    @cached_property
    def centre_distance_to_current(self) -> NDArray[np.float64]:
        """(K, H, N) centre distance [m] from each rollout pose to each obstacle's current position."""
        positions = self.obstacles.positions
        return _read_only(_centre_distance(self.trajectories, positions[:, 0, None, None], positions[:, 1, None, None]))

    @cached_property
    def centre_distance_to_predicted(self) -> NDArray[np.float64]:
        """(K, H, N) centre distance [m] from each rollout pose to each obstacle's predicted
        position at the same instant (time-aligned)."""
        predicted = self.prediction.positions  # (N, H, 2)
        return _read_only(_centre_distance(self.trajectories, predicted[:, None, :, 0], predicted[:, None, :, 1]))

    @cached_property
    def distance_to_current(self) -> NDArray[np.float64]:
        """(K, H, N) surface distance [m] to the obstacles' current positions; < 0 is overlap."""
        return _read_only(self.centre_distance_to_current - self.contact_distance)

    @cached_property
    def distance_to_predicted(self) -> NDArray[np.float64]:
        """(K, H, N) surface distance [m] to the obstacles' predicted positions; < 0 is overlap."""
        return _read_only(self.centre_distance_to_predicted - self.contact_distance)

    @cached_property
    def sweep_distance_to_current(self) -> NDArray[np.float64]:
        """(K, H, N) least surface distance [m] to each obstacle's current position during
        each rollout step (from the previous pose, or the start, to pose h): the closest
        approach of a straight segment, so contacts between samples are not missed.
        Exact wherever it is below :data:`SWEEP_EXACT_BELOW_M`; above that, the lesser of
        the step's two sampled distances."""
        positions = self.obstacles.positions
        path = np.broadcast_to(positions[:, None, :], (len(positions), self.time_axis.shape[0], 2))
        return self._sweep_distance(self.distance_to_current, path)

    @cached_property
    def sweep_distance_to_predicted(self) -> NDArray[np.float64]:
        """(K, H, N) least surface distance [m] to each obstacle during each rollout step,
        both moving straight between consecutive predicted instants (the prediction starts
        at the obstacle's observed position): the exact closest approach of the relative
        motion, so a fast crossing between two samples is not missed. Exact wherever it is
        below :data:`SWEEP_EXACT_BELOW_M`; above that, the lesser sampled distance."""
        return self._sweep_distance(self.distance_to_predicted, self.prediction.positions)

    def _sweep_distance(self, sampled: NDArray[np.float64], obstacle_path: NDArray[np.float64]) -> NDArray[np.float64]:
        k, h, n = sampled.shape
        if n == 0:
            return sampled
        return _read_only(self._sweep_block(sampled, 0, obstacle_path, self._half_step(obstacle_path)))

    def _half_step(self, obstacle_path: NDArray[np.float64]) -> float:
        """Half the largest relative displacement [m] of robot and obstacle in one rollout step:
        within a step every point lies within it of an end (over the whole batch)."""
        dt = np.diff(np.concatenate([[0.0], self.time_axis])).max()
        obstacle_steps = np.diff(np.concatenate([self.obstacles.positions[:, None, :], obstacle_path], axis=1), axis=1)
        return 0.5 * (np.abs(self.controls[:, :, 0]).max() * dt + np.hypot(obstacle_steps[..., 0], obstacle_steps[..., 1]).max())

    def _sweep_block(
        self, sampled: NDArray[np.float64], first: int, obstacle_path: NDArray[np.float64], half_step: float
    ) -> NDArray[np.float64]:
        """The swept distances (b, H, N) of candidates ``first .. first + b`` from their sampled
        distances ``sampled`` (b, H, N): the lesser of each step's two ends, replaced by the
        exact closest approach wherever it is below :data:`SWEEP_EXACT_BELOW_M`."""
        b, h, n = sampled.shape
        here = self.state.position
        start = np.hypot(here[0] - self.obstacles.positions[:, 0], here[1] - self.obstacles.positions[:, 1]) - self.contact_distance
        before = np.concatenate([np.broadcast_to(start, (b, 1, n)), sampled[:, :-1, :]], axis=1)
        lesser = np.minimum(before, sampled)
        # Within a step every point lies within half the relative displacement of an end, so
        # steps whose ends are both far cannot come closer than SWEEP_EXACT_BELOW_M.
        kk, hh, nn = np.nonzero(lesser - half_step < SWEEP_EXACT_BELOW_M)
        if kk.size:
            trajectories = self.trajectories[first:first + b]
            robot_end = trajectories[kk, hh, :2]
            robot_start = np.where((hh > 0)[:, None], trajectories[kk, np.maximum(hh - 1, 0), :2], here)
            obstacle_end = obstacle_path[nn, hh]
            obstacle_start = np.where((hh > 0)[:, None], obstacle_path[nn, np.maximum(hh - 1, 0)], self.obstacles.positions[nn])
            a = robot_start - obstacle_start
            d = (robot_end - obstacle_end) - a
            length2 = np.einsum("ij,ij->i", d, d)
            s = np.clip(-np.einsum("ij,ij->i", a, d) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
            closest = a + s[:, None] * d
            lesser[kk, hh, nn] = np.hypot(closest[:, 0], closest[:, 1]) - self.contact_distance[nn]
        return lesser

    def nearest_obstacle(
        self,
        positions: Literal["current", "predicted"],
        *,
        measure: Literal["surface", "centre"] = "surface",
        between_steps: bool = False,
        inflation_sigmas: float = 0.0,
        growth: float = 0.0,
        growth_max_m: float = 1.0,
        rows: bool = False,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64] | None]:
        """The nearest obstacle at each rollout step, without building (K, H, N) arrays.

        positions: the obstacles' ``"current"`` or (time-aligned) ``"predicted"`` positions.
        measure: ``"surface"`` distance (centre distance less both radii) or ``"centre"``.
        between_steps: the least distance during each step (as :attr:`sweep_distance_to_current`
        and :attr:`sweep_distance_to_predicted`; surface only) rather than at its end.
        inflation_sigmas, growth, growth_max_m: widen the prediction first, as
        :meth:`widen_prediction` (predicted positions only).
        rows: also return which obstacle is nearest (costs one more pass).

        Returns (distance, row): (K, H) the least distance [m] over obstacles (+inf without
        any) and, with ``rows``, (K, H) the row of the obstacle it belongs to in
        :attr:`obstacles` (the first on ties; 0 without any), else None. Identical, bit for
        bit, to the minimum and argmin over obstacles of the corresponding (K, H, N) arrays,
        which it computes a block of candidates at a time (each block's temporaries small
        enough to stay in cache). Results are cached per argument set, and read-only; a
        between-steps pass caches the sampled surface minimum of the same positions too.
        """
        key = (positions, measure, between_steps, float(inflation_sigmas), float(growth), float(growth_max_m))
        cache = self.__dict__.setdefault("_nearest_cache", {})
        if key in cache and (cache[key][1] is not None or not rows):
            return cache[key]
        if positions not in ("current", "predicted") or measure not in ("surface", "centre"):
            raise ValueError(f"nearest_obstacle: positions {positions!r} and measure {measure!r}; expected current|predicted and surface|centre")
        widening = inflation_sigmas > 0 or growth > 0
        if (between_steps and measure != "surface") or (widening and positions != "predicted"):
            raise ValueError("nearest_obstacle: between_steps needs measure='surface'; widening needs positions='predicted'")
        k, h = self.candidates.shape[0], self.time_axis.shape[0]
        n = len(self.obstacles)
        distance = np.full((k, h), np.inf)
        row = np.zeros((k, h), dtype=np.int64) if rows else None
        sampled_key = (positions, "surface", False, 0.0, 0.0, 1.0)
        keep_sampled = between_steps and sampled_key not in cache
        sampled = np.full((k, h), np.inf) if keep_sampled else None
        if n:
            if positions == "current":
                obstacle_x, obstacle_y = self.obstacles.positions[:, 0, None, None], self.obstacles.positions[:, 1, None, None]
                path = np.broadcast_to(self.obstacles.positions[:, None, :], (n, h, 2))
            else:
                predicted = self.prediction.positions
                obstacle_x, obstacle_y = predicted[:, None, :, 0], predicted[:, None, :, 1]
                path = predicted
            terms = self._widening(inflation_sigmas, growth, growth_max_m)
            half_step = self._half_step(path) if between_steps else 0.0
            block = max(1, _BLOCK_ELEMENTS // (h * n))
            for first in range(0, k, block):
                d = _centre_distance(self.trajectories[first:first + block], obstacle_x, obstacle_y)
                if measure == "surface":
                    d = d - self.contact_distance
                if keep_sampled:
                    sampled[first:first + block] = d.min(axis=2)
                if between_steps:
                    d = self._sweep_block(d, first, path, half_step)
                for term in terms:
                    d = d - term
                if rows:
                    nearest = np.argmin(d, axis=2)
                    row[first:first + block] = nearest
                    distance[first:first + block] = np.take_along_axis(d, nearest[:, :, None], axis=2)[:, :, 0]
                else:
                    distance[first:first + block] = d.min(axis=2)
        result = (_read_only(distance), None if row is None else _read_only(row))
        cache[key] = result
        if keep_sampled:
            cache[sampled_key] = (_read_only(sampled), None)
        return result

    @cached_property
    def predicted_sigma(self) -> NDArray[np.float64]:
        """(K=1, H, N) broadcastable standard deviation [m] of each predicted position along its
        worst direction (square root of the covariance's largest eigenvalue); zeros when the
        predictor gives no covariance."""
        n, h = len(self.prediction), self.time_axis.shape[0]
        cov = self.prediction.covariance
        if cov is None:
            return _read_only(np.zeros((1, h, n)))
        a, b, c = cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1]  # (N, H)
        largest = 0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b)
        return _read_only(np.sqrt(np.maximum(largest, 0.0)).T[None, :, :])

    @cached_property
    def predicted_speed(self) -> NDArray[np.float64]:
        """(N,) mean speed [m/s] of each obstacle along its prediction: the distance from its
        tracked position now to its predicted position at the horizon, over the horizon."""
        end = self.prediction.positions[:, -1, :] - self.obstacles.positions
        return _read_only(np.hypot(end[:, 0], end[:, 1]) / self.time_axis[-1])

    def look_ahead_margin(self, growth: float, max_m: float) -> NDArray[np.float64]:
        """(1, H, N) how far [m] each obstacle may be from its prediction at each rollout
        instant: ``min(growth * speed * t, max_m)``, with ``speed`` its predicted speed
        (:attr:`predicted_speed`) and t the look-ahead time [s]. growth is a fraction of
        the obstacle's speed. An obstacle at speed s that turns by an angle phi at once is
        2 s t sin(phi / 2) from its linear prediction t seconds later: growth 1 covers turns
        up to 60 degrees, 2 any turn, a full reversal; 0: the prediction is taken as exact.
        A still obstacle gets no margin."""
        margin = growth * self.time_axis[None, :, None] * self.predicted_speed[None, None, :]
        return _read_only(np.minimum(margin, max_m))

    def widen_prediction(
        self, distance: NDArray[np.float64], inflation_sigmas: float, growth: float, growth_max_m: float
    ) -> NDArray[np.float64]:
        """``distance`` (K, H, N) [m] to the predicted positions, less how far each prediction
        may be off: ``inflation_sigmas`` standard deviations (:attr:`predicted_sigma`), then
        :meth:`look_ahead_margin` with ``growth`` and ``growth_max_m``. Zeros leave it as it is
        (the same array). Shared by ``predicted_collision`` and ``future_clearance``."""
        for term in self._widening(inflation_sigmas, growth, growth_max_m):
            distance = distance - term
        return distance

    def _widening(self, inflation_sigmas: float, growth: float, growth_max_m: float) -> list[NDArray[np.float64]]:
        """The (1, H, N) amounts [m] :meth:`widen_prediction` subtracts, in the order it does."""
        terms = []
        if inflation_sigmas > 0:
            terms.append(inflation_sigmas * self.predicted_sigma)
        if growth > 0:
            terms.append(self.look_ahead_margin(growth, growth_max_m))
        return terms

    @property
    def nearest_current(self) -> NDArray[np.float64]:
        """(K, H) least surface distance [m] over obstacles at their current positions, per
        rollout step; +inf where there is no obstacle (:meth:`nearest_obstacle`)."""
        return self.nearest_obstacle("current")[0]

    @property
    def nearest_predicted(self) -> NDArray[np.float64]:
        """(K, H) least surface distance [m] over obstacles at their predicted positions
        (time-aligned), per rollout step; +inf where there is no obstacle (:meth:`nearest_obstacle`)."""
        return self.nearest_obstacle("predicted")[0]

    @cached_property
    def final_offset_to_predicted(self) -> NDArray[np.float64]:
        """(K, N, 2) vector [m] from each rollout's final position to each obstacle's
        predicted position at the rollout's final instant."""
        return _read_only(self.prediction.positions[None, :, -1, :] - self.final_poses[:, None, :2])

    @cached_property
    def final_bearing_to_predicted(self) -> NDArray[np.float64]:
        """(K, N) bearing [rad] in [-pi, pi) of each obstacle's predicted position at the
        rollout's end, relative to the rollout's final heading (positive to the left)."""
        offset = self.final_offset_to_predicted
        absolute = np.arctan2(offset[..., 1], offset[..., 0])
        return _read_only(wrap_angle(absolute - self.final_poses[:, 2:3]))

    @cached_property
    def final_centre_distance_to_predicted(self) -> NDArray[np.float64]:
        """(K, N) centre distance [m] between each rollout's final position and each
        obstacle's predicted position at that instant."""
        offset = self.final_offset_to_predicted
        return _read_only(np.hypot(offset[..., 0], offset[..., 1]))
