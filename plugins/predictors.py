"""Built-in predictors: ``static``, ``linear`` (Hahn 2025, Eq. 1-3), ``kalman`` (a
filterpy ``KalmanFilter`` per track; constant velocity or constant acceleration),
``kalman_batched`` (the same filters' equations run for every track at once, equal to
``kalman`` to 1e-12), ``smoothed`` (constant velocity from a weighted line fit over
each track's last positions, shrunk towards rest where the fit is uncertain), ``imm``
(filterpy's ``IMMEstimator`` per track, mixing constant velocity with a coordinated turn)
and ``oracle`` (the true future: an upper bound).

Every predictor but the oracle keeps a track per obstacle id. A track missing from an
observation (a missed detection) is coasted, predicted from its last estimate, for up to
``forget_after_s`` seconds, then dropped. The oracle follows the observed ids only.

``static``, ``linear``, ``smoothed`` and ``kalman_batched`` keep their tracks as arrays indexed by row:
each tick's bookkeeping (matching ids, dropping stale tracks, the Kalman predict and
update) is a few numpy operations over all tracks, with no Python loop over tracks.
``kalman`` keeps filterpy's per-track filter objects and is the reference the test suite
holds ``kalman_batched`` to; ``imm`` keeps filterpy's per-track IMM estimators too, and
predicts for all tracks at once.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import ExtendedKalmanFilter, IMMEstimator, KalmanFilter
from numpy.typing import NDArray

from navkit.plugin import ObstacleObservations, Prediction, Predictor, hookimpl


def _check_times(times_s: NDArray[np.float64], observed_at: float) -> NDArray[np.float64]:
    times = np.asarray(times_s, dtype=float)
    if times.ndim != 1 or np.any(times < observed_at - 1e-9):
        raise ValueError(f"prediction instants must be a 1-D array at or after the observation time {observed_at}")
    return times


def _check_forget(value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"forget_after_s must be a finite positive number, found {value!r}")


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


def _rows_of(keys: NDArray[np.int64], queries: NDArray[np.int64]) -> NDArray[np.int64]:
    """Each query id's row among the unique ids ``keys``, -1 where it has none.

    A look-up table over the ids' range when that range is compact (ids 0..N), else a
    binary search of the sorted keys; the two give the same rows."""
    n, m = len(keys), len(queries)
    if n == 0 or m == 0:
        return np.full(m, -1, dtype=np.int64)
    lo = min(int(keys.min()), int(queries.min()))
    span = max(int(keys.max()), int(queries.max())) - lo + 1
    if span <= 4 * (n + m) + 1024:
        table = np.full(span, -1, dtype=np.int64)
        table[keys - lo] = np.arange(n)
        return table[queries - lo]
    order = np.argsort(keys)
    rows = order[np.minimum(np.searchsorted(keys[order], queries), n - 1)]
    return np.where(keys[rows] == queries, rows, -1)


def _unobserved(n: int, rows: NDArray[np.int64]) -> NDArray[np.bool_]:
    """(n,) True for the tracks no observation matched (``rows`` from :func:`_rows_of`)."""
    mask = np.ones(n, dtype=bool)
    mask[rows[rows >= 0]] = False
    return mask


@dataclass
class _Tracks:
    """Each live track's last estimate: ids (M,), positions (M, 2) [m] at times (M,) [s],
    velocities (M, 2) [m/s], radii (M,) [m]. Observed tracks first, in observation order."""

    ids: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    positions: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    velocities: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    radii: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def merge(
        self,
        observations: ObstacleObservations,
        rows: NDArray[np.int64],
        velocities: NDArray[np.float64],
        forget_after_s: float,
    ) -> NDArray[np.bool_]:
        """Put the observed tracks first, then keep the unobserved ones seen within
        forget_after_s, in their previous order. rows: :func:`_rows_of` the observed ids.
        Returns which of the previous tracks were kept as unobserved ones (M_before,)."""
        now = observations.time_s
        keep = _unobserved(len(self.ids), rows) & (now - self.times <= forget_after_s)
        self.ids = np.concatenate([observations.ids, self.ids[keep]])
        self.positions = np.concatenate([observations.positions, self.positions[keep]])
        self.times = np.concatenate([np.full(len(observations), now), self.times[keep]])
        self.velocities = np.concatenate([velocities, self.velocities[keep]])
        self.radii = np.concatenate([observations.radii, self.radii[keep]])
        return keep

    def now(self, now_s: float) -> NDArray[np.float64]:
        """(M, 2) constant-velocity positions at ``now_s``."""
        return self.positions + (now_s - self.times)[:, None] * self.velocities

    def at(self, times_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M, T, 2) constant-velocity positions at ``times_s`` (T,): last position +
        (t - last seen) x velocity, one axis at a time (a faster layout, the same sums)."""
        offsets = np.asarray(times_s, dtype=float)[None, :] - self.times[:, None]
        out = np.empty(offsets.shape + (2,))
        for axis in range(2):  # x, y: the coordinates, not tracks
            np.multiply(offsets, self.velocities[:, axis, None], out=out[:, :, axis])
            out[:, :, axis] += self.positions[:, axis, None]
        return out


@dataclass
class _TrackingPredictor(Predictor):
    """Shared bookkeeping of the constant-velocity predictors (static, linear)."""

    name = "_tracking"
    forget_after_s: float = 1.0
    """[s] A track missing from the observations (a missed detection) is coasted, predicted from its last
    estimate, for up to this long after it was last seen, then dropped. A finite positive number."""

    def __post_init__(self) -> None:
        _check_forget(self.forget_after_s)
        self.reset()

    def reset(self) -> None:
        self._tracks = _Tracks()
        self._latest = None

    def tracked(self, now_s: float) -> ObstacleObservations:
        latest = _require(self._latest, self.name)
        _check_times(np.array([now_s]), latest.time_s)
        return ObstacleObservations(self._tracks.ids, self._tracks.now(now_s), self._tracks.radii, now_s)

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        times = _check_times(times_s, latest.time_s)
        return Prediction(self._tracks.ids, times, self._tracks.at(times))


@dataclass
class StaticPredictor(_TrackingPredictor):
    """Obstacles stay where they were last seen: the conventional DWA's assumption.

    A track missing from the observations stays where it was last seen until it is dropped.
    """

    name = "static"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)

    def observe(self, observations: ObstacleObservations) -> None:
        _check_time_order(self.name, self._latest, observations.time_s)
        rows = _rows_of(self._tracks.ids, observations.ids)
        self._tracks.merge(observations, rows, np.zeros((len(observations), 2)), self.forget_after_s)
        self._latest = observations


