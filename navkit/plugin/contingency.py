"""Contingency manoeuvres, and where moving obstacles may be: the machinery of the
``contingency`` constraint and of the ``manoeuvre`` fallback.

A *manoeuvre* is a short control law from a starting velocity (v0, omega0): a target
for the speed and one for the turn rate, each approached at the robot's acceleration
limits, in one or two phases. The library (:data:`MANOEUVRES`), each name a row of
:func:`manoeuvre_controls`:

==========================  ====================================  =========================
manoeuvre                   speed v                               turn rate omega
==========================  ====================================  =========================
``hold``                    the candidate's own control sequence (as it was sampled)
``brake``                   to rest (max(v_min, 0))               to 0
``brake_left``, ``_right``  to rest                               to +omega_max, -omega_max
``accelerate``              to v_max                              to 0
``accelerate_left``, ...    to v_max                              to +omega_max, -omega_max
``turn_left_then_go``, ...  to rest for ``turn_s``, then v_max    +-omega_max for ``turn_s``,
                                                                  then 0
==========================  ====================================  =========================

"brake then turn" is ``brake_left``/``brake_right`` (slowing while turning hard, then
turning in place at rest), "accelerate away" the three ``accelerate`` rows, "hard turn
then go" the two ``turn_..._then_go`` rows. Every row changes each control by at most
the acceleration limits allow over each step (closed form: x(t) = x0 + clip(target - x0,
-a t, a t) per phase), so every manoeuvre is one the robot can drive.

*Where an obstacle may be* at look-ahead time t [s after now] (:class:`ObstacleSets`):

- its **expected set**: the disc around its predicted position, widened by
  ``min(growth * speed * (t - t0), growth_max_m)`` once t passes t0, the time for which
  the predictor says it holds its course (``Prediction.holds_course_until_s``, read as
  ``TickContext.steady_s``; 0 if it does not say), and, where a speed bound is known, cut
  down to the reachable set (both must contain the obstacle, so the robot keeps clear of
  their intersection);
- its **reachable set**, where a speed bound v_b is known: the disc of radius
  v_b * (t - t0) around its predicted position at t0 (its course is held until t0, any
  course after): the only places an obstacle no faster than v_b can be.

Distances are surface distances [m] (centre distance less both radii), each the exact
closest approach during a rollout step (robot and obstacle centre both moving straight
between samples), less the set's radius at the step's end (its largest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from navkit.kernels import SWEEP_EXACT_BELOW_M, sweep_block
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.rollout import rollout_controls
from navkit.plugin.window import DynamicWindow

if TYPE_CHECKING:
    from navkit.plugin.context import TickContext

#: The manoeuvre library, in the order a fallback breaks ties by.
MANOEUVRES: tuple[str, ...] = (
    "hold",
    "brake",
    "brake_left",
    "brake_right",
    "accelerate",
    "accelerate_left",
    "accelerate_right",
    "turn_left_then_go",
    "turn_right_then_go",
)

#: Each manoeuvre but ``hold`` as phases (duration key, speed target, turn target): the
#: speed target ``"rest"`` or ``"max"``, the turn target in units of omega_max; a duration
#: key ``"turn"`` lasts ``turn_s``, ``None`` the rest of the horizon.
_PHASES: dict[str, tuple[tuple[str | None, str, float], ...]] = {
    "brake": ((None, "rest", 0.0),),
    "brake_left": ((None, "rest", 1.0),),
    "brake_right": ((None, "rest", -1.0),),
    "accelerate": ((None, "max", 0.0),),
    "accelerate_left": ((None, "max", 1.0),),
    "accelerate_right": ((None, "max", -1.0),),
    "turn_left_then_go": (("turn", "rest", 1.0), (None, "max", 0.0)),
    "turn_right_then_go": (("turn", "rest", -1.0), (None, "max", 0.0)),
}

#: The robot counts as at rest once its commanded speed |v| is at most this [m/s].
REST_BELOW_M_S = 1e-9


def check_manoeuvres(names: tuple[str, ...]) -> None:
    """Refuse an empty, repeating or unknown list of manoeuvre names, naming the valid ones."""
    if not names:
        raise ValueError(f"manoeuvres: expected at least one of {', '.join(MANOEUVRES)}")
    unknown = [n for n in names if n not in MANOEUVRES]
    if unknown:
        raise ValueError(
            f"manoeuvres: unknown {', '.join(repr(n) for n in unknown)}; valid manoeuvres: {', '.join(MANOEUVRES)}"
        )
    if len(set(names)) != len(names):
        raise ValueError(f"manoeuvres: each name once, found {list(names)}")


def _ramp(
    start: NDArray[np.float64], target: NDArray[np.float64], rate: float, elapsed: NDArray[np.float64]
) -> NDArray[np.float64]:
    """start (M, 1) moved towards target (M, 1) at ``rate`` per second, after ``elapsed`` (H,) [s] >= 0: (M, H)."""
    reach = rate * elapsed
    return start + np.clip(target - start, -reach, reach)


def manoeuvre_controls(
    names: tuple[str, ...],
    start: NDArray[np.float64],
    elapsed: NDArray[np.float64],
    limits: RobotLimits,
    turn_s: float,
) -> NDArray[np.float64]:
    """The control rows of each manoeuvre from each starting velocity.

    names: C manoeuvres of :data:`MANOEUVRES` but ``hold``. start: (M, 2) the velocity
    (v [m/s], omega [rad/s]) each starts from. elapsed: (H',) the time [s] since the
    manoeuvre began at which each row is reached (its step's end), increasing, > 0.
    turn_s: [s] the turn phase of ``turn_..._then_go``.

    Returns (M, C, H', 2): row j of manoeuvre c from start m, v [m/s] and omega [rad/s],
    within [max(v_min, ...), v_max] x [-omega_max, omega_max] and changing by at most the
    acceleration limits times the time between rows (and from ``start`` to the first row).
    """
    m, h = start.shape[0], elapsed.shape[0]
    out = np.empty((m, len(names), h, 2))
    rest = min(max(limits.v_min, 0.0), limits.v_max)
    v0, w0 = start[:, 0:1], start[:, 1:2]
    for c, name in enumerate(names):  # the library's rows: a handful, not candidates or steps
        phases = _PHASES[name]
        v, w = v0, w0
        begun = 0.0  # [s] when the current phase began
        v_rows = np.empty((m, h))
        w_rows = np.empty((m, h))
        for p, (duration, speed, turn) in enumerate(phases):
            end = math.inf if duration is None else begun + turn_s
            rows = (elapsed > begun) & (elapsed <= end) if p else elapsed <= end
            v_target = np.full((m, 1), rest if speed == "rest" else limits.v_max)
            w_target = np.full((m, 1), turn * limits.omega_max)
            since = np.maximum(elapsed - begun, 0.0)
            v_phase = _ramp(v, v_target, limits.linear_acceleration, since)
            w_phase = _ramp(w, w_target, limits.angular_acceleration, since)
            v_rows[:, rows] = v_phase[:, rows]
            w_rows[:, rows] = w_phase[:, rows]
            if duration is not None:  # where the next phase starts from
                at_end = np.array([turn_s])
                v = _ramp(v, v_target, limits.linear_acceleration, at_end)
                w = _ramp(w, w_target, limits.angular_acceleration, at_end)
                begun = end
        out[:, c, :, 0] = v_rows
        out[:, c, :, 1] = w_rows
    return out


def branched_controls(
    controls: NDArray[np.float64],
    time_axis: NDArray[np.float64],
    branch: int,
    names: tuple[str, ...],
    limits: RobotLimits,
    turn_s: float,
) -> NDArray[np.float64]:
    """Each candidate's control sequence for its first ``branch`` steps, then each
    manoeuvre of ``names`` from the velocity it reached.

    controls: (K, H, 2) the candidates' sequences. time_axis: (H,) [s after now].
    branch: 1 <= branch <= H, the steps of the candidate executed first (one control
    period). names: manoeuvres of :data:`MANOEUVRES`; ``hold`` keeps the candidate's own
    rows. Returns (K, C, H, 2).
    """
    k, h, _ = controls.shape
    out = np.empty((k, len(names), h, 2))
    out[:, :, :branch] = controls[:, None, :branch]
    driven = [n for n in names if n != "hold"]
    if branch < h:
        if "hold" in names:
            out[:, names.index("hold"), branch:] = controls[:, branch:]
        if driven:
            elapsed = time_axis[branch:] - time_axis[branch - 1]
            rows = manoeuvre_controls(tuple(driven), controls[:, branch - 1], elapsed, limits, turn_s)
            for c, name in enumerate(driven):
                out[:, names.index(name), branch:] = rows[:, c]
    return out


def manoeuvres_from(
    state: RobotState,
    names: tuple[str, ...],
    time_axis: NDArray[np.float64],
    control_period_s: float | None,
    limits: RobotLimits,
    turn_s: float,
    window: DynamicWindow | None = None,
) -> NDArray[np.float64]:
    """(C, H, 2) each manoeuvre of ``names`` begun now from the robot's velocity (``hold``
    holds it). The first row's change is bounded by what one control period allows (or
    one rollout step, the shorter), each later row's by the step between them; every row is
    then clipped to the robot's limits and the first into ``window`` (default: the window
    reachable within one control period), so that a robot found beyond its limits is
    brought back into them as the window allows (clipping never widens a step)."""
    first = float(time_axis[0]) if control_period_s is None else min(float(time_axis[0]), float(control_period_s))
    elapsed = first + (time_axis - time_axis[0])
    start = np.array([[state.v, state.omega]])
    driven = tuple(n for n in names if n != "hold")
    out = np.empty((len(names), time_axis.shape[0], 2))
    if "hold" in names:
        out[names.index("hold")] = (state.v, state.omega)
    if driven:
        rows = manoeuvre_controls(driven, start, elapsed, limits, turn_s)[0]
        for c, name in enumerate(driven):
            out[names.index(name)] = rows[c]
    np.clip(out[..., 0], limits.v_min, limits.v_max, out=out[..., 0])
    np.clip(out[..., 1], -limits.omega_max, limits.omega_max, out=out[..., 1])
    if window is None:
        window = DynamicWindow.reachable(state, limits, first)
    np.clip(out[:, 0, 0], window.v_low, window.v_high, out=out[:, 0, 0])
    np.clip(out[:, 0, 1], window.omega_low, window.omega_high, out=out[:, 0, 1])
    return out


def branch_step(time_axis: NDArray[np.float64], control_period_s: float | None) -> int:
    """How many rollout steps one control period spans: the steps up to the first instant
    at or after ``control_period_s`` (None: one step), at most H - 1 so that something is
    left to branch (H = 1: 1)."""
    h = time_axis.shape[0]
    if control_period_s is None:
        steps = 1
    else:
        steps = int(np.searchsorted(time_axis, control_period_s - 1e-9)) + 1
    return max(1, min(steps, h - 1)) if h > 1 else 1


def rest_index(controls: NDArray[np.float64]) -> NDArray[np.intp]:
    """(M,) the first step from which a sequence (M, H, 2) stays at rest (|v| at most
    :data:`REST_BELOW_M_S` in that row and every later one); H where it never comes to rest."""
    moving = np.abs(controls[..., 0]) > REST_BELOW_M_S  # (M, H)
    h = controls.shape[1]
    # The last moving row, + 1; 0 where no row moves.
    last = h - np.argmax(moving[:, ::-1], axis=1)
    return np.where(moving.any(axis=1), last, 0)


def swept_surface_distance(
    positions: NDArray[np.float64],
    here: NDArray[np.float64],
    centres_now: NDArray[np.float64],
    centres: NDArray[np.float64],
    contact: NDArray[np.float64],
    exact_below_m: float = SWEEP_EXACT_BELOW_M,
) -> NDArray[np.float64]:
    """(M, H, N) least surface distance [m] during each step between a robot moving straight
    from ``here`` (2,) through ``positions`` (M, H, 2) and each obstacle centre moving
    straight from ``centres_now`` (N, 2) through ``centres`` (N, H, 2), less the contact
    distance ``contact`` (N,) [m]: the exact closest approach of the relative motion
    wherever it is below ``exact_below_m`` [m]; above, the lesser of the step's two ends
    (within a step every point lies within half the largest relative displacement of an
    end, so a step whose ends are both farther than that cannot come nearer)."""
    m = positions.shape[0]
    # Sampled surface distances at the step ends, computed obstacle-major (N, M, H) for fast
    # reductions and used as an (M, H, N) view.
    sampled = np.hypot(
        positions[None, :, :, 0] - centres[:, None, :, 0], positions[None, :, :, 1] - centres[:, None, :, 1]
    )
    sampled -= contact[:, None, None]
    robot_step = np.diff(np.concatenate([np.broadcast_to(here, (m, 1, 2)), positions], axis=1), axis=1)
    centre_step = np.diff(np.concatenate([centres_now[:, None, :], centres], axis=1), axis=1)
    half = 0.5 * (
        float(np.hypot(robot_step[..., 0], robot_step[..., 1]).max(initial=0.0))
        + float(np.hypot(centre_step[..., 0], centre_step[..., 1]).max(initial=0.0))
    )
    return sweep_block(np.moveaxis(sampled, 0, 2), positions, here, centres_now, centres, contact, half, exact_below_m)


def _interpolate_path(
    now: NDArray[np.float64], path: NDArray[np.float64], time_axis: NDArray[np.float64], at: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N, H, 2) each obstacle's position at the look-ahead times ``at`` (N, H) [s], linear
    between its position ``now`` (N, 2) at 0 and its path (N, H, 2) at ``time_axis`` (H,),
    held at the last instant beyond it."""
    times = np.concatenate([[0.0], time_axis])  # (H + 1,)
    points = np.concatenate([now[:, None, :], path], axis=1)  # (N, H + 1, 2)
    at = np.clip(at, 0.0, times[-1])
    upper = np.clip(np.searchsorted(times, at, side="left"), 1, times.shape[0] - 1)  # (N, H)
    lower = upper - 1
    w = ((at - times[lower]) / (times[upper] - times[lower]))[..., None]
    rows = np.arange(now.shape[0])[:, None]
    position: NDArray[np.float64] = (1.0 - w) * points[rows, lower] + w * points[rows, upper]
    return position


