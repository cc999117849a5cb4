"""The typed interfaces of every kind of plugin component.

A component is a class with a ``name`` (unique within its kind) whose constructor
parameters are its configuration: write it as a dataclass and every field becomes a key
of its table in a composition file, type-checked on load. Components are registered by
plugins through the registration hooks in :mod:`navkit.plugin.hookspecs`.

Hot-path methods take the whole batch (every candidate, every rollout step, every
obstacle) and return arrays; they must not loop over candidates in Python.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.window import DynamicWindow

#: Upper bound on the candidates of one tick (each costs H x N distances per tick).
MAX_CANDIDATES = 20_000

#: [bytes] What one planning tick allocates per candidate and rollout step, at its peak
#: (tracemalloc, the shipped presets without a contingency constraint, 1 to 48 obstacles, H
#: from 20 to 2000): 72-78 for ``enhanced``, 89-97 for ``enhanced_mppi``, 112-113 for
#: ``conventional_mppi`` among obstacles 1-6 m ahead; in Case II's crossing, up to 128 for
#: ``enhanced_mppi`` (4000 x 80); rounded up with a margin. Controls (K, H, 2), trajectories
#: (K, H, 3), the sampler's noise and the terms' (K, H) arrays make it; the obstacles add
#: little, the kernels working through them in blocks. docs/memory.md has the measurement.
BYTES_PER_CANDIDATE_STEP = 160

#: [bytes] The most one planning tick may be estimated to allocate (K x H x
#: :data:`BYTES_PER_CANDIDATE_STEP`): 256 MiB, about 1.7 million candidate-steps, 84
#: times the shipped MPPI presets' 1000 x 20 and room for a 20,000-candidate grid over 83
#: steps; a composition above it is refused when its planner is built, before any tick.
MAX_TICK_BYTES = 256 * 1024**2


def check_candidate_steps(candidates: int, what: str, time_axis: NDArray[np.float64]) -> None:
    """Raise ``ValueError`` if ``candidates`` (K, at most, per tick; ``what`` names the keys
    that make it, as ``"samples = 1000"``) over ``time_axis`` (H,) [s after now] would take
    a planning tick above :data:`MAX_TICK_BYTES`: K x H x :data:`BYTES_PER_CANDIDATE_STEP`.
    For a trajectory generator's :meth:`TrajectoryGenerator.check`, before any tick."""
    h = int(np.asarray(time_axis).shape[0])
    estimate = candidates * h * BYTES_PER_CANDIDATE_STEP
    if estimate > MAX_TICK_BYTES:
        step = float(time_axis[0])
        raise ValueError(
            f"{what} candidates x {h} steps (horizon_s = {h * step:g} s / step_s = {step:g} s) = {candidates * h:,} "
            f"candidate-steps would take about {_size(estimate)} per planning tick "
            f"({BYTES_PER_CANDIDATE_STEP} bytes each); "
            f"the limit is {_size(MAX_TICK_BYTES)} ({MAX_TICK_BYTES // BYTES_PER_CANDIDATE_STEP:,} candidate-steps): "
            "fewer candidates, a shorter horizon_s or a longer step_s"
        )


def _size(n_bytes: float) -> str:
    """``"1.1 GiB"`` or ``"256 MiB"``."""
    return f"{n_bytes / 1024**3:.1f} GiB" if n_bytes >= 1024**3 else f"{n_bytes / 1024**2:.0f} MiB"


if TYPE_CHECKING:
    from collections.abc import Sequence

    from navkit.plugin.context import TickContext
    from navkit.plugin.explanation import CandidateEvaluation, Selection
    from navkit.plugin.fused import FusedEvaluation