#: A track's velocity changes course between two observations when the two velocity
#: estimates differ by more than this fraction of the faster (plus 1e-9 m/s).
COURSE_CHANGE_ABOVE = 1e-3
#: Two instants are a whole number of course intervals apart within this many intervals.
_PHASE_TOLERANCE = 1e-6


@dataclass
class _CourseClocks:
    """Per track (aligned with :class:`_Tracks`' rows): whether its velocity is estimated
    (two observations), when it last changed course [s] and a confirmed instant of its
    course clock [s] (NaN: none), and how many changes in a row came off that clock."""

    known: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    changed_at: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    phase_at: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    off_phase: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _whole_intervals(elapsed: NDArray[np.float64], interval: float) -> NDArray[np.bool_]:
    """Whether each ``elapsed`` [s] is a whole, positive number of ``interval`` [s]."""
    k = elapsed / interval
    return (np.abs(k - np.rint(k)) <= _PHASE_TOLERANCE) & (np.rint(k) >= 1)


@dataclass
class LinearPredictor(_TrackingPredictor):
    """Constant velocity from each track's last two observed positions (Hahn 2025, Eq. 1-3).

    V = |P(t) - P(t-1)| / dt along theta = atan2 of the same difference, so
    P(t + tau) = P(t) + tau * (P(t) - P(t-1)) / dt. A track seen for the first time is
    predicted to stay put. A track missing from the observations is coasted at its last
    velocity; one that reappears within ``forget_after_s`` gets its velocity over the true
    time gap, one that reappears later starts afresh.

    Two optional facts about the obstacles change no predicted position, only what the
    prediction says of its own reliability (``Prediction.holds_course_until_s`` and
    ``max_speed_m_s``, read by the ``contingency`` constraint and the ``manoeuvre``
    fallback). With ``turn_interval_s``, a track's course clock is estimated from its
    observed course changes (its velocity estimate changing by more than
    :data:`COURSE_CHANGE_ABOVE` of its speed; the change dated at the earlier of the two
    observations that show it): two changes a whole number of intervals apart confirm an
    instant of the clock, later changes on it move it on, a change off it is an event of
    its own (a wall, another obstacle), and two such in a row discard the clock (a change
    between two observations shows twice, in the displacement that blends both courses and
    in the next, and is taken for two: it cannot be told from two changes one observation
    apart, and keeping a clock that may be wrong would vouch for a course that is not). A track
    with a confirmed clock holds its course until its next tick, at or after the latest
    observation; the others' course is not vouched for beyond now.
    """

    name = "linear"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    turn_interval_s: float = 0.0
    """[s] How often the obstacles renew their course, if known (Case II: every 0.5 s): each track's clock
    is then estimated from its course changes, and the prediction says until when each holds its course
    (``Prediction.holds_course_until_s``). 0 (default): not known, not said. A finite number >= 0."""
    max_speed_m_s: float = math.inf
    """[m/s] The fastest any obstacle moves, if known (Hahn 2025, Table 1: 1.05 m/s): each track's bound is
    the greater of this and its estimated speed (``Prediction.max_speed_m_s``), so a bound never claims
    less than what is seen. inf (default): no bound, none said. A number >= 0."""

    def __post_init__(self) -> None:
        if not (self.turn_interval_s >= 0 and math.isfinite(self.turn_interval_s)):
            raise ValueError(
                "turn_interval_s must be a finite number of seconds >= 0 (0: not known), "
                f"found {self.turn_interval_s!r}"
            )
        if not self.max_speed_m_s >= 0:
            raise ValueError(f"max_speed_m_s must be a number >= 0 (inf: no bound), found {self.max_speed_m_s!r}")
        super().__post_init__()

    def reset(self) -> None:
        super().reset()
        self._clocks = _CourseClocks()

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        tracks = self._tracks
        rows = _rows_of(tracks.ids, observations.ids)
        n = len(observations)
        velocities = np.zeros((n, 2))
        clocks = _CourseClocks(
            np.zeros(n, dtype=bool), np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, dtype=np.int64)
        )
        known = np.flatnonzero(rows >= 0)  # observations of a live or stale track
        if len(known):
            previous = rows[known]
            gap = now - tracks.times[previous]
            fresh = gap <= self.forget_after_s  # a stale track starts afresh, at rest
            moving = fresh & (gap > 0)
            velocities[known[moving]] = (
                observations.positions[known[moving]] - tracks.positions[previous[moving]]
            ) / gap[moving, None]
            repeated = fresh & (gap <= 0)  # observed again at the same instant: keep the estimate
            velocities[known[repeated]] = tracks.velocities[previous[repeated]]
            if self.turn_interval_s > 0:
                self._follow_clocks(clocks, known, previous, fresh, moving, velocities)
        kept = tracks.merge(observations, rows, velocities, self.forget_after_s)
        if self.turn_interval_s > 0:  # the clocks follow the tracks' rows: observed first, then the kept ones
            old = self._clocks
            self._clocks = _CourseClocks(
                *(
                    np.concatenate([new, before[kept]])
                    for new, before in zip(
                        (clocks.known, clocks.changed_at, clocks.phase_at, clocks.off_phase),
                        (old.known, old.changed_at, old.phase_at, old.off_phase),
                        strict=True,
                    )
                )
            )
        self._latest = observations

    def _follow_clocks(
        self,
        clocks: _CourseClocks,
        known: NDArray[np.intp],
        previous: NDArray[np.int64],
        fresh: NDArray[np.bool_],
        moving: NDArray[np.bool_],
        velocities: NDArray[np.float64],
    ) -> None:
        """Fill ``clocks``' rows ``known`` (observations of tracks at old rows ``previous``)
        from the old clocks and this observation's velocity estimates."""
        interval = self.turn_interval_s
        old, tracks = self._clocks, self._tracks
        carried = fresh  # a stale track starts its clock afresh
        for name in ("known", "changed_at", "phase_at", "off_phase"):
            getattr(clocks, name)[known[carried]] = getattr(old, name)[previous[carried]]
        rows, before = known[moving], previous[moving]
        v_new, v_old = velocities[rows], tracks.velocities[before]
        speed = np.maximum(np.hypot(v_new[:, 0], v_new[:, 1]), np.hypot(v_old[:, 0], v_old[:, 1]))
        at = tracks.times[before]  # the change shows in the displacement that began then
        turned = old.known[before] & (np.hypot(*(v_new - v_old).T) > COURSE_CHANGE_ABOVE * speed + 1e-9)
        phase, changed, off = clocks.phase_at[rows], clocks.changed_at[rows], clocks.off_phase[rows]
        has_phase = np.isfinite(phase)
        on = turned & has_phase & _whole_intervals(at - np.where(has_phase, phase, at), interval)
        stray = turned & has_phase & ~on
        lost = stray & (off + 1 >= 2)
        confirms = (
            turned
            & ~has_phase
            & np.isfinite(changed)
            & _whole_intervals(at - np.where(np.isfinite(changed), changed, at), interval)
        )
        phase = np.where(on | confirms, at, np.where(lost, np.nan, phase))
        off = np.where(on | confirms | lost, 0, np.where(stray, off + 1, off))
        changed = np.where(turned, at, changed)
        clocks.phase_at[rows], clocks.off_phase[rows], clocks.changed_at[rows] = phase, off, changed
        clocks.known[rows] = True

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        times = _check_times(times_s, latest.time_s)
        tracks = self._tracks
        until = None
        if self.turn_interval_s > 0:
            interval = self.turn_interval_s
            phase = self._clocks.phase_at
            observed = tracks.times == latest.time_s  # coasted tracks: their course is not vouched for
            ticks = np.ceil((tracks.times - np.where(np.isfinite(phase), phase, 0.0)) / interval - _PHASE_TOLERANCE)
            until = np.where(np.isfinite(phase) & observed, phase + ticks * interval, -np.inf)
        bound = None
        if math.isfinite(self.max_speed_m_s):
            bound = np.maximum(self.max_speed_m_s, np.hypot(tracks.velocities[:, 0], tracks.velocities[:, 1]))
        return Prediction(tracks.ids, times, tracks.at(times), holds_course_until_s=until, max_speed_m_s=bound)

    @property
    def velocities(self) -> NDArray[np.float64]:
        """(N, 2) [m/s] estimated velocity of each track of the latest observation (a copy)."""
        n = 0 if self._latest is None else len(self._latest)
        return self._tracks.velocities[:n].copy()


