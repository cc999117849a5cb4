"""The vectorised predictors against straightforward references kept here.

``static`` and ``linear`` keep their tracks as arrays indexed by row; the references below
keep a dict per track and loop over them, as the rules in docs/configuration.md read. The
two must agree bit for bit (np.array_equal) on random observation sequences: ids
appearing, vanishing, reappearing within and after forget_after_s, reordered, observed
twice at one instant. ``kalman_batched`` runs filterpy's equations batched over tracks;
the reference runs one filterpy ``KalmanFilter`` per track (and filterpy's ``predict`` for
the extrapolation), and the two must agree to 1e-12; so must ``kalman`` (filterpy's
filters themselves) and ``kalman_batched``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise, kinematic_state_transition
from filterpy.kalman import KalmanFilter
from filterpy.kalman import predict as filterpy_predict
from scipy.linalg import block_diag

from navkit.plugin.obstacles import ObstacleObservations
from navkit_builtins.predictors import BatchedKalmanPredictor, LinearPredictor, StaticPredictor, _rows_of

AXIS = 0.1 * np.arange(1, 21)  # the shipped presets' time axis: 2 s in 0.1 s steps
DENSE_IDS = np.arange(25)
SPARSE_IDS = np.array([-(2**62), -7, 3, 10**9, 10**12 + 5, 2**62, 17, 4, 123456789, 8, 0, 1])


def random_sequence(seed: int, ticks: int = 60, pool: np.ndarray = DENSE_IDS) -> list[ObstacleObservations]:
    """Observations of obstacles from ``pool`` moving at random velocities: each tick a
    random subset (sometimes none, sometimes all) in a random order, after a random time
    step that may be 0 (the same instant again), short, or longer than forget_after_s."""
    rng = np.random.default_rng(seed)
    position = rng.uniform(-8.0, 8.0, (len(pool), 2))
    velocity = rng.uniform(-1.5, 1.5, (len(pool), 2))
    radius = rng.uniform(0.1, 0.5, len(pool))
    t, out = rng.uniform(0.0, 3.0), []
    for _ in range(ticks):
        dt = rng.choice([0.0, 0.05, 0.1, 0.1, 0.1, 0.2, 0.35, 0.9, 1.4])
        t = t + dt
        position = position + dt * velocity + rng.normal(0.0, 0.02, position.shape)
        p_seen = rng.choice([0.0, 0.3, 0.7, 0.9, 1.0])
        rows = np.flatnonzero(rng.random(len(pool)) < p_seen)
        rng.shuffle(rows)
        if rng.random() < 0.2:
            radius[rows] = rng.uniform(0.1, 0.5, len(rows))  # radii may change between sightings
        out.append(ObstacleObservations(pool[rows], position[rows], radius[rows], t))
    return out


# --- static and linear --------------------------------------------------------------------


@dataclass
class _Track:
    position: np.ndarray
    time: float
    velocity: np.ndarray
    radius: float


class ReferenceTracker:
    """static (``moving=False``) and linear, one dict entry per track, in the documented
    order: the latest observation's ids in its order, then the coasted tracks."""

    def __init__(self, forget_after_s: float, moving: bool) -> None:
        self.forget_after_s, self.moving = forget_after_s, moving
        self.tracks: dict[int, _Track] = {}

    def observe(self, obs: ObstacleObservations) -> None:
        now, tracks = obs.time_s, {}
        for track_id, z, radius in zip(obs.ids.tolist(), obs.positions, obs.radii.tolist(), strict=True):
            velocity = np.zeros(2)
            old = self.tracks.get(track_id)
            if self.moving and old is not None and now - old.time <= self.forget_after_s:
                gap = now - old.time  # the true gap since it was last seen
                velocity = (z - old.position) / gap if gap > 0 else old.velocity
            tracks[track_id] = _Track(z.copy(), now, velocity, radius)
        for track_id, old in self.tracks.items():  # coasted, in their previous order
            if track_id not in tracks and now - old.time <= self.forget_after_s:
                tracks[track_id] = old
        self.tracks = tracks

    def tracked(self, now_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ids = np.array(list(self.tracks), dtype=np.int64)
        positions = np.array([tr.position + (now_s - tr.time) * tr.velocity for tr in self.tracks.values()]).reshape(
            -1, 2
        )
        radii = np.array([tr.radius for tr in self.tracks.values()])
        return ids, positions, radii

    def predict(self, times: np.ndarray) -> np.ndarray:
        rows = []
        for tr in self.tracks.values():
            rows.append(np.array([tr.position + (t - tr.time) * tr.velocity for t in times.tolist()]))
        return np.array(rows).reshape(len(self.tracks), len(times), 2)


@pytest.mark.parametrize("kind", ["static", "linear"])
@pytest.mark.parametrize("seed", range(30))
def test_tracking_predictors_equal_the_reference_bit_for_bit(kind, seed):
    forget = [0.25, 0.5, 1.0, 3.0][seed % 4]
    pool = SPARSE_IDS if seed % 3 == 0 else DENSE_IDS  # both id look-ups: binary search and table
    cls = StaticPredictor if kind == "static" else LinearPredictor
    p, ref = cls(forget_after_s=forget), ReferenceTracker(forget, moving=kind == "linear")
    for obs in random_sequence(seed, pool=pool):
        p.observe(obs)
        ref.observe(obs)
        for now in (obs.time_s, obs.time_s + 0.05):
            got = p.tracked(now)
            ids, positions, radii = ref.tracked(now)
            assert np.array_equal(got.ids, ids)
            assert np.array_equal(got.positions, positions)
            assert np.array_equal(got.radii, radii)
        times = obs.time_s + AXIS
        pred = p.predict(times)
        assert np.array_equal(pred.ids, ids)
        assert np.array_equal(pred.positions, ref.predict(times))
        assert pred.covariance is None
        if kind == "linear":
            assert np.array_equal(
                p.velocities, np.array([ref.tracks[i].velocity for i in obs.ids.tolist()]).reshape(-1, 2)
            )


def test_the_sequences_exercise_every_rule():
    # Reappearance within and after forget_after_s, coasting, reordering, repeated instants.
    seen_gap, repeated, reordered, coasted = set(), False, False, False
    for seed in range(40):
        forget = [0.25, 0.5, 1.0, 3.0][seed % 4]
        last: dict[int, float] = {}
        previous = None
        for obs in random_sequence(seed):
            for i in obs.ids.tolist():
                if i in last and obs.time_s > last[i]:
                    seen_gap.add(obs.time_s - last[i] <= forget)
            if previous is not None:
                repeated |= obs.time_s == previous.time_s and len(obs) > 0
                common = [i for i in obs.ids.tolist() if i in set(previous.ids.tolist())]
                reordered |= common != [i for i in previous.ids.tolist() if i in set(common)]
                coasted |= bool(set(previous.ids.tolist()) - set(obs.ids.tolist()))
            last.update((i, obs.time_s) for i in obs.ids.tolist())
            previous = obs
    assert seen_gap == {True, False} and repeated and reordered and coasted


@pytest.mark.parametrize("pool", [DENSE_IDS, SPARSE_IDS])
def test_row_lookup_matches_a_dict(pool):
    rng = np.random.default_rng(5)
    for _ in range(200):
        keys = rng.permutation(pool)[: rng.integers(0, len(pool) + 1)]
        queries = rng.permutation(pool)[: rng.integers(0, len(pool) + 1)]
        where = {k: row for row, k in enumerate(keys.tolist())}
        assert _rows_of(keys, queries).tolist() == [where.get(q, -1) for q in queries.tolist()]


# --- kalman ---------------------------------------------------------------------------------


@functools.lru_cache(maxsize=4096)
def _transition(order: int, dt: float) -> np.ndarray:
    return block_diag(*[kinematic_state_transition(order, dt)] * 2)


@functools.lru_cache(maxsize=4096)
def _noise(order: int, dt: float, var: float) -> np.ndarray:
    return Q_discrete_white_noise(dim=order + 1, dt=dt, var=var, block_size=2)


class ReferenceKalman:
    """One filterpy KalmanFilter per track: predict over the time since the track's last
    update, then update with its position; a track unseen for longer than forget_after_s
    is dropped (and restarts when seen again); the same instant again is not a new
    measurement. Tracks: the observed ones in observation order, then coasted ones by id."""

    def __init__(
        self, dynamics: str, acceleration_std=0.5, measurement_std=0.05, initial_velocity_std=1.0, forget_after_s=1.0
    ):
        self.order = 1 if dynamics == "constant_velocity" else 2
        self.q, self.sz, self.sv, self.forget = acceleration_std, measurement_std, initial_velocity_std, forget_after_s
        self.tracks: dict[int, list] = {}
        self.ids: list[int] = []
        self.latest: float | None = None

    def _transition(self, dt: float) -> np.ndarray:
        return _transition(self.order, dt)

    def _noise(self, dt: float) -> np.ndarray:
        return _noise(self.order, dt, self.q**2)

    def _new_filter(self, z: np.ndarray) -> KalmanFilter:
        d = self.order + 1
        kf = KalmanFilter(dim_x=2 * d, dim_z=2)
        kf.x = np.zeros((2 * d, 1))
        kf.x[0, 0], kf.x[d, 0] = z
        kf.P = np.diag(
            [self.sz**2, self.sv**2] + [self.q**2] * (d - 2) + [self.sz**2, self.sv**2] + [self.q**2] * (d - 2)
        )
        kf.H = np.zeros((2, 2 * d))
        kf.H[0, 0] = kf.H[1, d] = 1.0
        kf.R = np.eye(2) * self.sz**2
        return kf

    def observe(self, obs: ObstacleObservations) -> None:
        now = obs.time_s
        same_instant = self.latest is not None and now == self.latest
        self.tracks = {i: tr for i, tr in self.tracks.items() if now - tr[1] <= self.forget}
        for track_id, z, radius in zip(obs.ids.tolist(), obs.positions, obs.radii.tolist(), strict=True):
            if track_id not in self.tracks:
                self.tracks[track_id] = [self._new_filter(z), now, radius]
                continue
            kf, last, _ = self.tracks[track_id]
            if same_instant or now == last:
                continue
            kf.predict(F=self._transition(now - last), Q=self._noise(now - last))
            kf.update(z.reshape(2, 1))
            self.tracks[track_id] = [kf, now, radius]
        self.ids = obs.ids.tolist() + sorted(set(self.tracks) - set(obs.ids.tolist()))
        self.latest = now

    def predict(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = self.order + 1
        means = np.zeros((len(self.ids), len(times), 2))
        covs = np.zeros((len(self.ids), len(times), 2, 2))
        for n, track_id in enumerate(self.ids):
            kf, last, _ = self.tracks[track_id]
            for h, t in enumerate(times.tolist()):
                x, p = filterpy_predict(kf.x, kf.P, F=self._transition(t - last), Q=self._noise(t - last))
                means[n, h] = x[[0, d], 0]
                covs[n, h] = p[np.ix_([0, d], [0, d])]
        return means, covs


def close(actual, expected, what):
    """Equal to 1e-12: relative to each value, with 1e-12 absolute slack for values near 0
    (positions are metres, covariances square metres; none is far below 1e-6)."""
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12, err_msg=what)


@pytest.mark.parametrize("dynamics", ["constant_velocity", "constant_acceleration"])
@pytest.mark.parametrize("seed", range(12))
def test_batched_kalman_equals_one_filterpy_filter_per_track(dynamics, seed):
    settings = dict(
        acceleration_std=[0.5, 0.2, 1.3][seed % 3],
        measurement_std=[0.05, 0.2][seed % 2],
        initial_velocity_std=[1.0, 0.4][seed % 2],
        forget_after_s=[0.25, 1.0, 3.0][seed % 3],
    )
    p, ref = BatchedKalmanPredictor(dynamics=dynamics, **settings), ReferenceKalman(dynamics, **settings)
    pool = SPARSE_IDS if seed % 4 == 0 else DENSE_IDS
    for obs in random_sequence(1000 + seed, ticks=40, pool=pool):
        p.observe(obs)
        ref.observe(obs)
        for track_id in ref.ids:
            kf = ref.tracks[track_id][0]
            state, cov = p.state_of(track_id)
            close(state, kf.x.ravel(), f"state of {track_id}")
            close(cov, kf.P, f"covariance of {track_id}")
        tracked = p.tracked(obs.time_s + 0.05)
        assert tracked.ids.tolist() == ref.ids
        assert np.array_equal(tracked.radii, [ref.tracks[i][2] for i in ref.ids])
        means, _ = ref.predict(np.array([obs.time_s + 0.05]))
        close(tracked.positions, means[:, 0], "tracked positions")
        times = obs.time_s + AXIS[[0, 4, 9, 19]]  # the batch is the same at every step
        pred = p.predict(times)
        means, covs = ref.predict(times)
        assert pred.ids.tolist() == ref.ids
        close(pred.positions, means, "predicted positions")
        close(pred.covariance, covs, "predicted covariances")


def test_batched_kalman_stays_within_1e_12_over_a_long_track():
    # 300 updates of 40 tracks with missed detections: rounding does not accumulate.
    p, ref = BatchedKalmanPredictor(dynamics="constant_acceleration"), ReferenceKalman("constant_acceleration")
    rng = np.random.default_rng(9)
    for k in range(300):
        t = 0.1 * k
        ids = np.flatnonzero(rng.random(40) < 0.9)
        z = np.column_stack([np.sin(t + ids), 0.3 * t * np.cos(ids)]) + rng.normal(0.0, 0.05, (len(ids), 2))
        obs = ObstacleObservations(ids, z, np.full(len(ids), 0.2), t)
        p.observe(obs)
        ref.observe(obs)
    for track_id in ref.ids:
        state, cov = p.state_of(track_id)
        close(state, ref.tracks[track_id][0].x.ravel(), f"state of {track_id}")
        close(cov, ref.tracks[track_id][0].P, f"covariance of {track_id}")
    pred, (means, covs) = p.predict(t + AXIS), ref.predict(t + AXIS)
    close(pred.positions, means, "predicted positions")
    close(pred.covariance, covs, "predicted covariances")


def test_kalman_state_of_an_unknown_track_raises():
    p = BatchedKalmanPredictor()
    p.observe(ObstacleObservations(np.array([3]), np.array([[0.0, 0.0]]), np.array([0.2]), 0.0))
    with pytest.raises(KeyError):
        p.state_of(4)


def test_the_reference_transition_is_the_kinematic_one():
    # The reference's F is filterpy's kinematic transition, per axis.
    f = ReferenceKalman("constant_acceleration")._transition(0.3)
    assert (
        f.shape == (6, 6) and math.isclose(f[0, 2], 0.5 * 0.09) and f[3, 5] == pytest.approx(0.045) and f[0, 3] == 0.0
    )


@pytest.mark.parametrize("dynamics", ["constant_velocity", "constant_acceleration"])
def test_kalman_and_kalman_batched_agree_to_1e_12(dynamics):
    from navkit_builtins.predictors import KalmanPredictor

    rng = np.random.default_rng(11)
    filterpy_based, batched = KalmanPredictor(dynamics=dynamics), BatchedKalmanPredictor(dynamics=dynamics)
    positions = rng.uniform(-3, 3, (8, 2))
    velocities = rng.uniform(-1, 1, (8, 2))
    for tick in range(40):
        seen = np.flatnonzero(rng.random(8) > 0.15)  # missed detections: coasted tracks
        obs = ObstacleObservations(
            seen,
            positions[seen] + 0.1 * tick * velocities[seen] + rng.normal(0, 0.03, (seen.size, 2)),
            np.full(seen.size, 0.2),
            0.1 * tick,
        )
        for p in (filterpy_based, batched):
            p.observe(obs)
        times = 0.1 * tick + 0.1 * np.arange(1, 21)
        a, b = filterpy_based.predict(times), batched.predict(times)
        assert np.array_equal(a.ids, b.ids)
        np.testing.assert_allclose(a.positions, b.positions, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-12, atol=1e-12)