class Component(ABC):
    """Base of all components. Subclasses set ``name``; the base of each kind sets ``kind``."""

    name: ClassVar[str]
    kind: ClassVar[str]

    #: How much of this component's output the local planner checks every tick (the rules
    #: of :mod:`navkit.plugin.contracts`). ``"full"`` (the default): every rule.
    #: ``"light"``: only the output's types, shapes, dtypes and finiteness (and a
    #: generator's first commands against its window, which the tick relies on); the rules
    #: about values (a generator's limits, step lengths, turns and acceleration bounds; a
    #: selector's fallback, braking and chosen candidate against the admissible set) are
    #: left to the conformance suite. (A predictor's track ids, which the tick pairs
    #: predictions and tracks by, are checked in full whatever it declares.) A class declares ``"light"``
    #: to say that it passes ``navkit check-plugin`` (:mod:`navkit.testing.conformance`) in
    #: its own tests, as every navkit built-in does in ``tests/test_conformance.py``. The
    #: declaration counts only on the class that makes it (a subclass is checked fully
    #: until it declares it too). ``NAVKIT_CHECKS=full`` (or ``--checks full``) checks
    #: every component fully whatever it declares (:func:`navkit.plugin.contracts.checks_mode`).
    #: Whatever is declared, the command a tick returns is finite and within its dynamic
    #: window.
    per_tick_checks: ClassVar[str] = "full"

    def input_files(self, folder: str) -> tuple[Path, ...]:
        """The data files this component reads (a recording, a map), relative paths taken
        under ``folder`` (the folder of the scenario or composition file that names the
        component). A run's identity holds the sha256 of each file's bytes
        (:mod:`navkit.experiments.provenance`), so that a resume after one changed is refused; a
        component that reads files returns them here. The default: none."""
        return ()

    def check_input_files(self, folder: str) -> None:  # noqa: B027  (a concrete default: nothing to check)
        """Read and check the files of :meth:`input_files` as a run would, raising
        :class:`navkit.errors.ConfigError` for one a run would refuse (a recording with a NaN
        cell, a start past its end), so that ``compare`` and ``sweep`` refuse it before they
        write ``run.json`` rather than in their first trial. Called once per run, after each
        file was found to be a regular file. The default: nothing to check."""


# --- prediction -----------------------------------------------------------------------


class Predictor(Component):
    """Tracks observed obstacles and predicts their positions along the rollout's time axis.

    A predictor is stateful across the ticks of one episode (it may remember earlier
    observations); ``reset`` forgets everything before a new episode. Its tracks are the
    obstacles the planner avoids: those of the latest observation, in its order, followed
    by any track it coasts (recently seen, missing now: a missed detection).

    A predictor with ``needs_truth = True`` (an oracle, for upper bounds) is handed the
    trial's true obstacle motion through :meth:`use_truth` before each episode.
    """

    kind = "predictor"
    needs_truth: ClassVar[bool] = False

    def reset(self) -> None:
        """Forget every track. Called before each episode. The default does nothing."""

    def use_truth(self, motion: Any) -> None:
        """Receive the trial's :class:`navkit.sim.motion.ObstacleMotion` (only called when
        ``needs_truth`` is set)."""
        raise NotImplementedError(f"predictor {self.name!r} does not read the true motion")

    @abstractmethod
    def observe(self, observations: ObstacleObservations) -> None:
        """Take this tick's observations. Tracks appear and disappear by id."""

    @abstractmethod
    def tracked(self, now_s: float) -> ObstacleObservations:
        """The predictor's tracks at ``now_s``: ids (the latest observation's, in its order,
        then coasted ones), its estimate of their positions at ``now_s`` [m], and radii."""

    @abstractmethod
    def predict(self, times_s: NDArray[np.float64]) -> Prediction:
        """Predicted positions of the tracks, in the order of :meth:`tracked`.

        times_s: (H,) absolute instants [s], at or after the latest observation's time.
        Returns a :class:`~navkit.plugin.obstacles.Prediction`: positions (N, H, 2) [m], optional
        covariance (N, H, 2, 2) [m^2].
        """


