"""What the robot knows of moving obstacles: observations and predictions."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _frozen(array: ArrayLike, dtype: type, shape_name: str, ndim: int) -> NDArray[Any]:
    a: NDArray[Any] = np.array(array, dtype=dtype, copy=True)
    if a.ndim != ndim:
        raise ValueError(f"{shape_name}: expected {ndim} dimensions, found shape {a.shape}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class ObstacleObservations:
    """Obstacles as observed at one instant (by a sensor chain, or perfectly).

    Attributes
    ----------
    ids: (N,) int, track identities; stable across ticks for one obstacle, unique per tick.
    positions: (N, 2) x, y [m] of the obstacles' centres.
    radii: (N,) [m], disc radii.
    time_s: the instant the observations describe [s].

    Arrays are copied and made read-only.
    """

    ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    radii: NDArray[np.float64]
    time_s: float

    def __post_init__(self) -> None:
        raw_ids = np.asarray(self.ids)
        if raw_ids.dtype.kind not in "iu" and raw_ids.size and not np.all(np.asarray(raw_ids, dtype=float) % 1 == 0):
            raise ValueError(f"ObstacleObservations.ids: expected whole numbers, found {raw_ids.tolist()}")
        ids = _frozen(self.ids, np.int64, "ids", 1)
        positions = _frozen(
            np.reshape(self.positions, (-1, 2)) if np.size(self.positions) == 0 else self.positions,
            float,
            "positions",
            2,
        )
        radii = _frozen(self.radii, float, "radii", 1)
        n = ids.shape[0]
        if positions.shape != (n, 2) or radii.shape != (n,):
            raise ValueError(
                f"ObstacleObservations: expected ids (N,), positions (N, 2), radii (N,) with one N, "
                f"found {ids.shape}, {positions.shape}, {radii.shape}"
            )
        if len(np.unique(ids)) != n:
            raise ValueError(f"ObstacleObservations.ids: expected unique track ids, found {ids.tolist()}")
        bad = np.flatnonzero(~np.all(np.isfinite(positions), axis=1))
        if bad.size:
            raise ValueError(
                f"ObstacleObservations.positions: expected finite x, y [m], found {positions[bad[0]].tolist()} "
                f"for id {ids[bad[0]]} (row {bad[0]})"
            )
        bad = np.flatnonzero(~(np.isfinite(radii) & (radii > 0)))
        if bad.size:
            raise ValueError(
                f"ObstacleObservations.radii: expected finite positive radii [m], found {radii[bad[0]]!r} "
                f"for id {ids[bad[0]]} (row {bad[0]})"
            )
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "radii", radii)
        object.__setattr__(self, "time_s", float(self.time_s))
        if not np.isfinite(self.time_s):
            raise ValueError(f"ObstacleObservations.time_s: expected a finite time, found {self.time_s!r}")

    @classmethod
    def empty(cls, time_s: float) -> ObstacleObservations:
        """No obstacle in sight at ``time_s``."""
        return cls(np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0), time_s)

    def __len__(self) -> int:
        return int(self.ids.shape[0])


@dataclass(frozen=True, eq=False)
class Prediction:
    """Where a predictor expects the observed obstacles to be along the rollout.

    Attributes
    ----------
    ids: (N,) track ids, in the order of the predictor's tracks (the observed ones in
        observation order, then coasted ones).
    times_s: (H,) absolute instants [s] of the prediction: the rollout's time axis.
    positions: (N, H, 2) predicted centres x, y [m].
    covariance: (N, H, 2, 2) [m^2] position covariance, or None for predictors without
        uncertainty.
    holds_course_until_s: (N,) the instant [s] until which the predictor expects each
        obstacle to hold the course it predicts, so that its positions are exact until then
        (a motion that renews its course at known intervals: Case II's 0.5 s); -inf or a
        time before the prediction where it does not know, +inf where it is never off (the
        oracle). None: not known for any.
    max_speed_m_s: (N,) the fastest [m/s] each obstacle can move, where the predictor knows
        a bound (+inf where it does not); with ``holds_course_until_s`` it bounds where an
        obstacle can be (its reachable set, :mod:`navkit.plugin.contingency`). None: no bound.
    """

    ids: NDArray[np.int64]
    times_s: NDArray[np.float64]
    positions: NDArray[np.float64]
    covariance: NDArray[np.float64] | None = None
    holds_course_until_s: NDArray[np.float64] | None = None
    max_speed_m_s: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        ids = _frozen(self.ids, np.int64, "ids", 1)
        times = _frozen(self.times_s, float, "times_s", 1)
        n, h = ids.shape[0], times.shape[0]
        positions = _frozen(np.reshape(self.positions, (n, h, 2)) if n == 0 else self.positions, float, "positions", 3)
        if positions.shape != (n, h, 2):
            raise ValueError(f"Prediction.positions: expected shape {(n, h, 2)}, found {positions.shape}")
        if not np.all(np.isfinite(positions)):
            raise ValueError("Prediction.positions: expected finite values, found NaN or infinity")
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "times_s", times)
        object.__setattr__(self, "positions", positions)
        if self.covariance is not None:
            cov = _frozen(
                np.reshape(self.covariance, (n, h, 2, 2)) if n == 0 else self.covariance, float, "covariance", 4
            )
            if cov.shape != (n, h, 2, 2):
                raise ValueError(f"Prediction.covariance: expected shape {(n, h, 2, 2)}, found {cov.shape}")
            if not np.all(np.isfinite(cov)):
                raise ValueError("Prediction.covariance: expected finite values, found NaN or infinity")
            object.__setattr__(self, "covariance", cov)
        if self.holds_course_until_s is not None:
            until = _frozen(self.holds_course_until_s, float, "holds_course_until_s", 1)
            if until.shape != (n,) or np.any(np.isnan(until)):
                raise ValueError(
                    f"Prediction.holds_course_until_s: expected shape {(n,)} without NaN, found {until.shape}"
                )
            object.__setattr__(self, "holds_course_until_s", until)
        if self.max_speed_m_s is not None:
            speed = _frozen(self.max_speed_m_s, float, "max_speed_m_s", 1)
            if speed.shape != (n,) or not np.all(speed >= 0):
                raise ValueError(
                    f"Prediction.max_speed_m_s: expected shape {(n,)} of speeds >= 0 (inf: no bound), "
                    f"found {speed.shape} {speed.tolist()[:4]}"
                )
            object.__setattr__(self, "max_speed_m_s", speed)

    def __len__(self) -> int:
        return int(self.ids.shape[0])