@dataclass(frozen=True, eq=False)
class ObstacleSets:
    """Where each obstacle of one tick may be at each rollout instant (the module's
    *expected* and *reachable* sets), for any batch of robot trajectories.

    time_axis: (H,) [s after now]. ids: (N,). now: (N, 2) positions now [m]; predicted:
    (N, H, 2) [m]; contact: (N,) centre distance [m] at which the robot touches each.
    margin: (H, N) [m] how far the expected set reaches beyond the prediction.
    reach_centres: (N, H, 2) [m] and reach_radius: (H, N) [m], the reachable discs;
    guarded: (H, N) where the reachable disc is the obstacle's possible set (it has a speed
    bound, and the instant is within ``reachable_for_s`` of its course change); elsewhere its
    possible set is its expected set.
    """

    time_axis: NDArray[np.float64]
    ids: NDArray[np.int64]
    now: NDArray[np.float64]
    predicted: NDArray[np.float64]
    contact: NDArray[np.float64]
    margin: NDArray[np.float64]
    reach_centres: NDArray[np.float64]
    reach_radius: NDArray[np.float64]
    guarded: NDArray[np.bool_]

    @classmethod
    def of(
        cls,
        context: TickContext,
        growth: float = 0.0,
        growth_max_m: float = math.inf,
        reachable_for_s: float = math.inf,
        unvouched_for_s: float = math.inf,
    ) -> ObstacleSets:
        """The sets of ``context``'s obstacles: its prediction, widened by
        :meth:`TickContext.look_ahead_margin` with ``growth`` and ``growth_max_m`` (from
        each obstacle's :attr:`~TickContext.steady_s` t0 on), and the reachable discs of its
        speed bounds (:attr:`TickContext.speed_bound_m_s`), the possible sets up to
        t0 + ``reachable_for_s`` [s] for an obstacle whose course the predictor vouches for
        (``Prediction.holds_course_until_s`` above -inf), up to ``unvouched_for_s`` [s] from now
        for the others (inf: the whole horizon; +inf from the predictor, as the oracle's,
        vouches for the whole horizon): what the robot guards against until it will
        have seen where the obstacle went."""
        time_axis = context.time_axis
        n, h = len(context.obstacles), time_axis.shape[0]
        margin = context.look_ahead_margin(growth, growth_max_m)[0] if growth > 0 else np.zeros((h, n))
        steady = context.steady_s  # (N,)
        bound = context.speed_bound_m_s
        bounded = np.zeros(n, dtype=bool) if bound is None else np.isfinite(bound)
        until = context.prediction.holds_course_until_s
        vouched = np.zeros(n, dtype=bool) if until is None else until > -np.inf  # +inf: vouched for ever (the oracle)
        window = np.where(vouched, reachable_for_s, unvouched_for_s)  # (N,) [s]
        guarded = bounded[None, :] & (time_axis[:, None] <= steady[None, :] + window[None, :] + 1e-9)  # (H, N)
        held = np.minimum(time_axis[None, :], steady[:, None])  # (N, H) how long each holds its course by then
        centres = _interpolate_path(context.obstacles.positions, context.prediction.positions, time_axis, held)
        speed = np.zeros(n) if bound is None else np.where(bounded, bound, 0.0)
        radius = (speed[:, None] * np.maximum(time_axis[None, :] - steady[:, None], 0.0)).T  # (H, N)
        return cls(
            time_axis,
            context.obstacles.ids,
            context.obstacles.positions,
            context.prediction.positions,
            context.contact_distance,
            margin,
            centres,
            radius,
            guarded,
        )

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def nearby(self, positions: NDArray[np.float64], here: NDArray[np.float64], within_m: float) -> ObstacleSets:
        """The sets of the obstacles whose expected or reachable set may come within
        ``within_m`` [m] (surface distance) of the robot during some step of the paths
        through ``positions`` (M, H, 2) from ``here`` (2,); the others are farther than that
        throughout. The bound, per step: the box around every path's positions at the
        step's two ends, against the box around the obstacle's centres then, less its sets'
        radius at the step's end."""
        if not len(self):
            return self
        xs, ys = positions[:, :, 0], positions[:, :, 1]
        low = np.stack([xs.min(axis=0), ys.min(axis=0)], axis=1)  # (H, 2) over the paths
        high = np.stack([xs.max(axis=0), ys.max(axis=0)], axis=1)
        low = np.minimum(low, np.concatenate([here[None], low[:-1]]))  # the step's start too
        high = np.maximum(high, np.concatenate([here[None], high[:-1]]))
        spread = np.maximum(self.margin, np.where(self.guarded, self.reach_radius, 0.0))  # (H, N)
        before = np.concatenate([self.now[:, None, :], self.predicted[:, :-1]], axis=1)  # (N, H, 2)
        reach_before = np.concatenate([self.now[:, None, :], self.reach_centres[:, :-1]], axis=1)
        track_low = np.minimum.reduce([before, self.predicted, reach_before, self.reach_centres])  # (N, H, 2)
        track_high = np.maximum.reduce([before, self.predicted, reach_before, self.reach_centres])
        gap = np.maximum(np.maximum(low[None] - track_high, track_low - high[None]), 0.0)  # (N, H, 2)
        lower = np.hypot(gap[..., 0], gap[..., 1]) - self.contact[:, None] - spread.T  # (N, H)
        keep = (lower <= within_m + 1e-9).any(axis=1)
        if keep.all():
            return self
        return ObstacleSets(
            self.time_axis,
            self.ids[keep],
            self.now[keep],
            self.predicted[keep],
            self.contact[keep],
            self.margin[:, keep],
            self.reach_centres[keep],
            self.reach_radius[:, keep],
            self.guarded[:, keep],
        )

    def distances(
        self,
        positions: NDArray[np.float64],
        here: NDArray[np.float64],
        exact_below_m: float = SWEEP_EXACT_BELOW_M,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(M, H, N) twice: the least surface distance [m] during each step of the robot's
        path (from ``here`` (2,) through ``positions`` (M, H, 2)) to each obstacle's
        expected set, and to where it can possibly be.

        Expected: the prediction widened by :attr:`margin` (at the step's end), cut down to
        the reachable set where there is one (the larger of the two distances: outside
        either is outside both). Possible: the reachable set (its radius at the step's
        end) where it is guarded (:attr:`guarded`), else the expected set. Exact below
        ``exact_below_m`` [m] (:func:`swept_surface_distance`)."""
        expected = (
            swept_surface_distance(positions, here, self.now, self.predicted, self.contact, exact_below_m) - self.margin
        )
        if not self.guarded.any():
            return expected, expected
        reachable = (
            swept_surface_distance(positions, here, self.now, self.reach_centres, self.contact, exact_below_m)
            - self.reach_radius
        )
        expected = np.where(self.guarded, np.maximum(expected, reachable), expected)
        return expected, np.where(self.guarded, reachable, expected)

    def guarded_distance(self, possible: NDArray[np.float64]) -> NDArray[np.float64]:
        """(M, H, N) the ``possible`` distances [m] (of :meth:`distances`) where the reachable
        disc is the possible set (:attr:`guarded`), +inf elsewhere."""
        return np.where(self.guarded, possible, np.inf)


@dataclass(frozen=True, eq=False)
class ManoeuvreOutcomes:
    """How each of M control sequences over H steps fares against a tick's :class:`ObstacleSets`.

    first_expected, first_possible: (M,) the first step [index] at which the sequence comes
    within the margin of an expected (possible) set, H where it never does;
    first_reachable: the same for the possible sets where they are reachable discs (the
    guarded instants of :class:`ObstacleSets`). rest: (M,) the step from which it stays at
    rest (:func:`rest_index`), H if never. expected_row, possible_row: (M,) the obstacle row
    (of the tick's obstacles) of that first step, -1 if none. room: (M,) least surface
    distance [m] to the expected sets over the horizon (+inf without obstacles). steps: H.
    possible_room: (M,) least surface distance [m] to the possible sets over the horizon,
    negative for the deepest intrusion into one (+inf without obstacles).
    """

    first_expected: NDArray[np.intp]
    first_possible: NDArray[np.intp]
    first_reachable: NDArray[np.intp]
    rest: NDArray[np.intp]
    expected_row: NDArray[np.intp]
    possible_row: NDArray[np.intp]
    room: NDArray[np.float64]
    steps: int
    possible_room: NDArray[np.float64]

    @property
    def clear_of_expected(self) -> NDArray[np.bool_]:
        """(M,) never within the margin of an expected set over the whole horizon."""
        clear: NDArray[np.bool_] = self.first_expected == self.steps
        return clear

    @property
    def clear_of_possible(self) -> NDArray[np.bool_]:
        """(M,) never within the margin of a possible set over the whole horizon."""
        clear: NDArray[np.bool_] = self.first_possible == self.steps
        return clear

    @property
    def safe(self) -> NDArray[np.bool_]:
        """(M,) never within the margin of a possible set before the robot is at rest: it
        keeps clear of where every obstacle can be, or comes to rest before (a contact, if
        one follows, finds the robot at rest)."""
        return self.first_possible >= self.rest

    @property
    def clear_of_reachable(self) -> NDArray[np.bool_]:
        """(M,) never within the margin of a reachable disc where it is the possible set, at
        rest or not: nowhere an obstacle can reach before the robot has seen where it went."""
        clear: NDArray[np.bool_] = self.first_reachable == self.steps
        return clear


@dataclass(frozen=True)
class ManoeuvrePolicy:
    """What counts as a safe way out, and where obstacles may be: the parameters the
    ``contingency`` constraint and the ``manoeuvre`` fallback (a selector's ``manoeuvre``
    table) share, and the rule both apply (:meth:`verdict`).

    A manoeuvre is *safe* when it never comes within ``margin_m`` of where an obstacle can
    possibly be before the robot is at rest (and, without ``stand_in_reach``, never within
    it of a guarded reachable disc at all). Where an obstacle can possibly be: its reachable
    disc, where the predictor knows a speed bound, from the time the predictor says it
    holds its course until ``reachable_for_s`` later (``unvouched_for_s`` from now where it
    does not vouch for the course); otherwise, and after that, its expected set: the
    prediction, widened by ``growth`` from that same time on (:class:`ObstacleSets`).
    """

    manoeuvres: tuple[str, ...] = ("brake", *(n for n in MANOEUVRES if n != "brake"))
    """The contingency library to try, in order, names of ``MANOEUVRES`` (each once): ``hold`` (carry on
    with the candidate), ``brake``, ``brake_left``, ``brake_right``, ``accelerate``, ``accelerate_left``,
    ``accelerate_right``, ``turn_left_then_go``, ``turn_right_then_go``. The ``contingency`` constraint tries
    each only on the candidates that every one before it failed, so the one that passes most often
    (``brake``) goes first; the ``manoeuvre`` fallback searches the whole library."""
    turn_s: float = 0.5
    """[s] How long ``turn_left_then_go`` and ``turn_right_then_go`` turn (slowing towards rest at full
    turn rate) before they go straight at full speed; a finite positive number."""
    margin_m: float = 0.0
    """[m] The clearance a manoeuvre must keep: a step within this surface distance of an obstacle's set
    counts as contact. A finite number >= 0."""
    growth: float = 0.0
    """How fast an obstacle's expected set grows beyond its prediction once the predictor no longer
    vouches for its course: ``min(growth * speed * (t - t0), growth_max_m)`` [m] at look-ahead time t, a
    fraction of its predicted speed (``TickContext.look_ahead_margin``). 0 takes the prediction as exact; a
    finite number >= 0."""
    growth_max_m: float = math.inf
    """[m] The most that ``growth`` widens an expected set (inf: no cap beyond the reachable set); a number
    >= 0."""
    reachable_for_s: float = math.inf
    """[s] How long after an obstacle's course change (the end of the time its predictor vouches for its
    course) its reachable disc is where it can possibly be; later, its expected set is. inf (default): the
    whole horizon, strict. Twice the interval at which the obstacles renew their course (Case II: 2 x 0.5
    s) guards each against every course it may take at its next change until the robot has seen it and
    had a period to act. A number > 0."""
    unvouched_for_s: float = math.inf
    """[s] How long from now the reachable disc of an obstacle whose course the predictor does not vouch
    for (``Prediction.holds_course_until_s`` -inf or absent: a crowd that steers as it goes) is where it
    can possibly be, then its expected set. inf (default): the whole horizon, strict. A short time guards
    against a sudden swerve without freezing the robot among people who yield; 0 guards none. A number >= 0."""
    stand_in_reach: bool = True
    """Whether a manoeuvre that comes to rest before an obstacle's reachable disc reaches it is safe (True:
    passive safety, a contact finds the robot at rest), or must keep clear of every guarded reachable disc,
    at rest or not (False: a robot at rest where an obstacle can arrive cannot get out of its way, so
    standing in reach is no way out)."""

    def __post_init__(self) -> None:
        check_manoeuvres(tuple(self.manoeuvres))
        for key in ("margin_m", "growth"):
            value = getattr(self, key)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite number >= 0, found {value!r}")
        if not (self.turn_s > 0 and math.isfinite(self.turn_s)):
            raise ValueError(f"turn_s must be a finite positive number of seconds, found {self.turn_s!r}")
        if not self.reachable_for_s > 0:
            raise ValueError(
                "reachable_for_s must be a positive number of seconds (inf: the whole horizon), "
                f"found {self.reachable_for_s!r}"
            )
        if not self.unvouched_for_s >= 0:
            raise ValueError(
                "unvouched_for_s must be a number of seconds >= 0 (inf: the whole horizon), "
                f"found {self.unvouched_for_s!r}"
            )
        if not self.growth_max_m >= 0:
            raise ValueError(f"growth_max_m must be a number >= 0 (inf: no cap), found {self.growth_max_m!r}")

    def obstacle_sets(self, context: TickContext) -> ObstacleSets:
        """The tick's :class:`ObstacleSets` under this policy."""
        return ObstacleSets.of(context, self.growth, self.growth_max_m, self.reachable_for_s, self.unvouched_for_s)

    def verdict(self, outcome: ManoeuvreOutcomes) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.intp]]:
        """(M,) whether each judged sequence is safe, the step [index] at which its test fails
        (H where it does not) and the obstacle row there (-1 if none)."""
        safe, fails_at = outcome.safe, outcome.first_possible
        if not self.stand_in_reach:
            safe = safe & outcome.clear_of_reachable
            fails_at = np.minimum(fails_at, outcome.first_reachable)
        row = np.where(fails_at == outcome.first_possible, outcome.possible_row, outcome.expected_row)
        return safe, np.where(safe, outcome.steps, fails_at), np.where(safe, -1, row)