# --- candidates --------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class TrajectoryRequest:
    """What a trajectory generator is given each tick.

    now_s: the tick's instant [s]. state: the robot's state now. limits: its limits.
    control_period_s: time between ticks [s]; the first command must be reachable within it.
    time_axis: (H,) the composition's rollout instants [s after now].
    previous_controls: (H, 2) the control sequence [v m/s, omega rad/s] the selector chose
        at the previous tick, on that tick's time axis (its solution: the chosen
        candidate's sequence, or a selector's own, such as MPPI's weighted average); None
        at the first tick of an episode.
    previous_time_s: the instant [s] of that previous tick; None with it.
    """

    now_s: float
    state: RobotState
    limits: RobotLimits
    control_period_s: float
    time_axis: NDArray[np.float64]
    previous_controls: NDArray[np.float64] | None = None
    previous_time_s: float | None = None

    def shifted_previous(self) -> NDArray[np.float64] | None:
        """(H, 2) the previous solution moved forward to now, or None if there is none.

        When the time elapsed since it was made is a whole number of rollout steps (one
        step when the control period equals the step, as in most presets; two for
        ``enhanced_mppi_nav2``'s 0.05 s steps at a 0.1 s control period), its rows are
        shifted by that many and the last row repeated to fill the horizon. Otherwise each
        row is taken as the command at the middle of its step and the new steps' middles
        are interpolated linearly between them (the last row held beyond the end)."""
        if self.previous_controls is None or self.previous_time_s is None:
            return None
        previous = np.asarray(self.previous_controls, dtype=float)
        axis = np.asarray(self.time_axis, dtype=float)
        h = axis.shape[0]
        elapsed = self.now_s - self.previous_time_s
        steps = elapsed / float(axis[0])
        whole = round(steps)
        if abs(steps - whole) <= 1e-9 * max(1.0, abs(steps)):
            shift = min(h, max(0, whole))
            return np.concatenate([previous[shift:], np.repeat(previous[-1:], shift, axis=0)])
        middle = axis - 0.5 * np.diff(np.concatenate([[0.0], axis]))  # (H,) [s after a tick]
        wanted = elapsed + middle
        return np.column_stack([np.interp(wanted, middle, previous[:, c]) for c in range(2)])


@dataclass(frozen=True, eq=False)
class TrajectoryBatch:
    """A trajectory generator's candidates for one tick, on the request's time axis.

    commands: (K, 2) each candidate's first command, v [m/s], omega [rad/s]; equal to
        ``controls[:, 0]``; all inside ``window``.
    controls: (K, H, 2) each candidate's control sequence (row h held during step h).
    trajectories: (K, H, 3) the poses x [m], y [m], theta [rad] it reaches at each instant.
    window: the dynamic window the first commands were drawn from, within the one the
        robot can reach (the local planner's context, decision and braking fallback use
        the reachable window itself, so a generator that samples less cannot narrow how
        the robot brakes).
    All arrays are float64.
    """

    commands: NDArray[np.float64]
    controls: NDArray[np.float64]
    trajectories: NDArray[np.float64]
    window: DynamicWindow


class TrajectoryGenerator(Component):
    """Supplies the tick's candidates: first commands, control sequences and the
    trajectories they produce (Nav2 DWB's TrajectoryGenerator).

    Every command lies within the robot's limits; the first within ``window``; when
    :attr:`acceleration_bounded` is True (the default), the window is the velocity box
    reachable within one control period and each later step changes the command by no
    more than the acceleration limits allow over that step. The local planner checks all
    of this every tick and names the generator when something is off, unless the
    generator declares :attr:`Component.per_tick_checks` ``"light"`` (then the
    conformance suite's ``check_trajectory_generator_stays_within_limits`` and
    ``..._moves_as_commanded`` check it, in the generator's own tests).

    A generator may keep state across the ticks of an episode (a random stream): ``reset``
    starts a new episode.
    """

    kind = "trajectory_generator"

    @property
    def acceleration_bounded(self) -> bool:
        """Whether the commands respect the acceleration limits (False: an ideal actuator
        that reaches any command within the limits at once)."""
        return True

    def reset(self, seed: int | None = None) -> None:
        """Start an episode. ``seed`` (the trial's seed, when the caller has one) may be mixed
        into the generator's own random stream. The default does nothing."""

    def check(self, limits: RobotLimits, control_period_s: float, time_axis: NDArray[np.float64]) -> None:
        """Raise ``ValueError`` if the generator cannot work with these limits, control period
        and time axis (too many candidates, say). Called once when a planner is built. The
        default accepts everything."""

    @abstractmethod
    def generate(self, request: TrajectoryRequest) -> TrajectoryBatch:
        """The candidates of one tick."""


