"""Built-in trajectory generators: where a tick's candidates come from.

``dwa_grid`` (the default): an evenly spaced grid over the dynamic window, every
candidate holding one (v, omega) over the horizon, Hahn 2025's Eq. 14 rollout.
``dwa_resolution``: the window sampled at a fixed step in m/s and rad/s, as the common
Python DWA does. ``mppi_sampler``: control sequences sampled around the previous
solution, for the ``mppi`` selector (Williams et al. 2017; Nav2's MPPI controller).

Each takes an ``integration``: ``"move_then_turn"`` (Eq. 14: move along the heading at
the start of a step, then turn) or ``"turn_then_move"`` (turn first). Reversing
(``v_min < 0``) and turning in place come from the robot's limits: whatever the window
holds is sampled.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import (
    MAX_CANDIDATES,
    DynamicWindow,
    Integration,
    RobotLimits,
    TrajectoryBatch,
    TrajectoryGenerator,
    TrajectoryRequest,
    acceleration_bounds,
    check_candidate_steps,
    compiled_mppi,
    hookimpl,
    rollout,
    rollout_controls,
)

Bounds = Literal["acceleration", "limits"]


def dynamic_window(request: TrajectoryRequest, bounds: Bounds) -> DynamicWindow:
    """The window of ``request``: reachable within one control period under the acceleration
    limits (``"acceleration"``, Fox et al. 1997), or the whole box of the robot's limits
    (``"limits"``, an ideal actuator: Hahn 2025's Eq. 4 as printed)."""
    if bounds == "limits":
        return DynamicWindow.whole_box(request.limits)
    return DynamicWindow.reachable(request.state, request.limits, request.control_period_s)


def constant_batch(
    request: TrajectoryRequest, commands: NDArray[np.float64], window: DynamicWindow, integration: Integration
) -> TrajectoryBatch:
    """Candidates that hold each of ``commands`` (K, 2) over the whole horizon."""
    commands.setflags(write=False)
    h = request.time_axis.shape[0]
    controls = np.broadcast_to(commands[:, None, :], (commands.shape[0], h, 2))
    trajectories = rollout(request.state, commands, request.time_axis, integration)
    return TrajectoryBatch(commands, controls, trajectories, window)


def _check_bounds(bounds: str) -> None:
    if bounds not in ("acceleration", "limits"):
        raise ValueError(f"bounds must be 'acceleration' or 'limits', found {bounds!r}")


@dataclass(frozen=True)
class _HeldCommandWindow(TrajectoryGenerator):
    """The fields and rules of the generators that sample the dynamic window, each candidate
    one (v, omega) held over the horizon (``dwa_grid``, ``dwa_resolution``)."""

    bounds: Bounds = "acceleration"
    """Which window is sampled: ``"acceleration"`` samples what the acceleration limits reach within one
    control period from the current velocity (Fox et al. 1997); ``"limits"`` samples the robot's whole
    speed and turn-rate box [v_min, v_max] x [-omega_max, omega_max], Hahn 2025's Eq. 4 as printed, as for
    an ideal actuator (the command may jump anywhere in the box from one tick to the next)."""
    integration: Integration = "move_then_turn"
    """How each rollout step is integrated: ``"move_then_turn"`` moves along the heading at the start of
    the step, then turns (Hahn 2025's Eq. 14); ``"turn_then_move"`` turns first, then moves along the new
    heading."""

    def __post_init__(self) -> None:
        _check_bounds(self.bounds)

    @property
    def acceleration_bounded(self) -> bool:
        return self.bounds == "acceleration"


@dataclass(frozen=True)
class DWAGrid(_HeldCommandWindow):
    """An evenly spaced grid over the dynamic window, each candidate one (v, omega) held
    over the horizon.

    The current velocity and omega = 0 are added to the grid where the window holds them,
    so that keeping the present command and driving straight are always candidates
    (:meth:`navkit.plugin.window.DynamicWindow.sample`); K is at most (linear_samples + 1) x
    (angular_samples + 2).
    """

    name = "dwa_grid"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    linear_samples: int = 11
    """Evenly spaced values of the speed v across the window, both edges included; a single sample is the
    window's middle. At least 1."""
    angular_samples: int = 21
    """Evenly spaced values of the turn rate omega across the window, both edges included; a single sample
    is the window's middle. At least 1."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.linear_samples < 1 or self.angular_samples < 1:
            raise ValueError(
                f"samples per axis must be at least 1, found {self.linear_samples} and {self.angular_samples}"
            )
        worst = self.most_candidates
        if worst > MAX_CANDIDATES:
            raise ValueError(
                f"{self.linear_samples} x {self.angular_samples} samples give up to ({self.linear_samples} + 1) x "
                f"({self.angular_samples} + 2) = {worst} candidates with the current velocity and omega = 0 added; "
                f"at most {MAX_CANDIDATES} are allowed"
            )

    @property
    def most_candidates(self) -> int:
        """The most candidates a tick's grid holds: (linear_samples + 1) x (angular_samples + 2),
        the current v, the current omega and omega = 0 added to the samples."""
        return (self.linear_samples + 1) * (self.angular_samples + 2)

    def check(self, limits: RobotLimits, control_period_s: float, time_axis: NDArray[np.float64]) -> None:
        """The grid's most candidates over the time axis must stay within
        :data:`navkit.plugin.components.MAX_TICK_BYTES` (:func:`navkit.plugin.components.check_candidate_steps`)."""
        worst = self.most_candidates
        check_candidate_steps(
            worst,
            f"linear_samples = {self.linear_samples} and angular_samples = {self.angular_samples} give up to {worst}",
            time_axis,
        )

    def generate(self, request: TrajectoryRequest) -> TrajectoryBatch:
        window = dynamic_window(request, self.bounds)
        commands = window.sample(self.linear_samples, self.angular_samples, (request.state.v, request.state.omega))
        return constant_batch(request, commands, window, self.integration)


def resolution_axis(low: float, high: float, step: float, endpoint: bool) -> NDArray[np.float64]:
    """``low, low + step, low + 2 step, ...`` up to ``high`` [the axis' unit].

    endpoint: False gives exactly ``numpy.arange(low, high, step)``, bit for bit, as the
    common Python DWA samples its window: its values are below ``high`` mathematically,
    and where rounding makes the last one land on ``high`` (``arange(0.1, 0.4, 0.1)``
    ends at 0.4000000000000001) it is kept, as arange keeps it. The one difference: a
    window of one point (``low == high``), where arange gives nothing, keeps that point,
    so that a tick always has a candidate. True: the values ``low + k step`` below
    ``high``, then ``high`` itself; values within a billionth of a step of ``high`` count
    as ``high``.
    """
    if not endpoint:
        values = np.arange(low, high, step, dtype=float)
        return values if values.size else np.array([low])
    tolerance = 1e-9 * step
    n = int(math.floor((high - low) / step + 1e-9))
    values = low + step * np.arange(n + 1, dtype=float)
    if high - values[-1] <= tolerance:
        values[-1] = high
    if high - values[-1] > tolerance:
        values = np.append(values, high)
    return values


@dataclass(frozen=True)
class DWAResolution(_HeldCommandWindow):
    """The dynamic window sampled at a fixed step per axis, each candidate one (v, omega)
    held over the horizon, as the common Python DWA samples it
    (``numpy.arange(v_low, v_high, resolution)``).

    Each axis starts at the window's lower edge, which is always a sample. Nothing is
    added to the grid: with ``endpoint = False`` omega = 0 is a candidate only when the
    grid falls on it.
    """

    name = "dwa_resolution"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    linear_resolution: float = 0.05
    """[m/s] The step between sampled speeds, from the window's lower edge; a finite positive number."""
    angular_resolution: float = 0.05
    """[rad/s] The step between sampled turn rates, from the window's lower edge; a finite positive number."""
    endpoint: bool = True
    """Whether the window's upper edge is a sample too (True; values within a billionth of a step of it
    count as it), or the samples are exactly ``numpy.arange(low, high, resolution)`` (False: the reference
    DWA's sampling, which never commands the window's top speed but where rounding lands on it; a window
    of one point keeps that point)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("linear_resolution", "angular_resolution"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite positive number, found {value!r}")

    def check(self, limits: RobotLimits, control_period_s: float, time_axis: NDArray[np.float64]) -> None:
        """The largest window these limits allow must stay within :data:`MAX_CANDIDATES`, and
        its candidates over the time axis within :data:`navkit.plugin.components.MAX_TICK_BYTES`."""
        v_span, w_span = limits.v_max - limits.v_min, 2 * limits.omega_max
        if self.bounds == "acceleration":
            v_span = min(v_span, 2 * limits.linear_acceleration * control_period_s)
            w_span = min(w_span, 2 * limits.angular_acceleration * control_period_s)
        worst = (math.floor(v_span / self.linear_resolution + 1e-9) + 2) * (
            math.floor(w_span / self.angular_resolution + 1e-9) + 2
        )
        if worst > MAX_CANDIDATES:
            raise ValueError(
                f"linear_resolution {self.linear_resolution} m/s and angular_resolution "
                f"{self.angular_resolution} rad/s give up to {worst} candidates over a window of "
                f"{v_span:.4g} m/s x {w_span:.4g} rad/s; at most {MAX_CANDIDATES} are allowed"
            )
        check_candidate_steps(
            worst,
            f"linear_resolution = {self.linear_resolution} m/s and "
            f"angular_resolution = {self.angular_resolution} rad/s "
            f"give up to {worst}",
            time_axis,
        )

    def generate(self, request: TrajectoryRequest) -> TrajectoryBatch:
        window = dynamic_window(request, self.bounds)
        v = resolution_axis(window.v_low, window.v_high, self.linear_resolution, self.endpoint)
        w = resolution_axis(window.omega_low, window.omega_high, self.angular_resolution, self.endpoint)
        vv, ww = np.meshgrid(v, w, indexing="ij")
        return constant_batch(request, np.column_stack([vv.ravel(), ww.ravel()]), window, self.integration)


def feasible_controls(
    wanted: NDArray[np.float64], request: TrajectoryRequest, window: DynamicWindow
) -> NDArray[np.float64]:
    """Control sequences (K, H, 2) [v m/s, omega rad/s] as near ``wanted`` (K, H, 2) as the
    robot allows, vectorised over candidates and steps.

    Each step's change is clipped to the acceleration limits (over one control period for
    the first command, from the current velocity; over the rollout step after that), the
    changes are summed, and the result is clipped to the speed and turn-rate limits.
    Clipping values never enlarges a change between two of them, so the sequences keep
    within both bounds; the first command is finally clipped into ``window`` (which it
    already lies in, unless the robot started outside its limits).
    """
    limits, state = request.limits, request.state
    bound = acceleration_bounds(request.limits, request.time_axis, request.control_period_s)
    current = np.array([state.v, state.omega])
    controls = np.empty_like(wanted, dtype=float)  # each step's change, then their sum: the sequences
    np.subtract(wanted[:, :1], current, out=controls[:, :1])
    np.subtract(wanted[:, 1:], wanted[:, :-1], out=controls[:, 1:])
    np.clip(controls, -bound, bound, out=controls)
    np.cumsum(controls, axis=1, out=controls)
    controls += current
    np.clip(controls[..., 0], limits.v_min, limits.v_max, out=controls[..., 0])
    np.clip(controls[..., 1], -limits.omega_max, limits.omega_max, out=controls[..., 1])
    np.clip(controls[:, 0, 0], window.v_low, window.v_high, out=controls[:, 0, 0])
    np.clip(controls[:, 0, 1], window.omega_low, window.omega_high, out=controls[:, 0, 1])
    return controls


@dataclass(frozen=True)
class MPPISampler(TrajectoryGenerator):
    """Control sequences sampled around the previous solution, for model-predictive path
    integral control (Williams et al. 2017; Nav2's MPPI controller).

    Each tick: the planner's previous solution shifted forward by the time elapsed (the
    current velocity held, at an episode's first tick), plus Gaussian noise on (v, omega)
    at every step, made feasible (:func:`feasible_controls`: acceleration limits at every
    step, then the speed and turn-rate limits) and rolled out. The window is always the
    one the acceleration limits reach. Under the compiled kernel the last two are one
    compiled loop (:mod:`navkit.kernels.mppi`, through :func:`navkit.plugin.compiled_mppi`)
    that gives the same bits.
    """

    name = "mppi_sampler"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    samples: int = 1000
    """K, the number of control sequences sampled per tick; from 1 to navkit's candidate limit,
    ``MAX_CANDIDATES`` (20000), and samples x H steps at most ``MAX_TICK_BYTES`` / ``BYTES_PER_CANDIDATE_STEP``
    (1,677,721: about 256 MiB a tick). 1 with ``keep_previous`` is refused: that one sample never moves the robot."""
    sigma_v: float = 0.2
    """[m/s] The standard deviation of the Gaussian noise added to the speed v at every step; > 0 wherever the
    robot may stand (v_min <= 0): without it no sample ever leaves the speed the robot starts every episode at, 0."""
    sigma_omega: float = 0.3
    """[rad/s] The standard deviation of the Gaussian noise added to the turn rate omega at every step; 0
    adds none."""
    keep_previous: bool = True
    """Whether the first sample is the shifted previous solution itself, without noise, so that a good
    plan is never lost to noise alone."""
    seed: int = 0
    """The random stream's seed, a whole number >= 0; :meth:`reset` restarts the stream, mixed with the
    trial's seed when one is given, so the same seeds give the same samples."""
    integration: Integration = "move_then_turn"
    """How each rollout step is integrated: ``"move_then_turn"`` moves along the heading at the start of
    the step, then turns (Hahn 2025's Eq. 14); ``"turn_then_move"`` turns first, then moves along the new
    heading."""
    _rng: np.random.Generator = field(init=False, repr=False, compare=False)
    _unit_noise: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not 1 <= self.samples <= MAX_CANDIDATES:
            raise ValueError(f"samples must lie in [1, {MAX_CANDIDATES}], found {self.samples!r}")
        for key in ("sigma_v", "sigma_omega"):
            value = getattr(self, key)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite number >= 0, found {value!r}")
        if self.seed < 0:
            raise ValueError(f"seed must be a whole number >= 0, found {self.seed!r}")
        object.__setattr__(self, "_unit_noise", np.empty((0, 0, 2)))  # scratch for the draws (_draws)
        self.reset()

    def check(self, limits: RobotLimits, control_period_s: float, time_axis: NDArray[np.float64]) -> None:
        """Refuse a sampler that can never move the robot, and one whose samples over the time
        axis exceed :data:`navkit.plugin.components.MAX_TICK_BYTES`.

        Every episode starts at rest, and a sample's speed changes only by its noise on v:
        with ``sigma_v = 0``, or with one sample that is the noiseless previous solution
        (``samples = 1``, ``keep_previous = true``), every sample, their weighted average and
        so the next tick's previous solution keep speed 0 for ever, wherever ``v_min <= 0``
        lets speed 0 stand. (With ``v_min > 0`` the limits lift it to ``v_min``: the robot
        moves.)"""
        if limits.v_min <= 0:
            if self.sigma_v == 0:
                raise ValueError(
                    "sigma_v = 0: every sample keeps the previous solution's speed, and the robot starts "
                    "at rest, so it would never move (at most turn in place); expected sigma_v > 0 [m/s] "
                    "(the presets: 0.5)"
                )
            if self.samples == 1 and self.keep_previous:
                raise ValueError(
                    "samples = 1 with keep_previous = true: the only sample is the previous solution "
                    "without noise, and the robot starts at rest, so it would never move; expected "
                    "samples >= 2 (the presets: 1000), or keep_previous = false"
                )
        check_candidate_steps(self.samples, f"samples = {self.samples}", time_axis)

    def reset(self, seed: int | None = None) -> None:
        entropy = [self.seed] if seed is None else [self.seed, int(seed) % 2**63]
        object.__setattr__(self, "_rng", np.random.default_rng(np.random.SeedSequence(entropy)))

    def generate(self, request: TrajectoryRequest) -> TrajectoryBatch:
        window = dynamic_window(request, "acceleration")
        h = request.time_axis.shape[0]
        base = request.shifted_previous()
        if base is None:
            base = np.broadcast_to(np.array([request.state.v, request.state.omega]), (h, 2))
        sigma = np.array([self.sigma_v, self.sigma_omega])
        compiled = compiled_mppi()
        if compiled is not None:
            controls, trajectories = self._compiled_rollouts(compiled.sampled_rollouts, request, window, base, sigma)
        else:
            wanted = self._draws(h)
            wanted *= sigma
            if self.keep_previous:
                wanted[0] = 0.0
            wanted += base
            controls = feasible_controls(wanted, request, window)
            trajectories = rollout_controls(request.state, controls, request.time_axis, self.integration)
        return TrajectoryBatch(controls[:, 0, :].copy(), controls, trajectories, window)

    def _draws(self, h: int) -> NDArray[np.float64]:
        """(K, H, 2) the tick's standard normal draws, those of ``standard_normal((K, H, 2))``,
        in a buffer the sampler keeps from tick to tick (overwritten by the next call)."""
        if self._unit_noise.shape != (self.samples, h, 2):
            object.__setattr__(self, "_unit_noise", np.empty((self.samples, h, 2)))
        self._rng.standard_normal(out=self._unit_noise)
        return self._unit_noise

    def _compiled_rollouts(
        self,
        sampled_rollouts: Callable[..., None],
        request: TrajectoryRequest,
        window: DynamicWindow,
        base: NDArray[np.float64],
        sigma: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The numpy path's controls (K, H, 2) and trajectories (K, H, 3), to the bit, from
        the same draws of the stream, in one compiled pass (``sampled_rollouts`` of
        :mod:`navkit.kernels.mppi`)."""
        limits, state = request.limits, request.state
        h = request.time_axis.shape[0]
        controls, trajectories = np.empty((self.samples, h, 2)), np.empty((self.samples, h, 3))
        sampled_rollouts(
            self._draws(h),
            sigma,
            self.keep_previous,
            np.ascontiguousarray(base, dtype=float),
            np.array([state.v, state.omega]),
            acceleration_bounds(request.limits, request.time_axis, request.control_period_s),
            float(limits.v_min),
            float(limits.v_max),
            float(limits.omega_max),
            np.array([window.v_low, window.v_high, window.omega_low, window.omega_high], dtype=float),
            np.array([state.x, state.y, state.theta], dtype=float),
            np.diff(np.concatenate([[0.0], request.time_axis])),
            self.integration == "move_then_turn",
            controls,
            trajectories,
        )
        return controls, trajectories


@hookimpl
def register_trajectory_generators() -> list[type[TrajectoryGenerator]]:
    return [DWAGrid, DWAResolution, MPPISampler]
