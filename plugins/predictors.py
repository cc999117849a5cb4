"""Built-in predictors: ``static``, ``linear`` (Hahn 2025, Eq. 1-3) and ``kalman`` (filterpy)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from numpy.typing import NDArray

import navkit
from navkit.components import Predictor
from navkit.obstacles import ObstacleObservations, Prediction


def _horizon_offsets(times_s: NDArray[np.float64], observed_at: float) -> NDArray[np.float64]:
    offsets = np.asarray(times_s, dtype=float) - observed_at
    if offsets.ndim != 1 or np.any(offsets < -1e-9):
        raise ValueError(f"prediction instants must be a 1-D array at or after the observation time {observed_at}")
    return offsets


@dataclass
class StaticPredictor(Predictor):
    """Obstacles stay where they were last seen: the conventional DWA's assumption."""

    name = "static"
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)

    def reset(self) -> None:
        self._latest = None

    def observe(self, observations: ObstacleObservations) -> None:
        self._latest = observations

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        _horizon_offsets(times_s, latest.time_s)
        positions = np.broadcast_to(latest.positions[:, None, :], (len(latest), len(times_s), 2))
        return Prediction(latest.ids, times_s, positions)


@dataclass
class LinearPredictor(Predictor):
    """Constant velocity from each track's last two observed positions (Hahn 2025, Eq. 1-3).

    V = |P(t) - P(t-1)| / dt along theta = atan2 of the same difference, so
    P(t + tau) = P(t) + tau * (P(t) - P(t-1)) / dt. A track seen for the first time is
    predicted to stay put. A track unseen for longer than ``forget_after_s`` [s] is
    forgotten; one that reappears sooner gets its velocity over the true time gap.
    """

    name = "linear"
    forget_after_s: float = 1.0
    _ids: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), init=False, repr=False)
    _positions: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), init=False, repr=False)
    _times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), init=False, repr=False)
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)
    _track_velocities: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), init=False, repr=False)
    _velocities: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.forget_after_s > 0:
            raise ValueError(f"forget_after_s must be positive, found {self.forget_after_s!r}")

    def reset(self) -> None:
        self._ids = np.zeros(0, dtype=np.int64)
        self._positions = np.zeros((0, 2))
        self._times = np.zeros(0)
        self._track_velocities = np.zeros((0, 2))
        self._velocities = np.zeros((0, 2))
        self._latest = None

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        velocities = np.zeros((len(observations), 2))
        if len(self._ids):
            order = np.argsort(self._ids)
            known = self._ids[order]
            slot = np.clip(np.searchsorted(known, observations.ids), 0, len(known) - 1)
            previous = order[slot]
            gap = now - self._times[previous]
            # A track unseen for longer than forget_after_s comes back as a new track.
            matched = (known[slot] == observations.ids) & (gap <= self.forget_after_s)
            moving = matched & (gap > 0)
            velocities[moving] = (observations.positions[moving] - self._positions[previous[moving]]) / gap[moving, None]
            # Observed again at the same instant: keep the velocity estimated before.
            repeated = matched & (gap <= 0)
            velocities[repeated] = self._track_velocities[previous[repeated]]
        # Remember every track's latest position, forgetting those unseen for too long.
        keep = ~np.isin(self._ids, observations.ids) & (now - self._times <= self.forget_after_s)
        self._ids = np.concatenate([self._ids[keep], observations.ids])
        self._positions = np.concatenate([self._positions[keep], observations.positions])
        self._times = np.concatenate([self._times[keep], np.full(len(observations), now)])
        self._track_velocities = np.concatenate([self._track_velocities[keep], velocities])
        self._velocities = velocities
        self._latest = observations

    @property
    def velocities(self) -> NDArray[np.float64]:
        """(N, 2) [m/s] estimated velocity of each track of the latest observation (a copy)."""
        return self._velocities.copy()

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        offsets = _horizon_offsets(times_s, latest.time_s)
        positions = latest.positions[:, None, :] + offsets[None, :, None] * self._velocities[:, None, :]
        return Prediction(latest.ids, times_s, positions)