# --- admissibility --------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ConstraintResult:
    """A constraint's verdict on every candidate.

    admissible: (K,) bool, True where the candidate may be chosen.
    violation_time_s: (K,) first rollout instant [s after now] at which a rejected
        candidate violates the constraint (finite: the local planner refuses a rejection
        without one, which the escape fallback could not rank); NaN where admissible.
    obstacle_id: (K,) id of the obstacle involved; -1 where admissible or not about an obstacle.
    """

    admissible: NDArray[np.bool_]
    violation_time_s: NDArray[np.float64]
    obstacle_id: NDArray[np.int64]


class Constraint(Component):
    """Rejects candidates outright (hard constraint). A constraint has no weight: it
    cannot be switched off by a zero weight, only by leaving it out of the composition.

    ``rejection`` is the sentence for a rejected candidate, formatted with
    ``obstacle_id`` and ``time_s``.

    ``static`` says the constraint is about fixed surroundings (walls, boxes) rather than
    obstacles that move: when nothing is admissible, the ``escape`` fallback never picks
    a candidate that a static constraint rejects (a wall does not get out of the way), and
    brakes if every candidate is so rejected.
    """

    kind = "constraint"
    rejection: ClassVar[str] = "rejected at t+{time_s:.2f} s"
    static: ClassVar[bool] = False

    @abstractmethod
    def evaluate(self, context: TickContext) -> ConstraintResult:
        """Judge every candidate of ``context``; arrays of shape (K,)."""


# --- scoring --------------------------------------------------------------------------


class CostTerm(Component):
    """One term of the objective: a cost per candidate, lower is better.

    The composition gives each term a ``weight``; the selector normalises and weights.
    ``unit`` names the unit of the raw cost, for explanations and plots.

    ``span_floor`` (in the raw cost's unit) is the least spread over the admissible
    candidates that min-max normalisation stretches to the full [0, 1]; a smaller spread
    is divided by the floor instead, so that differences too small to matter (1e-9 between
    two exponential clearance costs with every obstacle far away) are not amplified to the
    term's full weight. 0 is plain min-max. A composition may override it per term.
    """

    kind = "cost_term"
    unit: ClassVar[str] = "1"
    span_floor: ClassVar[float] = 0.0

    @abstractmethod
    def cost(self, context: TickContext) -> NDArray[np.float64]:
        """(K,) raw cost of each candidate; finite wherever the candidate is admissible."""


# --- selection ------------------------------------------------------------------------


class Selector(Component):
    """The selection stage: turns weighted cost terms and admissibility into one command.

    A selector is one stage of a local planner (:class:`navkit.local_planner.LocalPlanner`),
    not a planner itself; the composition's ``[selector]`` table names it."""

    kind = "selector"

    @abstractmethod
    def select(self, context: TickContext, evaluation: CandidateEvaluation) -> Selection:
        """Choose one candidate; when none is admissible, apply a fallback
        (:func:`navkit.plugin.fallback.fallback_selection`) and say so in the selection."""

    def fuse(self, constraints: Sequence[Constraint], cost_terms: Sequence[CostTerm]) -> FusedEvaluation | None:
        """An evaluation of these components (the composition's, in order) that gives their
        own bits faster, or None (the default): asked once, when the local planner is
        built with declared checks. The built-in ``dwa`` fuses a composition of built-ins
        (:mod:`navkit.plugin.fused`); the local planner then calls it each tick instead of
        each constraint and cost term, and calls them where it returns None. A selector
        that fuses answers for the bits: ``NAVKIT_CHECKS=full`` never fuses, so the two
        paths can be compared."""
        return None