# --- Kalman filters (filterpy's equations, batched over tracks) ----------------------------------


def _block_transition(dts: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """(..., d, d) one axis's transition over dt for d = order + 1 states (position, velocity[, acceleration])."""
    d = order + 1
    f = np.zeros(dts.shape + (d, d))
    for i in range(d):  # d <= 3: the state's own derivatives, not obstacles or steps
        for j in range(i, d):
            f[..., i, j] = dts ** (j - i) / math.factorial(j - i)
    return f


def _block_white_noise(dts: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """(..., d, d) filterpy's ``Q_discrete_white_noise(dim=d, dt, var=1)`` for one axis: the
    outer product of [dt^2/2, dt] (d = 2) or [dt^2/2, dt, 1] (d = 3)."""
    g = np.stack([dts ** (2 - k) / math.factorial(2 - k) for k in range(order + 1)], axis=-1)  # (..., d)
    return g[..., :, None] * g[..., None, :]


def _two_axes(block: NDArray[np.float64]) -> NDArray[np.float64]:
    d = block.shape[-1]
    out = np.zeros(block.shape[:-2] + (2 * d, 2 * d))
    out[..., :d, :d] = block
    out[..., d:, d:] = block
    return out


def transition_batch(dts: NDArray[np.float64], order: int = 1) -> NDArray[np.float64]:
    """(..., 2d, 2d) transitions for state [x, vx(, ax), y, vy(, ay)] over each dt [s]."""
    return _two_axes(_block_transition(np.asarray(dts, dtype=float), order))


def white_noise_batch(dts: NDArray[np.float64], var: float, order: int = 1) -> NDArray[np.float64]:
    """(..., 2d, 2d) filterpy's ``Q_discrete_white_noise(dim=order+1, dt, var, block_size=2)``
    for every dt at once (the test suite checks it against filterpy)."""
    return _two_axes(_block_white_noise(np.asarray(dts, dtype=float), order)) * var


def _transposed(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.swapaxes(a, -1, -2)


def _batch_predict(
    x: NDArray[np.float64], p: NDArray[np.float64], f: NDArray[np.float64], q: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """filterpy's ``KalmanFilter.predict(F, Q)`` for a stack of filters at once: states x
    (K, D), covariances p (K, D, D), transitions f and process noise q (K, D, D). Returns
    x = F x and P = F P F' + Q."""
    return (f @ x[..., None])[..., 0], f @ p @ _transposed(f) + q


def _batch_update(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    z: NDArray[np.float64],
    h: NDArray[np.float64],
    r: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """filterpy's ``KalmanFilter.update(z)`` for a stack of filters at once: states x (K, D),
    covariances p (K, D, D), measurements z (K, m), one measurement matrix h (m, D) and
    noise r (m, m). Gain K = P H' S^-1 with S = H P H' + R; x + K (z - H x); the covariance
    in Joseph form (I - K H) P (I - K H)' + K R K', as filterpy computes it."""
    y = z - x @ h.T
    pht = p @ h.T  # (K, D, m)
    s = h @ pht + r
    gain = pht @ np.linalg.inv(s)
    x = x + (gain @ y[..., None])[..., 0]
    i_kh = np.eye(p.shape[-1]) - gain @ h
    p = i_kh @ p @ _transposed(i_kh) + gain @ r @ _transposed(gain)
    return x, p


@dataclass
class _KalmanParameters(Predictor):
    """The parameters both Kalman predictors share, checked (see ``kalman``)."""

    name = "_kalman"
    dynamics: Literal["constant_velocity", "constant_acceleration"] = "constant_velocity"
    """The motion model of each track's filter: ``"constant_velocity"`` has the state [x, vx, y, vy];
    ``"constant_acceleration"`` the state [x, vx, ax, y, vy, ay]."""
    acceleration_std: float = 0.5
    """[m/s^2] The process noise: the standard deviation of filterpy's discrete white-noise model of the
    state's highest derivative (``Q_discrete_white_noise``), which is the acceleration, held constant over
    each interval the filter is propagated, with ``"constant_velocity"``, and the acceleration's random
    change over each such interval with ``"constant_acceleration"`` (where a new track's acceleration also
    starts with this spread). A finite positive number."""
    measurement_std: float = 0.05
    """[m] The standard deviation of a position measurement, on each axis; a new track's position starts
    with this spread too. A finite positive number."""
    initial_velocity_std: float = 1.0
    """[m/s] The velocity standard deviation of a new track, which starts at its first observed position
    at rest. A finite positive number."""
    forget_after_s: float = 1.0
    """[s] A track missing from the observations (a missed detection) is coasted on the filter's model for
    up to this long after its last update, then dropped. A finite positive number."""

    def __post_init__(self) -> None:
        for key in ("acceleration_std", "measurement_std", "initial_velocity_std", "forget_after_s"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite positive number, found {value!r}")

    @property
    def _derivatives(self) -> int:
        return 1 if self.dynamics == "constant_velocity" else 2


@dataclass
class KalmanPredictor(_KalmanParameters):
    """A Kalman filter per track (filterpy), of constant velocity or constant acceleration
    (``dynamics``).

    Process noise is filterpy's discrete white-noise model of the highest derivative;
    measurements are positions. A new track starts at its first position at rest. The
    prediction carries the position covariance (N, H, 2, 2) along the horizon.

    The measurement update runs one filterpy filter per observed track (filterpy filters are
    per-track objects); extrapolation along the horizon is vectorised over tracks and steps
    with the same model.
    """

    name = "kalman"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    _tracks: dict[int, tuple[KalmanFilter, float, float]] = field(default_factory=dict, init=False, repr=False)
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)
    _order: list[int] = field(default_factory=list, init=False, repr=False)

    def reset(self) -> None:
        self._tracks = {}
        self._latest = None
        self._order = []

    def _new_filter(self, position: NDArray[np.float64]) -> KalmanFilter:
        d = self._derivatives + 1
        kf = KalmanFilter(dim_x=2 * d, dim_z=2)
        kf.x = np.zeros((2 * d, 1))
        kf.x[0, 0], kf.x[d, 0] = position
        spread = [self.measurement_std**2, self.initial_velocity_std**2] + [self.acceleration_std**2] * (d - 2)
        kf.P = np.diag(spread * 2)
        kf.H = np.zeros((2, 2 * d))
        kf.H[0, 0] = kf.H[1, d] = 1.0
        kf.R = np.eye(2) * self.measurement_std**2
        return kf

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        same_instant = self._latest is not None and now == self._latest.time_s
        self._tracks = {i: t for i, t in self._tracks.items() if now - t[1] <= self.forget_after_s}
        d = self._derivatives + 1
        for track_id, position, radius in zip(
            observations.ids.tolist(), observations.positions, observations.radii.tolist(), strict=True
        ):
            if track_id not in self._tracks:
                self._tracks[track_id] = (self._new_filter(position), now, radius)
                continue
            kf, last, _ = self._tracks[track_id]
            if same_instant or now == last:
                continue  # the same instant again is not a new measurement
            dt = now - last
            kf.predict(
                F=_transition_one(dt, self._derivatives),
                Q=Q_discrete_white_noise(dim=d, dt=dt, var=self.acceleration_std**2, block_size=2),
            )
            kf.update(position.reshape(2, 1))
            self._tracks[track_id] = (kf, now, radius)
        observed = observations.ids.tolist()
        coasting = sorted(set(self._tracks) - set(observed))
        self._order = observed + coasting
        self._latest = observations
        # Gather the tracks' states once per observation, for a vectorised predict.
        entries = [self._tracks[i] for i in self._order]
        self._x = np.array([kf.x.ravel() for kf, _, _ in entries]).reshape(-1, 2 * d)
        self._p = np.array([kf.P for kf, _, _ in entries]).reshape(-1, 2 * d, 2 * d)
        self._t = np.array([t for _, t, _ in entries], dtype=float)
        self._r = np.array([r for _, _, r in entries], dtype=float)

    def state_of(self, track_id: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The filter's state (2d,) [x, vx(, ax), y, vy(, ay)] and covariance for one track."""
        kf, _, _ = self._tracks[track_id]
        return kf.x.ravel().copy(), kf.P.copy()

    def _propagate(self, times: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        offsets = times[None, :] - self._t[:, None]  # (N, H)
        f = transition_batch(offsets, self._derivatives)  # (N, H, D, D)
        q = white_noise_batch(offsets, self.acceleration_std**2, self._derivatives)
        mean = np.einsum("nhij,nj->nhi", f, self._x)
        cov = np.einsum("nhij,njk,nhlk->nhil", f, self._p, f) + q
        d = self._derivatives + 1
        return mean[..., [0, d]], cov[..., [0, d], :][..., [0, d]]

    def tracked(self, now_s: float) -> ObstacleObservations:
        latest = _require(self._latest, self.name)
        times = _check_times(np.array([now_s]), latest.time_s)
        positions, _ = self._propagate(times)
        return ObstacleObservations(np.array(self._order, dtype=np.int64), positions[:, 0], self._r, now_s)

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        times = _check_times(times_s, latest.time_s)
        positions, cov = self._propagate(times)
        return Prediction(np.array(self._order, dtype=np.int64), times, positions, cov)


def _transition_one(dt: float, order: int) -> NDArray[np.float64]:
    return transition_batch(np.array(dt), order)


@dataclass
class BatchedKalmanPredictor(_KalmanParameters):
    """The ``kalman`` predictor's filters run for every track at once: the same model,
    parameters and results (to 1e-12), several times faster with many tracks.

    filterpy's ``KalmanFilter`` equations (predict, then update with the covariance in
    Joseph form) on stacked states (N, D) and covariances (N, D, D), D = 4 or 6; the test
    suite checks them against one filterpy filter per track and against ``kalman``.
    Extrapolation along the horizon is vectorised over tracks and steps with the same model.
    """

    name = "kalman_batched"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.reset()

    def reset(self) -> None:
        """Forget every track. Tracks are rows, observed ones first in observation order,
        then coasted ones by id: ids (N,), states (N, D), covariances (N, D, D), each
        track's last update time (N,) [s] and radius (N,) [m]."""
        dim = 2 * (self._derivatives + 1)
        self._ids = np.zeros(0, dtype=np.int64)
        self._x = np.zeros((0, dim))
        self._p = np.zeros((0, dim, dim))
        self._t = np.zeros(0)
        self._r = np.zeros(0)
        self._latest = None

    def _model(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """A new track's covariance (D, D), the measurement matrix H (2, D) and noise R (2, 2)."""
        d = self._derivatives + 1
        spread = [self.measurement_std**2, self.initial_velocity_std**2] + [self.acceleration_std**2] * (d - 2)
        h = np.zeros((2, 2 * d))
        h[0, 0] = h[1, d] = 1.0
        return np.diag(spread * 2), h, np.eye(2) * self.measurement_std**2

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        same_instant = self._latest is not None and now == self._latest.time_s
        alive = now - self._t <= self.forget_after_s
        ids, x, p, t, r = self._ids[alive], self._x[alive], self._p[alive], self._t[alive], self._r[alive]
        d = self._derivatives + 1
        initial, h, noise = self._model()
        rows = _rows_of(ids, observations.ids)
        known = rows >= 0
        previous = rows[known]
        n = len(observations)
        # The observed tracks, in observation order: a new one at its position at rest ...
        xo = np.zeros((n, 2 * d))
        xo[:, [0, d]] = observations.positions
        po = np.broadcast_to(initial, (n, 2 * d, 2 * d)).copy()
        to = np.full(n, now)
        ro = observations.radii.copy()
        # ... a known one as it was, and stepped to now when this is a new instant for it
        # (the same instant again is not a new measurement: kept, radius included).
        xo[known], po[known], to[known], ro[known] = x[previous], p[previous], t[previous], r[previous]
        step = np.flatnonzero(known)
        if same_instant:
            step = step[:0]
        step = step[to[step] != now]
        if len(step):
            dt = now - to[step]
            f = transition_batch(dt, self._derivatives)
            q = white_noise_batch(dt, self.acceleration_std**2, self._derivatives)
            xs, ps = _batch_predict(xo[step], po[step], f, q)
            xo[step], po[step] = _batch_update(xs, ps, observations.positions[step], h, noise)
            to[step], ro[step] = now, observations.radii[step]
        # Coasted tracks follow, by id.
        coast = np.flatnonzero(_unobserved(len(ids), rows))
        coast = coast[np.argsort(ids[coast], kind="stable")]
        self._ids = np.concatenate([observations.ids, ids[coast]])
        self._x = np.concatenate([xo, x[coast]])
        self._p = np.concatenate([po, p[coast]])
        self._t = np.concatenate([to, t[coast]])
        self._r = np.concatenate([ro, r[coast]])
        self._latest = observations

    def state_of(self, track_id: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The filter's state (2d,) [x, vx(, ax), y, vy(, ay)] and covariance for one track."""
        row = np.flatnonzero(self._ids == track_id)
        if not len(row):
            raise KeyError(track_id)
        return self._x[row[0]].copy(), self._p[row[0]].copy()

    def _propagate(self, times: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Each track's position mean (N, H, 2) and covariance (N, H, 2, 2) at ``times``
        (H,): the position rows of F x and F P F' + Q over the time since its last update.

        F and Q are block-diagonal, one (d, d) block per axis, and only the position rows
        are kept, so F enters through its position row per axis, g = [1, tau(, tau^2 / 2)]
        (N, H, d): mean_a = g . x_a, cov_ab = g' P_ab g + Q_ab, Q_ab = var (tau^2 / 2)^2
        on the diagonal; cov_yx = cov_xy (P is symmetric)."""
        offsets = times[None, :] - self._t[:, None]  # (N, H)
        d = self._derivatives + 1
        g = np.stack([offsets**j / math.factorial(j) for j in range(d)], axis=-1)  # F's position row, (N, H, d)
        x = self._x.reshape(-1, 2, d)  # [[x, vx(, ax)], [y, vy(, ay)]]
        p = self._p.reshape(-1, 2, d, 2, d)  # (N, axis, d, axis, d) blocks
        blocks = np.stack([p[:, 0, :, 0], p[:, 0, :, 1], p[:, 1, :, 1]], axis=1)  # P_xx, P_xy, P_yy: (N, 3, d, d)
        mean = g @ _transposed(x)  # (N, H, 2)
        gp = g[:, None] @ blocks  # (N, 3, H, d)
        c = gp[..., 0] * g[:, None, :, 0]  # (N, 3, H): g' P_ab g
        for j in range(1, d):  # the state's derivatives (d <= 3), not tracks or steps
            c += gp[..., j] * g[:, None, :, j]
        q = (offsets**2 / 2) ** 2 * self.acceleration_std**2  # var (tau^2 / 2)^2
        cov = np.empty(offsets.shape + (2, 2))
        cov[..., 0, 0] = c[:, 0] + q
        cov[..., 0, 1] = cov[..., 1, 0] = c[:, 1]
        cov[..., 1, 1] = c[:, 2] + q
        return mean, cov

    def tracked(self, now_s: float) -> ObstacleObservations:
        latest = _require(self._latest, self.name)
        times = _check_times(np.array([now_s]), latest.time_s)
        positions, _ = self._propagate(times)
        return ObstacleObservations(self._ids, positions[:, 0], self._r, now_s)

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        times = _check_times(times_s, latest.time_s)
        positions, cov = self._propagate(times)
        return Prediction(self._ids, times, positions, cov)


# --- smoothed velocity ------------------------------------------------------------------------


def weighted_line_fit(
    times: NDArray[np.float64], positions: NDArray[np.float64], half_life_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each track's velocity from a weighted least-squares line through its recent positions.

    times: (N, K) [s] the instants of each track's last K positions, NaN where it has fewer;
    the last column is the latest. positions: (N, K, 2) [m]. An observation's weight is
    0.5 ** (age / half_life_s), its age measured from the track's latest instant. Returns
    the velocity (N, 2) [m/s], zero for a track with a single instant, and the variance of
    each of its components (N,) [m^2/s^2] as weighted least squares estimates it from the
    fit's residuals: s^2 sum w^2 (t - t_mean)^2 / (sum w (t - t_mean)^2)^2, s^2 the weighted
    mean squared residual per axis (zero on a straight line at constant speed)."""
    valid = np.isfinite(times)
    age = np.where(valid, times[:, -1:] - times, 0.0)
    w = np.where(valid, 0.5 ** (age / half_life_s), 0.0)  # (N, K)
    total = w.sum(axis=1)
    t_mean = (w * -age).sum(axis=1) / total
    dt = np.where(valid, -age - t_mean[:, None], 0.0)  # (N, K) time from the weighted mean instant
    p = np.where(valid[..., None], positions, 0.0)
    p_mean = (w[..., None] * p).sum(axis=1) / total[:, None]
    sxx = (w * dt**2).sum(axis=1)
    spread = sxx > 1e-12 * np.maximum(total, 1e-300)  # at least two distinct instants
    safe = np.where(spread, sxx, 1.0)
    velocity = np.where(
        spread[:, None], (w[..., None] * dt[..., None] * (p - p_mean[:, None])).sum(axis=1) / safe[:, None], 0.0
    )
    residual = np.where(valid[..., None], p - p_mean[:, None] - dt[..., None] * velocity[:, None], 0.0)
    s2 = (w[..., None] * residual**2).sum(axis=(1, 2)) / (2 * total)
    variance = np.where(spread, s2 * (w**2 * dt**2).sum(axis=1) / safe**2, 0.0)
    return velocity, variance


def shrunk(velocity: NDArray[np.float64], variance: NDArray[np.float64], shrinkage: float) -> NDArray[np.float64]:
    """(N, 2) [m/s] each velocity times |v|^2 / (|v|^2 + shrinkage x 2 variance): the
    signal-to-noise gain of a Wiener filter, 1 for an exact estimate, towards 0 as the
    estimate's noise (variance (N,) [m^2/s^2] per component) outgrows the velocity."""
    speed2 = (velocity**2).sum(axis=1)
    noise = shrinkage * 2 * variance
    gain = np.divide(speed2, speed2 + noise, out=np.zeros_like(speed2), where=speed2 + noise > 0)
    return velocity * gain[:, None]


@dataclass
class SmoothedPredictor(_TrackingPredictor):
    """Constant velocity from a weighted least-squares line through each track's recent
    positions, shrunk towards rest where the line fits them poorly.

    Each track keeps its last ``history`` observed positions. Its velocity is the slope of
    a line fitted to them by least squares, an observation's weight halving with every
    ``half_life_s`` of its age (:func:`weighted_line_fit`); the fit's residuals give the
    variance of that slope, and the velocity is multiplied by the Wiener gain
    |v|^2 / (|v|^2 + ``shrinkage`` tr Var v) (:func:`shrunk`): a track on a straight line at
    constant speed keeps its velocity exactly, a jittering or turning one is slowed in
    proportion to how little its line explains. The prediction starts from the last observed
    position: P(t + tau) = P(t) + tau v. With ``history = 2`` it is the ``linear``
    predictor. A track seen once is predicted to stay put; a missing one is coasted at its
    last velocity, and its history continues if it reappears within ``forget_after_s``.
    """

    name = "smoothed"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    history: int = 8
    """[observations] How many of each track's latest observed positions the line is fitted to.
    An integer of at least 2."""
    half_life_s: float = 0.25
    """[s] An observation's weight in the fit halves for every this much of its age, measured from the
    track's latest observation; a large value weighs the whole history equally. A finite positive
    number."""
    shrinkage: float = 30.0
    """[1] How strongly an uncertain velocity is shrunk towards rest: the weight of the fit's slope
    variance against the squared speed in the Wiener gain. 0 keeps the fitted velocity as it is. A
    finite number of at least 0."""

    def __post_init__(self) -> None:
        if not (isinstance(self.history, int) and self.history >= 2):
            raise ValueError(f"history must be an integer of at least 2, found {self.history!r}")
        if not (self.half_life_s > 0 and math.isfinite(self.half_life_s)):
            raise ValueError(f"half_life_s must be a finite positive number, found {self.half_life_s!r}")
        if not (self.shrinkage >= 0 and math.isfinite(self.shrinkage)):
            raise ValueError(f"shrinkage must be a finite number of at least 0, found {self.shrinkage!r}")
        super().__post_init__()

    def reset(self) -> None:
        """Forget every track: the tracks' rows, and each row's last ``history`` instants
        (M, K) [s] (NaN where unfilled, latest last) and positions (M, K, 2) [m]."""
        super().reset()
        self._times = np.zeros((0, self.history))
        self._positions = np.zeros((0, self.history, 2))

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        tracks = self._tracks
        rows = _rows_of(tracks.ids, observations.ids)
        n = len(observations)
        times = np.full((n, self.history), np.nan)
        positions = np.zeros((n, self.history, 2))
        known = np.flatnonzero(rows >= 0)
        previous = known[now - tracks.times[rows[known]] <= self.forget_after_s]  # live tracks seen again
        again = now == tracks.times[rows[previous]]  # the same instant again replaces its entry
        shift = np.where(again, 0, 1)[:, None]
        columns = np.arange(self.history)[None, :] + shift  # keep columns shift.. of the old history
        source = np.minimum(columns, self.history - 1)
        old_times, old_positions = self._times[rows[previous]], self._positions[rows[previous]]
        times[previous] = np.where(columns < self.history, np.take_along_axis(old_times, source, axis=1), np.nan)
        positions[previous] = np.take_along_axis(old_positions, source[..., None], axis=1)
        times[:, -1] = now
        positions[:, -1] = observations.positions
        velocity, variance = weighted_line_fit(times, positions, self.half_life_s)
        keep = _unobserved(len(tracks.ids), rows) & (now - tracks.times <= self.forget_after_s)
        self._times = np.concatenate([times, self._times[keep]])
        self._positions = np.concatenate([positions, self._positions[keep]])
        tracks.merge(observations, rows, shrunk(velocity, variance, self.shrinkage), self.forget_after_s)
        self._latest = observations

    @property
    def velocities(self) -> NDArray[np.float64]:
        """(N, 2) [m/s] the (shrunk) velocity of each track of the latest observation (a copy)."""
        n = 0 if self._latest is None else len(self._latest)
        return self._tracks.velocities[:n].copy()


# --- interacting multiple models (filterpy) ---------------------------------------------------


def turn_offsets(
    velocity: NDArray[np.float64], turn_rate: NDArray[np.float64], tau: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(..., 2) [m] the displacement after tau [s] of a body turning at a constant rate
    (coordinated turn): velocity (..., 2) [m/s] turned through turn_rate (...) [rad/s] x tau,
    integrated. With s = sin(w tau) / w and c = (1 - cos(w tau)) / w (tau and w tau^2 / 2 as
    w -> 0): dx = s vx - c vy, dy = c vx + s vy."""
    wt = turn_rate * tau
    small = np.abs(turn_rate) < 1e-6
    w = np.where(small, 1.0, turn_rate)
    s = np.where(small, tau - turn_rate**2 * tau**3 / 6, np.sin(wt) / w)
    c = np.where(small, turn_rate * tau**2 / 2, (1 - np.cos(wt)) / w)
    vx, vy = velocity[..., 0], velocity[..., 1]
    return np.stack([s * vx - c * vy, c * vx + s * vy], axis=-1)


def _turn_step(x: NDArray[np.float64], dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The coordinated-turn transition of one state [x, vx, y, vy, w] (5,) over dt [s] and its
    Jacobian (5, 5)."""
    px, vx, py, vy, w = x
    wt = w * dt
    sin, cos = math.sin(wt), math.cos(wt)
    if abs(w) < 1e-6:
        s, c = dt - w**2 * dt**3 / 6, w * dt**2 / 2
        ds, dc = -w * dt**3 / 3, dt**2 / 2 - w**2 * dt**4 / 8  # d/dw of s and c
    else:
        s, c = sin / w, (1 - cos) / w
        ds, dc = (dt * cos - s) / w, (dt * sin - c) / w
    out = np.array([px + s * vx - c * vy, cos * vx - sin * vy, py + c * vx + s * vy, sin * vx + cos * vy, w])
    jacobian = np.array(
        [
            [1.0, s, 0.0, -c, ds * vx - dc * vy],
            [0.0, cos, 0.0, -sin, -dt * (sin * vx + cos * vy)],
            [0.0, c, 1.0, s, dc * vx + ds * vy],
            [0.0, sin, 0.0, cos, dt * (cos * vx - sin * vy)],
            [0.0, 0.0, 0.0, 0.0, 1.0],
        ]
    )
    return out, jacobian


_POSITION = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]])


def _position(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return _POSITION @ x


def _position_jacobian(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return _POSITION


class _CoordinatedTurnFilter(ExtendedKalmanFilter):
    """filterpy's ExtendedKalmanFilter on the state [x, vx, y, vy, w] with the coordinated-turn
    transition (linearised at the state it predicts from) and a position measurement, so
    that ``IMMEstimator`` can call its ``predict()`` and ``update(z)`` like a KalmanFilter's.
    Set ``dt`` [s] and ``Q`` before each predict."""

    def __init__(self) -> None:
        super().__init__(dim_x=5, dim_z=2)
        self.dt = 0.0

    def predict(self, u: Any = 0) -> None:
        _, self.F = _turn_step(self.x[:, 0], self.dt)
        super().predict(u)

    def predict_x(self, u: Any = 0) -> None:
        self.x = _turn_step(self.x[:, 0], self.dt)[0][:, None]

    def update(self, z: Any, HJacobian: Any = _position_jacobian, Hx: Any = _position, **kwargs: Any) -> None:  # noqa: N803 (filterpy's names)
        super().update(z, HJacobian, Hx, **kwargs)


@functools.lru_cache(maxsize=256)
def _velocity_noise(dt: float, var: float) -> NDArray[np.float64]:
    """(5, 5) filterpy's white-noise acceleration Q on [x, vx, y, vy] over dt [s], variance
    var [m^2/s^4], nothing on the turn rate. Cached (read-only): ticks repeat a few dt."""
    q = np.zeros((5, 5))
    q[:4, :4] = Q_discrete_white_noise(dim=2, dt=dt, var=var, block_size=2)
    q.setflags(write=False)
    return q


@dataclass
class IMMPredictor(Predictor):
    """An interacting multiple model filter per track (filterpy's ``IMMEstimator``) mixing
    constant velocity with a coordinated turn.

    Each track's state is [x, vx, y, vy, w], w the turn rate [rad/s]. One mode is a
    filterpy ``KalmanFilter`` of constant velocity (w carried along, unused), the other a
    filterpy ``ExtendedKalmanFilter`` of a coordinated turn (the velocity turning at w,
    w a random walk); both measure positions. A new track starts at its first position at
    rest, not turning, in either mode with probability 1/2. The prediction mixes the two
    modes' extrapolations (constant velocity; a turn at the estimated constant rate) by the
    modes' probabilities after the latest update, vectorised over tracks and instants.
    The update runs filterpy's filters one track at a time (they are per-track objects).
    No covariance. A missing track is coasted for up to ``forget_after_s``, then dropped.
    """

    name = "imm"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    acceleration_std: float = 0.5
    """[m/s^2] The process noise of both modes: the standard deviation of filterpy's discrete
    white-noise acceleration (``Q_discrete_white_noise``) on each axis. A finite positive number."""
    turn_rate_std: float = 0.5
    """[rad/s^2] The coordinated-turn mode's process noise on the turn rate: the standard deviation of
    its change per second, held over each interval. A finite positive number."""
    measurement_std: float = 0.05
    """[m] The standard deviation of a position measurement, on each axis; a new track's position
    starts with this spread too. A finite positive number."""
    initial_velocity_std: float = 1.0
    """[m/s] The velocity standard deviation of a new track, which starts at rest. A finite positive
    number."""
    initial_turn_rate_std: float = 0.5
    """[rad/s] The turn-rate standard deviation of a new track, which starts with no turn. A finite
    positive number."""
    switch_probability: float = 0.05
    """[1] The probability of switching from either mode to the other between two updates (the
    Markov chain's off-diagonal entry). A number in (0, 1)."""
    forget_after_s: float = 1.0
    """[s] A track missing from the observations is coasted on the mixed extrapolation for up to this
    long after its last update, then dropped. A finite positive number."""
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        for key in (
            "acceleration_std",
            "turn_rate_std",
            "measurement_std",
            "initial_velocity_std",
            "initial_turn_rate_std",
            "forget_after_s",
        ):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite positive number, found {value!r}")
        if not 0 < self.switch_probability < 1:
            raise ValueError(f"switch_probability must be in (0, 1), found {self.switch_probability!r}")
        self.reset()

    def reset(self) -> None:
        """Forget every track: ``_filters`` maps an id to (its IMMEstimator, its last update
        [s], its radius [m]); the rest are the arrays :meth:`predict` reads, in track order."""
        self._filters: dict[int, tuple[IMMEstimator, float, float]] = {}
        self._latest = None
        self._gather([])

    def _new_filter(self, position: NDArray[np.float64]) -> IMMEstimator:
        x = np.zeros((5, 1))
        x[0, 0], x[2, 0] = position
        p = np.diag([self.measurement_std**2, self.initial_velocity_std**2] * 2 + [self.initial_turn_rate_std**2])
        straight = KalmanFilter(dim_x=5, dim_z=2)
        turning = _CoordinatedTurnFilter()
        for f in (straight, turning):
            f.x, f.P, f.R = x.copy(), p.copy(), np.eye(2) * self.measurement_std**2
        straight.H = _POSITION.copy()
        m = self.switch_probability
        return IMMEstimator([straight, turning], np.array([0.5, 0.5]), np.array([[1 - m, m], [m, 1 - m]]))

    def _step(self, imm: IMMEstimator, dt: float, position: NDArray[np.float64]) -> None:
        straight, turning = imm.filters
        straight.F = np.eye(5)
        straight.F[0, 1] = straight.F[2, 3] = dt
        straight.Q = _velocity_noise(dt, self.acceleration_std**2)
        turning.dt = dt
        turning.Q = _velocity_noise(dt, self.acceleration_std**2).copy()
        turning.Q[4, 4] = (self.turn_rate_std * dt) ** 2
        imm.predict()
        imm.update(position.reshape(2, 1))

    def observe(self, observations: ObstacleObservations) -> None:
        now = observations.time_s
        _check_time_order(self.name, self._latest, now)
        self._filters = {i: t for i, t in self._filters.items() if now - t[1] <= self.forget_after_s}
        for track_id, position, radius in zip(
            observations.ids.tolist(), observations.positions, observations.radii.tolist(), strict=True
        ):
            entry = self._filters.get(track_id)
            if entry is None:
                self._filters[track_id] = (self._new_filter(position), now, radius)
            elif now > entry[1]:  # the same instant again is not a new measurement
                self._step(entry[0], now - entry[1], position)
                self._filters[track_id] = (entry[0], now, radius)
        observed = observations.ids.tolist()
        self._gather(observed + sorted(set(self._filters) - set(observed)))
        self._latest = observations

    def _gather(self, order: list[int]) -> None:
        """Collect the tracks' modes once per observation, for a vectorised predict: ids (N,),
        each mode's state (N, 2, 5), the mode probabilities (N, 2), last update (N,) [s], radius (N,) [m]."""
        entries = [self._filters[i] for i in order]
        self._ids = np.array(order, dtype=np.int64)
        self._modes = np.array([[f.x[:, 0] for f in imm.filters] for imm, _, _ in entries]).reshape(-1, 2, 5)
        self._mu = np.array([imm.mu for imm, _, _ in entries]).reshape(-1, 2)
        self._t = np.array([t for _, t, _ in entries], dtype=float)
        self._r = np.array([r for _, _, r in entries], dtype=float)

    def state_of(self, track_id: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The IMM's mixed state (5,) [x, vx, y, vy, w] and its mode probabilities (2,)
        (constant velocity, coordinated turn) for one track."""
        imm, _, _ = self._filters[track_id]
        return imm.x[:, 0].copy(), np.asarray(imm.mu, dtype=float).copy()

    def _positions(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        """(N, H, 2) [m] the mode-weighted mean of the two modes' extrapolations to ``times`` (H,)."""
        tau = times[None, :] - self._t[:, None]  # (N, H)
        straight, turning = self._modes[:, 0], self._modes[:, 1]
        along = straight[:, None, [0, 2]] + tau[..., None] * straight[:, None, [1, 3]]
        turned = turning[:, None, [0, 2]] + turn_offsets(turning[:, None, [1, 3]], turning[:, None, 4], tau)
        return self._mu[:, 0, None, None] * along + self._mu[:, 1, None, None] * turned

    def tracked(self, now_s: float) -> ObstacleObservations:
        latest = _require(self._latest, self.name)
        times = _check_times(np.array([now_s]), latest.time_s)
        return ObstacleObservations(self._ids, self._positions(times)[:, 0], self._r, now_s)

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        times = _check_times(times_s, latest.time_s)
        return Prediction(self._ids, times, self._positions(times))


# --- the oracle -------------------------------------------------------------------------------


@dataclass
class OraclePredictor(Predictor):
    """The true future: each observed obstacle's real position at every instant, read from
    the trial's generated motion. No real predictor can beat it; it measures what perfect
    prediction is worth. Runs only inside the simulator (``needs_truth``)."""

    name = "oracle"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    needs_truth = True
    _motion: Any = field(default=None, init=False, repr=False)
    _latest: ObstacleObservations | None = field(default=None, init=False, repr=False)

    def reset(self) -> None:
        self._latest = None

    def use_truth(self, motion: Any) -> None:
        self._motion = motion

    def observe(self, observations: ObstacleObservations) -> None:
        if self._motion is None:
            raise RuntimeError("predictor 'oracle' needs the true motion: it runs only in the simulator (use_truth)")
        _check_time_order(self.name, self._latest, observations.time_s)
        self._latest = observations

    def _truth(self, times: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        latest = _require(self._latest, self.name)
        motion = self._motion
        rows = np.searchsorted(motion.ids, latest.ids)
        grid = motion.times_s
        # Linear interpolation on the motion's sample grid, vectorised over obstacles and times.
        position = np.clip(np.interp(times, grid, np.arange(len(grid))), 0, len(grid) - 1)
        lower = np.floor(position).astype(int)
        upper = np.minimum(lower + 1, len(grid) - 1)
        w = (position - lower)[None, :, None]
        path = motion.positions[rows]  # (N, T, 2)
        # On a sample (w = 0) take it as it is: its neighbour may be NaN (the obstacle leaves).
        truth = np.where(w == 0, path[:, lower], (1 - w) * path[:, lower] + w * path[:, upper])
        # An obstacle that leaves (NaN) is held where it was last observed.
        truth = np.where(np.isnan(truth), latest.positions[:, None, :], truth)
        return latest.ids, truth, motion.radii[rows]

    def tracked(self, now_s: float) -> ObstacleObservations:
        ids, truth, radii = self._truth(np.array([now_s]))
        return ObstacleObservations(ids, truth[:, 0], radii, now_s)

    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        latest = _require(self._latest, self.name)
        times = _check_times(times_s, latest.time_s)
        ids, truth, _ = self._truth(times)
        # The truth is never off: every obstacle "holds its course" throughout.
        return Prediction(ids, times, truth, holds_course_until_s=np.full(len(ids), np.inf))


@hookimpl
def register_predictors() -> list[type[Predictor]]:
    return [
        StaticPredictor,
        LinearPredictor,
        SmoothedPredictor,
        KalmanPredictor,
        BatchedKalmanPredictor,
        IMMPredictor,
        OraclePredictor,
    ]
