"""The per-tick context that constraints and cost terms read. One immutable object per tick."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal, TypeVar

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit import kernels
from navkit.errors import NavkitError
from navkit.kernels import centre_distance, start_distance, sweep_block
from navkit.plugin import pruning
from navkit.plugin.angles import wrap_angle
from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.window import DynamicWindow

#: Elements of one block of candidate x step x obstacle temporaries in the numpy pass of
#: :meth:`TickContext.nearest_obstacle` (2^15 float64: 256 KiB, within a core's L2 cache;
#: the default 242 candidates x 20 steps x 12 obstacles make two blocks). On the machine of
#: docs/benchmarks.md, 1 MiB blocks made the pass at 1000 obstacles about 25 % slower.
_BLOCK_ELEMENTS = 1 << 15

_ScalarT = TypeVar("_ScalarT", bound=np.generic)


def _frozen_throughout(a: object) -> bool:
    """Whether ``a`` is a float array that neither it nor any array it views can write to."""
    if not (isinstance(a, np.ndarray) and a.dtype == float):
        return False
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        a = a.base
    return True


def _read_only(a: NDArray[_ScalarT]) -> NDArray[_ScalarT]:
    """A read-only view of ``a`` whose owner is read-only too, so that the flag cannot be
    turned back on through the view."""
    owner = a
    while isinstance(owner.base, np.ndarray):
        owner = owner.base
    if owner.base is not None:
        # Memory held by another object (a compiled kernel's buffer): a view of it could
        # be made writable again through that object, so the context keeps its own copy.
        a = owner = np.array(a)
    owner.setflags(write=False)
    view = a.view()
    view.setflags(write=False)
    return view


def check_prediction_widening(inflation_sigmas: float, growth: float, growth_max_m: float) -> None:
    """The parameters of :meth:`TickContext.widen_prediction`, checked: each a finite number >= 0."""
    for name, value in (("inflation_sigmas", inflation_sigmas), ("growth", growth), ("growth_max_m", growth_max_m)):
        if not (value >= 0 and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number >= 0, found {value!r}")


#: The largest (K, H, N) array [bytes] a context builds (the full distance arrays, for
#: plugins that read them): beyond it, reading one is an error that gives the size.
MAX_FULL_ARRAY_BYTES = 2 * 1024**3
#: :meth:`TickContext.nearest_obstacle` prunes obstacles from this many candidate x step x
#: obstacle elements on, per kernel (:mod:`navkit.kernels`): below it, the bounds cost more
#: than the distances they would save (the results are the same either way).
PRUNE_FROM_ELEMENTS = {"numpy": 20_000, "numba": 80_000}
#: From this many obstacles on, :meth:`TickContext.final_matches` prunes (candidate, obstacle)
#: pairs; below it, it reads every pair (the same values, found faster that way).
FINAL_PAIRS_FROM_OBSTACLES = 40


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
    control_period_s: the time between ticks [s] (the first command is executed this long
        before the next tick re-plans), or None where the caller does not say (then one
        rollout step).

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
    control_period_s: float | None = None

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
        if self.control_period_s is not None and not (
            self.control_period_s > 0 and math.isfinite(self.control_period_s)
        ):
            raise ValueError(
                "TickContext.control_period_s: expected a finite positive number of seconds or None, "
                f"found {self.control_period_s!r}"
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
        return _read_only(
            np.hypot(self.trajectories[:, :, 0] - self.goal[0], self.trajectories[:, :, 1] - self.goal[1])
        )

    @cached_property
    def closest_goal_distance(self) -> NDArray[np.float64]:
        """(K,) each rollout's closest approach [m] to the goal: the least of
        :attr:`goal_distance_along_rollout` over its poses, the same bits
        (:func:`navkit.kernels.closest_approach`), without that (K, H) array under the
        compiled kernel."""
        if "goal_distance_along_rollout" in self.__dict__:
            return _read_only(self.goal_distance_along_rollout.min(axis=1))
        return _read_only(kernels.closest_approach(self.trajectories, self.goal))

    @cached_property
    def contact_distance(self) -> NDArray[np.float64]:
        """(N,) centre distance [m] at which the robot touches each obstacle."""
        return _read_only(self.limits.radius_m + self.obstacles.radii)

    def _check_full_size(self, name: str, steps: bool = True) -> None:
        """Refuse, before allocating, a (K, H, N) array (``steps``) or a (K, N) one larger than
        :data:`MAX_FULL_ARRAY_BYTES`."""
        k, h, n = self.candidates.shape[0], self.time_axis.shape[0], len(self.obstacles)
        size = 8 * k * (h if steps else 1) * n
        if size > MAX_FULL_ARRAY_BYTES:
            dims = f"{k} candidates x {h} steps x {n} obstacles" if steps else f"{k} candidates x {n} obstacles"
            way = "read nearest_obstacle() (per-step minima, no such array) or plan" if steps else "plan"
            raise NavkitError(
                f"TickContext.{name}: {dims} would take {size / 1024**2:.1f} MiB; "
                f"the limit is {MAX_FULL_ARRAY_BYTES / 1024**2:.0f} MiB: {way} with fewer candidates or obstacles"
            )

    @cached_property
    def centre_distance_to_current(self) -> NDArray[np.float64]:
        """(K, H, N) centre distance [m] from each rollout pose to each obstacle's current position."""
        self._check_full_size("centre_distance_to_current")
        positions = self.obstacles.positions
        return _read_only(centre_distance(self.trajectories, positions[:, 0, None, None], positions[:, 1, None, None]))

    @cached_property
    def centre_distance_to_predicted(self) -> NDArray[np.float64]:
        """(K, H, N) centre distance [m] from each rollout pose to each obstacle's predicted
        position at the same instant (time-aligned)."""
        self._check_full_size("centre_distance_to_predicted")
        predicted = self.prediction.positions  # (N, H, 2)
        return _read_only(centre_distance(self.trajectories, predicted[:, None, :, 0], predicted[:, None, :, 1]))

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
        swept = sweep_block(
            sampled,
            self.trajectories,
            self.state.position,
            self.obstacles.positions,
            obstacle_path,
            self.contact_distance,
            self._half_step(obstacle_path),
        )
        return _read_only(swept)

    def _half_step(self, obstacle_path: NDArray[np.float64]) -> float:
        """Half the largest relative displacement [m] of robot and obstacle in one rollout step:
        within a step every point lies within it of an end (over the whole batch). Cached per
        obstacle path (the current positions' or the prediction's)."""
        cache: dict[str, float] = self.__dict__.setdefault("_half_step_cache", {})
        key = "predicted" if obstacle_path is self.prediction.positions else "current"
        if key not in cache:
            obstacle_steps = np.diff(
                np.concatenate([self.obstacles.positions[:, None, :], obstacle_path], axis=1), axis=1
            )
            cache[key] = 0.5 * (self._robot_step_m + np.hypot(obstacle_steps[..., 0], obstacle_steps[..., 1]).max())
        return cache[key]

    @cached_property
    def _robot_step_m(self) -> float:
        """The longest distance [m] any candidate can cover in one rollout step: its fastest
        commanded speed times the longest step."""
        dt = np.diff(np.concatenate([[0.0], self.time_axis])).max()
        return float(np.abs(self.controls[:, :, 0]).max() * dt)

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
        rows: also return which obstacle is nearest.

        Returns (distance, row): (K, H) the least distance [m] over obstacles (+inf without
        any) and, with ``rows``, (K, H) the row of the obstacle it belongs to in
        :attr:`obstacles` (the first on ties; 0 without any), else None. Identical, bit for
        bit, to the minimum and argmin over obstacles of the corresponding (K, H, N) arrays.

        Two things make it cheaper than those arrays. Obstacles that cannot be the nearest
        at any step are left out first (:meth:`obstacles_that_may_be_nearest`: bounds from
        each step's box around every candidate's position). The rest are passed a block of
        candidates at a time, each block's temporaries small enough to stay in cache, by
        :func:`navkit.kernels.nearest_pass` (numpy, or the compiled kernel of
        ``navkit[fast]`` where it is installed; both give the same bits). Results are cached
        per argument set, and read-only; a between-steps pass caches the sampled surface
        minimum of the same positions too, and predicted positions that are the current
        ones bit for bit (a ``static`` predictor's) are measured once, as the current ones.
        """
        key = (positions, measure, between_steps, float(inflation_sigmas), float(growth), float(growth_max_m))
        cache: dict[
            tuple[str, str, bool, float, float, float], tuple[NDArray[np.float64], NDArray[np.int64] | None]
        ] = self.__dict__.setdefault("_nearest_cache", {})
        if key in cache and (cache[key][1] is not None or not rows):
            return cache[key]
        if positions not in ("current", "predicted") or measure not in ("surface", "centre"):
            raise ValueError(
                f"nearest_obstacle: positions {positions!r} and measure {measure!r}; "
                "expected current|predicted and surface|centre"
            )
        widening = inflation_sigmas > 0 or growth > 0
        if (between_steps and measure != "surface") or (widening and positions != "predicted"):
            raise ValueError(
                "nearest_obstacle: between_steps needs measure='surface'; widening needs positions='predicted'"
            )
        if positions == "predicted" and not widening and self._prediction_holds_still:
            # The same positions, so the same bits: one pass serves both.
            return self.nearest_obstacle("current", measure=measure, between_steps=between_steps, rows=rows)
        k, h = self.candidates.shape[0], self.time_axis.shape[0]
        n = len(self.obstacles)
        sampled_key = (positions, "surface", False, 0.0, 0.0, 1.0)
        keep_sampled = between_steps and sampled_key not in cache
        if not n:
            distance, row, sampled = np.full((k, h), np.inf), np.zeros((k, h), dtype=np.int64), np.full((k, h), np.inf)
        else:
            path = self._obstacle_path(positions)
            terms = self._widening(inflation_sigmas, growth, growth_max_m)
            half_step = self._half_step(path) if between_steps else 0.0
            if k * h * n >= PRUNE_FROM_ELEMENTS[kernels.selected_kernel()]:
                kept = self.obstacles_that_may_be_nearest(
                    positions,
                    measure=measure,
                    between_steps=between_steps,
                    inflation_sigmas=inflation_sigmas,
                    growth=growth,
                    growth_max_m=growth_max_m,
                    also_sampled=keep_sampled,
                )
                if kept.size == 0:  # bounds that prove nothing (not finite): keep every obstacle
                    kept = np.arange(n)
            else:
                kept = np.arange(n)
            distance, row, sampled = kernels.nearest_pass(
                self.trajectories,
                self.state.position,
                self.obstacles.positions[kept],
                path[kept],
                self.contact_distance[kept],
                [term[0][:, kept] for term in terms],
                surface=measure == "surface",
                between_steps=between_steps,
                half_step=half_step,
                rows=rows,
                sampled=keep_sampled,
                block_elements=_BLOCK_ELEMENTS,
            )
            if rows:
                row = kept[row]
        result = (_read_only(distance), _read_only(row) if rows else None)
        cache[key] = result
        if keep_sampled:
            cache[sampled_key] = (_read_only(sampled), None)
        return result

    @cached_property
    def _prediction_holds_still(self) -> bool:
        """Whether every predicted position is its obstacle's current position, bit for bit
        (a ``static`` predictor's): then distances to the predicted positions are those to
        the current ones, and :meth:`nearest_obstacle` measures them once."""
        predicted = np.ascontiguousarray(self.prediction.positions, dtype=float)
        held = np.ascontiguousarray(np.broadcast_to(self.obstacles.positions[:, None, :], predicted.shape), dtype=float)
        return bool(np.array_equal(predicted.view(np.uint64), held.view(np.uint64)))

    def _obstacle_path(self, positions: Literal["current", "predicted"]) -> NDArray[np.float64]:
        """(N, H, 2) where each obstacle is at each rollout instant: its current position
        throughout (a broadcast view), or its prediction."""
        if positions == "current":
            return np.broadcast_to(
                self.obstacles.positions[:, None, :], (len(self.obstacles), self.time_axis.shape[0], 2)
            )
        return self.prediction.positions

    @cached_property
    def _step_boxes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(H, 2) the least and (H, 2) the greatest x, y [m] over every candidate's position at
        each rollout step (:func:`navkit.plugin.pruning.step_boxes`)."""
        return pruning.step_boxes(self.trajectories)

    def obstacles_that_may_be_nearest(
        self,
        positions: Literal["current", "predicted"],
        *,
        measure: Literal["surface", "centre"] = "surface",
        between_steps: bool = False,
        inflation_sigmas: float = 0.0,
        growth: float = 0.0,
        growth_max_m: float = 1.0,
        also_sampled: bool = False,
    ) -> NDArray[np.intp]:
        """Rows (ascending) of the obstacles that may be the nearest, in the sense of
        :meth:`nearest_obstacle` with the same arguments, for some candidate at some step.

        Exact pruning (:func:`navkit.plugin.pruning.obstacles_that_may_be_nearest`): at step
        h every candidate's position lies in the box of :attr:`_step_boxes`, so an obstacle's
        distance to it lies between its distance to the box and to the box's farthest corner
        (less the radii for surface distance, less the prediction's widening; for
        ``between_steps``, the least over the step's two ends, and the lower bound less half
        the step's largest relative displacement, the bound that
        :attr:`sweep_distance_to_predicted` rests on). An obstacle whose lower bound exceeds
        the least upper bound at every step is never the nearest, nor tied with it, and
        leaving it out changes neither the least distance nor which row it belongs to.
        also_sampled: keep too what the sampled surface distance (no sweep, no widening)
        may need, for the pass that computes both.
        """
        path = self._obstacle_path(positions)
        if path.shape[0] == 0:
            return np.zeros(0, dtype=np.intp)
        start, half_step = None, 0.0
        if between_steps:
            start = start_distance(self.state.position, self.obstacles.positions, self.contact_distance)
            half_step = self._half_step(path)
        return pruning.obstacles_that_may_be_nearest(
            path,
            self._step_boxes,
            self.contact_distance if measure == "surface" else None,
            start=start,
            half_step=half_step,
            widening=[term[0].T for term in self._widening(inflation_sigmas, growth, growth_max_m)],
            also_sampled=also_sampled,
        )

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

    @cached_property
    def steady_s(self) -> NDArray[np.float64]:
        """(N,) how long [s after now] each obstacle is expected to hold its predicted course
        (``Prediction.holds_course_until_s``), at least 0; zeros where the predictor does not say."""
        until = self.prediction.holds_course_until_s
        if until is None:
            return _read_only(np.zeros(len(self.prediction)))
        return _read_only(np.maximum(until - self.now_s, 0.0))

    @cached_property
    def speed_bound_m_s(self) -> NDArray[np.float64] | None:
        """(N,) the fastest [m/s] each obstacle can move (``Prediction.max_speed_m_s``; inf
        where unbounded), or None where the predictor gives no bound."""
        bound = self.prediction.max_speed_m_s
        return None if bound is None else _read_only(np.array(bound))

    def look_ahead_margin(self, growth: float, max_m: float) -> NDArray[np.float64]:
        """(1, H, N) how far [m] each obstacle may be from its prediction at each rollout
        instant: ``min(growth * speed * (t - t0), max_m)`` once t passes t0, 0 before, with
        ``speed`` its predicted speed (:attr:`predicted_speed`), t the look-ahead time [s]
        and t0 how long it holds its course (:attr:`steady_s`: 0 unless the predictor says).
        growth is a fraction of the obstacle's speed. An obstacle at speed s that turns by
        an angle phi at once is 2 s t sin(phi / 2) from its linear prediction t seconds
        later: growth 1 covers turns up to 60 degrees, 2 any turn, a full reversal; 0: the
        prediction is taken as exact. A still obstacle gets no margin."""
        if self.prediction.holds_course_until_s is None:
            elapsed = self.time_axis[None, :, None]
        else:
            elapsed = np.maximum(self.time_axis[None, :, None] - self.steady_s[None, None, :], 0.0)
        margin = growth * elapsed * self.predicted_speed[None, None, :]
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

    def final_pairs(self, rules: Sequence[tuple[float, float, float]]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """The (candidate, obstacle) pairs that may match one of ``rules`` at the rollout's
        final instant: (P,) candidate rows and (P,) obstacle rows, each pair once, in no
        particular order. Each rule (bearing_rad, min_m, max_m) is met by an obstacle whose predicted
        position then lies within ``bearing_rad`` of the candidate's final heading
        (|:attr:`final_bearing_to_predicted`| <= bearing_rad) at a centre distance d [m] with
        min_m < d <= max_m (:attr:`final_centre_distance_to_predicted`).

        Exact pruning, for terms that sum or count over the obstacles a candidate sees
        (``risk``, ``count``): no pair left out can match a rule. The candidates are taken in
        groups of :data:`navkit.plugin.pruning.FINAL_GROUP` by final heading (the groups'
        bounds are computed once per tick and shared); a group's final positions lie in a
        box, so a distance lies between the obstacle's distance to the box and to its
        farthest corner, and the direction to the obstacle within asin(R / c) of the
        direction from the box's centre (R the box's half diagonal, c the obstacle's distance
        to that centre), the heading within the group's range
        (:func:`navkit.plugin.pruning.final_bounds`).
        """
        if len(self.obstacles) == 0 or not rules:
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
        return pruning.final_pairs(self._final_groups, rules)

    @cached_property
    def _final_groups(
        self,
    ) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], pruning.FinalBounds]:
        """The candidates grouped by final heading for :meth:`final_pairs`
        (:func:`navkit.plugin.pruning.final_groups`), shared by every term that asks for pairs."""
        return pruning.final_groups(self._final_columns)

    def final_matches(
        self, rules: Sequence[tuple[float, float, float]]
    ) -> tuple[NDArray[np.intp] | None, NDArray[np.intp] | None, NDArray[np.float64], NDArray[np.float64]]:
        """The (candidate, obstacle) pairs that may match one of ``rules`` (as
        :meth:`final_pairs`) with their final bearing [rad] and centre distance [m]: (P,)
        candidate rows, (P,) obstacle rows, (P,) :attr:`final_bearing_to_predicted` and (P,)
        :attr:`final_centre_distance_to_predicted` there. Below
        :data:`FINAL_PAIRS_FROM_OBSTACLES` obstacles every pair is returned, from those two
        (K, N) arrays (computed once and shared; pruning would cost more than it saves),
        raveled in row-major order, with None for both row arrays. Either way the values
        are the same bits."""
        self._check_full_size("final_matches", steps=False)  # the terms' (K, N) arrays
        if len(self.obstacles) < FINAL_PAIRS_FROM_OBSTACLES:
            return None, None, self.final_bearing_to_predicted.ravel(), self.final_centre_distance_to_predicted.ravel()
        kk, nn = self.final_pairs(rules)
        return (kk, nn, *self.final_view(kk, nn))

    def final_view(
        self, candidate_rows: NDArray[np.intp], obstacle_rows: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(P,) :attr:`final_bearing_to_predicted` [rad] and
        :attr:`final_centre_distance_to_predicted` [m] at the (candidate, obstacle) pairs
        given by ``candidate_rows`` and ``obstacle_rows`` (P,), computed for those pairs only:
        the same values, bit for bit, by the same operations."""
        (x, y, heading), (tx, ty) = self._final_columns
        dx = tx.take(obstacle_rows) - x.take(candidate_rows)
        dy = ty.take(obstacle_rows) - y.take(candidate_rows)
        absolute = np.arctan2(dy, dx)
        return wrap_angle(absolute - heading.take(candidate_rows)), np.hypot(dx, dy)

    @cached_property
    def _final_columns(self) -> tuple[tuple[NDArray[np.float64], ...], tuple[NDArray[np.float64], ...]]:
        """Contiguous (K,) final x, y [m] and heading [rad] of the rollouts and (N,) x, y [m]
        of the obstacles' predictions at the final instant, for :meth:`final_view`'s gathers."""
        final = self.final_poses
        target = self.prediction.positions[:, -1, :]
        return tuple(np.ascontiguousarray(final[:, i]) for i in range(3)), tuple(
            np.ascontiguousarray(target[:, i]) for i in range(2)
        )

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