# --- the world around the planner ------------------------------------------------------


class Sensor(Component):
    """Turns true obstacle states into what the tracker reports (noise, misses, delay).

    Sensors chain: each one's output is the next one's input.
    """

    kind = "sensor"

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode; ``rng`` is the sensor's own seeded random stream."""

    @abstractmethod
    def sense(self, observations: ObstacleObservations) -> ObstacleObservations:
        """The observations this sensor reports, given its input for this tick."""


#: [m/s] The fastest an obstacle of a built-in motion model may be set to move: 10 m/s. People
#: run slower but for a sprinter's top seconds (about 12 m/s), and the social force model's
#: sub-steps let pedestrians through the walls above it (measured in ``crowd_sfm_12``'s
#: 12 m room over 20 s: at 10 m/s none left it, at 15 m/s one went 2.4 m out, at 1e6 m/s 4.5 km).
MAX_OBSTACLE_SPEED_M_S = 10.0


def check_obstacle_speed(key: str, speed_m_s: float) -> None:
    """Raise ``ValueError`` naming ``key`` if ``speed_m_s`` [m/s] is above
    :data:`MAX_OBSTACLE_SPEED_M_S` (for a motion model's ``__post_init__``; the model checks
    its own lower bound and finiteness)."""
    if speed_m_s > MAX_OBSTACLE_SPEED_M_S:
        raise ValueError(
            f"{key} must be at most {MAX_OBSTACLE_SPEED_M_S:g} m/s "
            "(navkit.plugin.components.MAX_OBSTACLE_SPEED_M_S, faster than "
            f"people run), found {speed_m_s!r}"
        )


class MotionModel(Component):
    """Generates the motion of a group of obstacles for one trial.

    Trajectories are generated once per trial from its seed and then replayed to every
    planner compared on that trial. A model whose obstacles come with their own starts
    (a recording) sets ``supplies_starts = True``; it then receives ``start_positions=None``
    and decides the group's size itself.
    """

    kind = "motion_model"
    supplies_starts: ClassVar[bool] = False
    #: A reactive model (:class:`ReactiveMotionModel`) is stepped every tick inside the
    #: episode instead of generating its trajectories beforehand.
    reactive: ClassVar[bool] = False

    @abstractmethod
    def generate(
        self, start_positions: NDArray[np.float64], times_s: NDArray[np.float64], rng: np.random.Generator, **world: Any
    ) -> NDArray[np.float64]:
        """Positions (M, T, 2) [m] of the group's M obstacles at each instant of ``times_s``
        (T,), starting from ``start_positions`` (M, 2) at ``times_s[0]``; NaN where an
        obstacle is absent (not yet arrived, or gone).

        ``world`` holds ``arena`` (a shapely Polygon the obstacles should stay in),
        ``radii`` (M,) [m], ``scenario_dir`` (the scenario file's folder, for data
        files named relative to it) and ``robot_start`` ((x, y) [m], the robot's start).
        """


@dataclass(frozen=True)
class CrowdView:
    """What a reactive crowd sees at one tick, to move on to the next.

    now_s: the tick's instant [s]; period_s: the control period [s], the step to take.
    positions, velocities: (M, 2) this group's positions [m] now and velocities [m/s] over
    the last period (zero at the start); NaN rows are absent obstacles.
    robot: the robot's state now, or None when the crowd runs without a robot (open loop:
    :meth:`ReactiveMotionModel.generate`); robot_radius_m [m].
    others_positions, others_velocities: (N, 2) every obstacle of the other groups now
    [m], [m/s], NaN rows absent; others_radii: (N,) [m].
    static_geometry: the scenario's static geometry (a shapely geometry) or None; arena:
    the arena (a shapely Polygon).
    """

    now_s: float
    period_s: float
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    robot: RobotState | None
    robot_radius_m: float
    others_positions: NDArray[np.float64]
    others_velocities: NDArray[np.float64]
    others_radii: NDArray[np.float64]
    static_geometry: Any
    arena: Any