@dataclass
class KalmanPredictor(Predictor):
    """Constant-velocity Kalman filter per track (filterpy), state [x, vx, y, vy].

    Process noise is filterpy's discrete white-noise acceleration model with standard
    deviation ``acceleration_std`` [m/s^2]; measurements are positions with standard
    deviation ``measurement_std`` [m]. A new track starts at its first position with zero
    velocity and velocity standard deviation ``initial_velocity_std`` [m/s]. Tracks unseen
    for longer than ``forget_after_s`` [s] are dropped. The prediction carries the
    position covariance (N, H, 2, 2) along the horizon.

    The measurement update runs one filterpy filter per observed track (filterpy filters
    are per-track objects); extrapolation along the horizon is vectorised over tracks and
    steps with the same motion model.
    """

    name = "kalman"
    acceleration_std: float = 0.5
    measurement_std: float = 0.05
    initial_velocity_std: float = 1.0
    forget_after_s: float = 1.0
    _tracks: dict[int, tuple[KalmanFilter, float]] = field(default_factory=dict, init=False, repr=False)
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)
    _x: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)), init=False, repr=False)
    _p: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4, 4)), init=False, repr=False)

    def __post_init__(self) -> None:
        for key in ("acceleration_std", "measurement_std", "initial_velocity_std", "forget_after_s"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite positive number, found {value!r}")

    def reset(self) -> None:
        self._tracks = {}
        self._latest = None
        self._x = np.zeros((0, 4))
        self._p = np.zeros((0, 4, 4))

    def _new_filter(self, position: NDArray[np.float64]) -> KalmanFilter:
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = np.array([[position[0]], [0.0], [position[1]], [0.0]])
        kf.P = np.diag([self.measurement_std**2, self.initial_velocity_std**2] * 2)
        kf.H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
        kf.R = np.eye(2) * self.measurement_std**2
        return kf

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        if self._latest is not None and now == self._latest.time_s:
            # The same instant again: not a new measurement (as for the linear predictor).
            self._latest = observations
            for track_id, position in zip(observations.ids.tolist(), observations.positions):
                if track_id not in self._tracks:
                    self._tracks[track_id] = (self._new_filter(position), now)
            self._stack()
            return
        self._tracks = {i: t for i, t in self._tracks.items() if now - t[1] <= self.forget_after_s}
        for track_id, position in zip(observations.ids.tolist(), observations.positions):
            if track_id not in self._tracks:
                self._tracks[track_id] = (self._new_filter(position), now)
                continue
            kf, last = self._tracks[track_id]
            dt = now - last
            if dt > 0:
                kf.predict(F=_transition(dt), Q=Q_discrete_white_noise(dim=2, dt=dt, var=self.acceleration_std**2, block_size=2))
            kf.update(position.reshape(2, 1))
            self._tracks[track_id] = (kf, now)
        self._latest = observations
        self._stack()

    def _stack(self) -> None:
        # Gather the observed tracks' states once per observation, for a vectorised predict.
        filters = [self._tracks[i][0] for i in self._latest.ids.tolist()]
        self._x = np.array([kf.x.ravel() for kf in filters]).reshape(-1, 4)
        self._p = np.array([kf.P for kf in filters]).reshape(-1, 4, 4)

    def state_of(self, track_id: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The filter's state (4,) [x, vx, y, vy] and covariance (4, 4) for one track."""
        kf, _ = self._tracks[track_id]
        return kf.x.ravel().copy(), kf.P.copy()

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        offsets = _horizon_offsets(times_s, latest.time_s)
        n = len(latest)
        if n == 0:
            return Prediction(latest.ids, times_s, np.zeros((0, len(offsets), 2)), np.zeros((0, len(offsets), 2, 2)))
        x, p = self._x, self._p  # (N, 4), (N, 4, 4)
        f = transition_batch(offsets)  # (H, 4, 4)
        q = white_noise_batch(offsets, self.acceleration_std**2)  # (H, 4, 4)
        mean = np.einsum("hij,nj->nhi", f, x)  # (N, H, 4)
        cov = np.einsum("hij,njk,hlk->nhil", f, p, f) + q[None]  # (N, H, 4, 4)
        positions = mean[..., [0, 2]]
        position_cov = cov[..., [0, 2], :][..., [0, 2]]
        return Prediction(latest.ids, times_s, positions, position_cov)


def _transition(dt: float) -> NDArray[np.float64]:
    return transition_batch(np.array([dt]))[0]


def transition_batch(dts: NDArray[np.float64]) -> NDArray[np.float64]:
    """(H, 4, 4) constant-velocity transitions for state [x, vx, y, vy] over each dt [s]."""
    f = np.broadcast_to(np.eye(4), (len(dts), 4, 4)).copy()
    f[:, 0, 1] = dts
    f[:, 2, 3] = dts
    return f


def white_noise_batch(dts: NDArray[np.float64], var: float) -> NDArray[np.float64]:
    """(H, 4, 4) filterpy's ``Q_discrete_white_noise(dim=2, dt, var, block_size=2)`` for
    each dt [s], evaluated for all dts at once (the test suite checks it against filterpy)."""
    dts = np.asarray(dts, dtype=float)
    block = np.empty((len(dts), 2, 2))
    block[:, 0, 0] = dts**4 / 4
    block[:, 0, 1] = block[:, 1, 0] = dts**3 / 2
    block[:, 1, 1] = dts**2
    q = np.zeros((len(dts), 4, 4))
    q[:, 0:2, 0:2] = block
    q[:, 2:4, 2:4] = block
    return q * var


def _check_time_order(name: str, latest: ObstacleObservations | None, now: float) -> None:
    if latest is not None and now < latest.time_s:
        raise ValueError(
            f"observations at t={now} s are older than the previous ones at t={latest.time_s} s; "
            "observations must come in time order (reset() the planner between episodes)"
        )


def _require(latest: ObstacleObservations | None, name: str) -> ObstacleObservations:
    if latest is None:
        raise RuntimeError(f"predictor {name!r}: predict called before any observe")
    return latest


@navkit.hookimpl
def register_predictors() -> list[type[Predictor]]:
    return [StaticPredictor, LinearPredictor, KalmanPredictor]