def _first(hit: NDArray[np.bool_], distance_rows: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(M,) first True step of ``hit`` (M, H) (H if none) and the row ``distance_rows`` (M, H) there (-1 if none)."""
    m, h = hit.shape
    any_hit = hit.any(axis=1)
    first = np.where(any_hit, np.argmax(hit, axis=1), h)
    row = np.where(any_hit, distance_rows[np.arange(m), np.minimum(first, h - 1)], -1)
    return first, row


def judge(
    sets: ObstacleSets,
    state: RobotState,
    controls: NDArray[np.float64],
    time_axis: NDArray[np.float64],
    margin_m: float,
    room_within_m: float = 0.0,
) -> ManoeuvreOutcomes:
    """Roll out ``controls`` (M, H, 2) from ``state`` (the discrete unicycle of
    :func:`navkit.plugin.rollout.rollout_controls`, as the simulator moves) and judge each
    against ``sets``: see :class:`ManoeuvreOutcomes`. ``margin_m`` [m]: the clearance
    that counts as keeping clear. ``room`` is exact where it is at most
    max(margin_m, room_within_m) [m] (obstacles farther than that are left out; +inf
    where none is left), and distances are exact below that (plus 5 cm)."""
    m, h = controls.shape[:2]
    here = state.position
    positions = rollout_controls(state, controls, time_axis)[..., :2]
    rest = rest_index(controls)
    near = sets.nearby(positions, here, max(margin_m, room_within_m))
    if not len(near):
        none = np.full(m, h, dtype=np.intp)
        return ManoeuvreOutcomes(
            none,
            none.copy(),
            none.copy(),
            rest,
            np.full(m, -1),
            np.full(m, -1),
            np.full(m, np.inf),
            h,
            np.full(m, np.inf),
        )
    expected, possible = near.distances(positions, here, max(margin_m, room_within_m) + 0.05)  # (M, H, N) each
    e_rows, p_rows = np.argmin(expected, axis=2), np.argmin(possible, axis=2)
    e_near = np.take_along_axis(expected, e_rows[..., None], axis=2)[..., 0]
    p_near = np.take_along_axis(possible, p_rows[..., None], axis=2)[..., 0]
    first_e, row_e = _first(e_near <= margin_m, e_rows)
    first_p, row_p = _first(p_near <= margin_m, p_rows)
    first_r = _first(near.guarded_distance(possible).min(axis=2) <= margin_m, p_rows)[0]
    room = e_near.min(axis=1)
    # Rows of the kept obstacles, as rows of every obstacle of the tick.
    rows_of = np.flatnonzero(np.isin(sets.ids, near.ids))
    row_e = np.where(row_e >= 0, rows_of[np.maximum(row_e, 0)], -1)
    row_p = np.where(row_p >= 0, rows_of[np.maximum(row_p, 0)], -1)
    return ManoeuvreOutcomes(first_e, first_p, first_r, rest, row_e, row_p, room, h, p_near.min(axis=1))


def contact_risk(
    sets: ObstacleSets,
    state: RobotState,
    controls: NDArray[np.float64],
    time_axis: NDArray[np.float64],
    margin_m: float,
    headings: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """How many contacts each sequence (M, H, 2) may expect, and how many of them while
    the robot moves, when every obstacle that can come near it takes, after its course
    change, one of ``headings`` evenly spaced headings, each as likely, at its speed bound.

    Each heading is a path on the edge of the obstacle's reachable disc
    (:attr:`ObstacleSets.reach_centres` plus :attr:`~ObstacleSets.reach_radius` along it);
    only its guarded instants count (:attr:`ObstacleSets.guarded`), and before its course
    change every heading is its prediction. Returns (M,) the sum over obstacles of the
    fraction of headings that come within ``margin_m`` [m] of the sequence, and (M,) the
    same for those first met while the sequence's speed exceeds 0.05 m/s."""
    m, h = controls.shape[:2]
    positions = rollout_controls(state, controls, time_axis)[..., :2]
    here = state.position
    near = sets.nearby(positions, here, margin_m)
    guarded = near.guarded.any(axis=0)  # (N,) obstacles with a guarded instant
    if not guarded.any():
        return np.zeros(m), np.zeros(m)
    n = int(guarded.sum())
    angles = 2.0 * math.pi * np.arange(headings) / headings
    unit = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (U, 2)
    radius = near.reach_radius[:, guarded].T  # (N, H)
    paths = near.reach_centres[guarded][:, None] + radius[:, None, :, None] * unit[None, :, None, :]  # (N, U, H, 2)
    distance = swept_surface_distance(
        positions,
        here,
        np.repeat(near.now[guarded], headings, axis=0),
        paths.reshape(n * headings, h, 2),
        np.repeat(near.contact[guarded], headings),
        margin_m + 0.05,
    )  # (M, H, N U)
    hit = (distance <= margin_m) & np.repeat(near.guarded[:, guarded], headings, axis=1)[None]
    met = hit.any(axis=1)  # (M, N U)
    first = np.argmax(hit, axis=1)
    moving = np.abs(controls[np.arange(m)[:, None], first, 0]) > 0.05
    risk = met.reshape(m, n, headings).mean(axis=2).sum(axis=1)
    while_moving = (met & moving).reshape(m, n, headings).mean(axis=2).sum(axis=1)
    return risk, while_moving