class Crowd(ABC):
    """The running state of one reactive group in one episode (:meth:`ReactiveMotionModel.start`)."""

    @abstractmethod
    def step(self, view: CrowdView) -> NDArray[np.float64]:
        """The group's positions (M, 2) [m] one period after ``view.now_s``; NaN for an
        obstacle absent then. Called once per tick, in time order."""


class ReactiveMotionModel(MotionModel):
    """A motion model stepped every tick inside the episode: its obstacles react to the
    robot, to the other groups and to the static geometry.

    :meth:`start` builds the group's :class:`Crowd` for one episode from the trial's start
    positions and random stream; every planner of a paired trial gets the same starts and
    the same stream, so the same crowd until the robots differ. :meth:`generate` runs the
    crowd without a robot (open loop), for work that needs the whole motion beforehand
    (``navkit predict-eval``, the conformance checks).

    A reactive model that sets ``supplies_starts = True`` draws its group's starts itself:
    the simulator calls its ``draw_starts(rng, *, radius_m, robot_start, robot_goal,
    robot_radius_m)`` -> (M, 2) [m] with the group's spawn stream, and passes the result to
    :meth:`start` (``crowdnav_circle_crossing`` does).
    """

    reactive: ClassVar[bool] = True

    @abstractmethod
    def start(
        self,
        start_positions: NDArray[np.float64],
        rng: np.random.Generator,
        *,
        radii: NDArray[np.float64],
        period_s: float,
        arena: Any,
        static_geometry: Any = None,
        scenario_dir: str = ".",
    ) -> Crowd:
        """The group's crowd at t = 0: start_positions (M, 2) [m], radii (M,) [m], rng its
        random stream for the episode (new goals and the like)."""

    def generate(
        self, start_positions: NDArray[np.float64], times_s: NDArray[np.float64], rng: np.random.Generator, **world: Any
    ) -> NDArray[np.float64]:
        """Positions (M, T, 2) [m] of the crowd run without a robot and without other
        groups, one step per interval of ``times_s``."""
        times = np.asarray(times_s, dtype=float)
        starts = np.asarray(start_positions, dtype=float).reshape(-1, 2)
        period = float(times[1] - times[0]) if len(times) > 1 else 0.1
        radii = np.asarray(world.get("radii", np.full(len(starts), 0.15)), dtype=float)
        crowd = self.start(
            starts,
            rng,
            radii=radii,
            period_s=period,
            arena=world.get("arena"),
            static_geometry=world.get("static_geometry"),
            scenario_dir=world.get("scenario_dir", "."),
        )
        out = np.full((len(starts), len(times), 2), np.nan)
        out[:, 0] = starts
        velocities = np.zeros_like(starts)
        empty = np.zeros((0, 2))
        for k in range(1, len(times)):  # a crowd steps in time order; each step needs the last
            view = CrowdView(
                float(times[k - 1]),
                period,
                out[:, k - 1],
                velocities,
                None,
                0.0,
                empty,
                empty,
                np.zeros(0),
                world.get("static_geometry"),
                world.get("arena"),
            )
            out[:, k] = crowd.step(view)
            velocities = (out[:, k] - out[:, k - 1]) / period
        return out


KINDS: dict[str, type[Component]] = {
    "trajectory_generator": TrajectoryGenerator,
    "predictor": Predictor,
    "constraint": Constraint,
    "cost_term": CostTerm,
    "selector": Selector,
    "sensor": Sensor,
    "motion_model": MotionModel,
}

#: The selection stage's old spelling: the class ``Planner``, the kind ``"planner"``, the
#: ``[planner]`` table and the hook ``register_planners``. Each is still read as the
#: selector's; "planner" alone now means a local planner (a composition, built).
Planner = Selector
#: Old kind names -> the kind each now is.
KIND_ALIASES: dict[str, str] = {"planner": "selector"}
