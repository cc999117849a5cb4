"""The output contracts of the components, written once.

The local planner (:class:`navkit.local_planner.LocalPlanner`) checks every component's
output against these rules on every tick, and the conformance suite
(:mod:`navkit.testing.conformance`) checks them once on sample ticks, with its own rules
on top. Each function returns the first problem it finds, as a phrase that completes
"<component> at t=...: ..." (the local planner's PluginError) or "<rule>: tick i: ..."
(the conformance suite's ConformanceError), or None when the output keeps the contract.

Tolerances: a command may lie :data:`TOLERANCE` beyond its window or the robot's limits,
and a rollout step may move :data:`TOLERANCE` [m] further and turn :data:`TOLERANCE`
[rad] more than the limits allow; turn angles are wrapped to (-pi, pi] first, so a
heading that crosses pi is not a full turn.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navkit.plugin.angles import wrap_angle
from navkit.plugin.components import MAX_CANDIDATES, ConstraintResult, TrajectoryBatch
from navkit.plugin.explanation import Selection
from navkit.plugin.fallback import FALLBACKS
from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.window import DynamicWindow

#: How far [m/s, rad/s, m, rad] an output may lie beyond a bound and still keep it:
#: rounding, not motion.
TOLERANCE = 1e-9

#: The environment variable that chooses how components are checked every tick.
CHECKS_ENV = "NAVKIT_CHECKS"
#: Its values: ``"declared"`` (the default): each component as its class declares
#: (:attr:`navkit.plugin.components.Component.per_tick_checks`); ``"full"``: every
#: component fully, whatever it declares.
CHECK_MODES = ("declared", "full")
#: The values a component may declare as its ``per_tick_checks``.
PER_TICK_CHECKS = ("full", "light")


def checks_mode(mode: str | None = None) -> str:
    """The check mode: ``mode`` if given, else :data:`CHECKS_ENV` if set, else
    ``"declared"``. Raises ValueError naming the source and the valid values for anything
    but :data:`CHECK_MODES`."""
    source = repr(mode)
    if mode is None:
        mode = os.environ.get(CHECKS_ENV) or "declared"
        source = f"{CHECKS_ENV}={mode!r}"
    if mode not in CHECK_MODES:
        raise ValueError(f"checks {source} is unknown; valid modes: {', '.join(CHECK_MODES)}")
    return mode


def checked_lightly(component: Any, mode: str) -> bool:
    """Whether the local planner checks ``component`` lightly in check mode ``mode``: its
    own class declares ``per_tick_checks = "light"`` and the mode is ``"declared"``. The
    declaration is not inherited: a subclass of a built-in is another component, checked
    fully until it declares that it passes the conformance suite itself. Raises ValueError
    for a declaration other than :data:`PER_TICK_CHECKS`, on the class or one it inherits."""
    for declared in (getattr(type(component), "per_tick_checks", "full"), vars(type(component)).get("per_tick_checks")):
        if declared is not None and declared not in PER_TICK_CHECKS:
            raise ValueError(f"declares per_tick_checks = {declared!r}; expected 'full' or 'light'")
    return mode == "declared" and vars(type(component)).get("per_tick_checks") == "light"


def first_index(mask: NDArray[np.bool_]) -> tuple[int, ...]:
    """The index of the first True element of ``mask``, one int per axis."""
    return tuple(int(i[0]) for i in np.nonzero(mask))


def reachable_window(
    state: RobotState, limits: RobotLimits, control_period_s: float, acceleration_bounded: bool
) -> DynamicWindow:
    """The window a generator's batch must lie in: the one reachable from ``state`` within
    one control period [s] for an acceleration-bounded generator, else the limits' box."""
    if acceleration_bounded:
        return DynamicWindow.reachable(state, limits, control_period_s)
    return DynamicWindow.whole_box(limits)


def batch_problem(
    batch: Any,
    state: RobotState,
    limits: RobotLimits,
    reachable: DynamicWindow,
    time_axis: NDArray[np.float64],
    acceleration_bounded: bool,
    *,
    light: bool = False,
) -> str | None:
    """The trajectory generator's contract, on ``batch`` for the robot at ``state``, whose
    reachable window is ``reachable`` (:func:`reachable_window`):

    - a :class:`TrajectoryBatch` with a :class:`DynamicWindow`;
    - ``commands`` (K, 2), ``controls`` (K, H, 2) and ``trajectories`` (K, H, 3), float64,
      finite, with H = ``len(time_axis)`` and 1 <= K <= :data:`MAX_CANDIDATES`;
    - the commands are the control sequences' first rows and lie in the batch's window,
      and that window lies in ``reachable`` (what the rest of the tick relies on: checked
      for every generator, a few microseconds).

    Unless ``light`` (:func:`checked_lightly`), also:

    - every command of every sequence is within the robot's limits;
    - each rollout step moves no further than the fastest command and turns no more than
      ``omega_max`` allows over that step's time;
    - for an acceleration-bounded generator, no step changes the command by more than the
      acceleration limits allow.
    """
    if not isinstance(batch, TrajectoryBatch):
        return f"generate returned {type(batch).__name__}, expected a navkit TrajectoryBatch"
    window = batch.window
    if not isinstance(window, DynamicWindow):
        return f"its batch's window is {type(window).__name__}, expected a navkit DynamicWindow"
    h = time_axis.shape[0]
    arrays = {}
    for name, tail in (("commands", (2,)), ("controls", (h, 2)), ("trajectories", (h, 3))):
        a = getattr(batch, name)
        if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.ndim != 1 + len(tail) or a.shape[1:] != tail:
            found = f"shape {a.shape} and dtype {a.dtype}" if isinstance(a, np.ndarray) else type(a).__name__
            return f"{name} has {found}; expected float64 of shape (K, {', '.join(map(str, tail))}) with H = {h}"
        if not np.all(np.isfinite(a)):
            return f"{name} holds non-finite values"
        arrays[name] = a
    commands, controls, trajectories = arrays["commands"], arrays["controls"], arrays["trajectories"]
    k = commands.shape[0]
    if not 1 <= k <= MAX_CANDIDATES or controls.shape[0] != k or trajectories.shape[0] != k:
        return (
            f"{k} commands, {controls.shape[0]} control sequences and {trajectories.shape[0]} trajectories; "
            f"expected the same K, between 1 and {MAX_CANDIDATES}"
        )
    if not np.array_equal(commands, controls[:, 0, :]):
        return "commands differ from the control sequences' first rows"
    tol = TOLERANCE
    if not (
        reachable.v_low - tol <= window.v_low
        and window.v_high <= reachable.v_high + tol
        and reachable.omega_low - tol <= window.omega_low
        and window.omega_high <= reachable.omega_high + tol
    ):
        what = "reachable within one control period" if acceleration_bounded else "within the robot's limits"
        return (
            f"window [{window.v_low:.4g}, {window.v_high:.4g}] m/s x "
            f"[{window.omega_low:.4g}, {window.omega_high:.4g}] rad/s "
            f"is not {what}: [{reachable.v_low:.4g}, {reachable.v_high:.4g}] x "
            f"[{reachable.omega_low:.4g}, {reachable.omega_high:.4g}]"
        )
    outside = (
        (commands[:, 0] < window.v_low - tol)
        | (commands[:, 0] > window.v_high + tol)
        | (commands[:, 1] < window.omega_low - tol)
        | (commands[:, 1] > window.omega_high + tol)
    )
    if outside.any():
        first = int(np.flatnonzero(outside)[0])
        return f"first command {tuple(float(c) for c in commands[first])} of candidate {first} is outside its window"
    if light:
        return None
    return (
        limits_problem(controls, limits)
        or motion_problem(trajectories, state, limits, time_axis)
        or (acceleration_problem(controls, limits, time_axis) if acceleration_bounded else None)
    )


def limits_problem(controls: NDArray[np.float64], limits: RobotLimits) -> str | None:
    """Every command of every control sequence (K, H, 2) [m/s, rad/s] within the robot's
    limits."""
    tol = TOLERANCE
    v, w = controls[..., 0], controls[..., 1]
    beyond = (v < limits.v_min - tol) | (v > limits.v_max + tol) | (np.abs(w) > limits.omega_max + tol)
    if beyond.any():
        kk, hh = first_index(beyond)
        return (
            f"command {tuple(float(c) for c in controls[kk, hh])} of candidate {kk} at step {hh} "
            "is beyond the robot's limits"
        )
    return None


def motion_problem(
    trajectories: NDArray[np.float64],
    state: RobotState,
    limits: RobotLimits,
    time_axis: NDArray[np.float64],
) -> str | None:
    """Each step of the rollouts (K, H, 3) from ``state`` moves no further than the fastest
    command and turns (wrapped) no more than ``omega_max`` allows over the step's time:
    trajectories are where the robot can get to."""
    tol = TOLERANCE
    k = trajectories.shape[0]
    poses = np.concatenate([np.broadcast_to(state.pose, (k, 1, 3)), trajectories], axis=1)
    dt = np.diff(np.concatenate([[0.0], time_axis]))
    moved = np.hypot(np.diff(poses[..., 0], axis=1), np.diff(poses[..., 1], axis=1))
    turned = np.abs(wrap_angle(np.diff(poses[..., 2], axis=1)))
    fastest = max(abs(limits.v_min), limits.v_max)
    far = (moved > fastest * dt + tol) | (turned > limits.omega_max * dt + tol)
    if far.any():
        kk, hh = first_index(far)
        return (
            f"trajectory {kk} moves {moved[kk, hh]:.4g} m and turns {turned[kk, hh]:.4g} rad in step {hh} "
            f"({dt[hh]:.4g} s): more than the robot's limits allow from where it is"
        )
    return None


def acceleration_problem(
    controls: NDArray[np.float64], limits: RobotLimits, time_axis: NDArray[np.float64]
) -> str | None:
    """No step of the control sequences (K, H, 2) changes the command by more than the
    acceleration limits allow over the step's time."""
    if controls.shape[1] < 2:
        return None
    step = np.abs(np.diff(controls, axis=1))  # (K, H - 1, 2)
    bound = np.array([limits.linear_acceleration, limits.angular_acceleration]) * np.diff(time_axis)[:, None]
    too_fast = (step > bound + TOLERANCE).any(axis=2)
    if too_fast.any():
        kk, hh = first_index(too_fast)
        return (
            f"candidate {kk} changes its command by {tuple(float(c) for c in step[kk, hh])} "
            f"between steps {hh} and {hh + 1}, "
            f"more than the acceleration limits allow ({tuple(float(c) for c in bound[hh])})"
        )
    return None


def prediction_problem(prediction: Any, tracked: Any, observed_ids: NDArray[np.int64], steps: int) -> str | None:
    """The predictor's contract: ``tracked`` is an :class:`ObstacleObservations` whose ids
    begin with ``observed_ids`` in their order (coasted tracks follow), and ``prediction``
    a :class:`Prediction` of exactly the tracked ids over ``steps`` rollout steps (both
    classes check their own shapes and finiteness). Checked in full for every predictor,
    light or not: the tick pairs predictions with tracks by their rows, and these few
    comparisons over N ids are what makes that pairing right."""
    if not isinstance(tracked, ObstacleObservations):
        return f"tracked returned {type(tracked).__name__}, expected navkit ObstacleObservations"
    if not isinstance(prediction, Prediction):
        return f"predict returned {type(prediction).__name__}, expected a navkit Prediction"
    n = len(observed_ids)
    if not np.array_equal(tracked.ids[:n], observed_ids):
        return (
            f"tracks {tracked.ids.tolist()} do not begin with the observed ids "
            f"{np.asarray(observed_ids).tolist()} in their order"
        )
    if not np.array_equal(prediction.ids, tracked.ids) or prediction.positions.shape[1] != steps:
        return (
            f"predicted ids {prediction.ids.tolist()} over {prediction.positions.shape[1]} steps; expected the "
            f"tracked ids {tracked.ids.tolist()} over {steps} steps"
        )
    return None


def constraint_problem(result: Any, k: int) -> str | None:
    """A constraint's contract: a :class:`ConstraintResult` of (K,) arrays, ``admissible``
    bool, ``violation_time_s`` float [s after now] and ``obstacle_id`` integer, with a
    finite violation time for every rejected candidate. Its fields are made arrays in
    place (a list the constraint returned becomes the array it stands for)."""
    if not isinstance(result, ConstraintResult):
        return f"evaluate returned {type(result).__name__}, expected a ConstraintResult"
    for field_name, dtype_ok in (
        ("admissible", lambda a: a.dtype == bool),
        ("violation_time_s", lambda a: a.dtype.kind == "f"),
        ("obstacle_id", lambda a: a.dtype.kind in "iu"),
    ):
        a = np.asarray(getattr(result, field_name))
        if a.shape != (k,) or not dtype_ok(a):
            return f"{field_name} has shape {a.shape} and dtype {a.dtype}; expected shape ({k},)"
        object.__setattr__(result, field_name, a)
    untimed = ~result.admissible & ~np.isfinite(result.violation_time_s)
    if untimed.any():
        first = int(np.flatnonzero(untimed)[0])
        return (
            f"rejects candidate {first} with violation_time_s {float(result.violation_time_s[first])}; "
            "a rejected candidate needs the finite instant [s after now] of its first violation"
        )
    return None


def cost_problem(cost: Any, k: int, admissible: NDArray[np.bool_]) -> str | None:
    """A cost term's contract: (K,) numbers, finite for every ``admissible`` candidate."""
    a = np.asarray(cost)
    if a.shape != (k,) or a.dtype.kind not in "fiu":
        return f"cost has shape {a.shape} and dtype {a.dtype}; expected ({k},) floats"
    bad = admissible & ~np.isfinite(a)
    if np.any(bad):
        first = int(np.flatnonzero(bad)[0])
        return f"cost is {a[first].item()!r} for admissible candidate {first}; expected finite values"
    return None


def selection_problem(selection: Any, k: int, t: int, *, light: bool = False) -> str | None:
    """A selector's contract: a :class:`Selection` whose index is a candidate row or -1; -1
    when braking and only then with fallback ``"brake"``; -1 without braking only with a
    control sequence of the selector's own; a fallback of
    :data:`navkit.plugin.fallback.FALLBACKS` or none; normalised costs (T, K) and total
    cost (K,). ``light``: only the type, the index's range and the shapes. Every problem
    found, joined by "; "."""
    if not isinstance(selection, Selection):
        return f"select returned {type(selection).__name__}, expected a navkit Selection"
    problems = []
    index = selection.index
    row_or_none = isinstance(index, (int, np.integer)) and -1 <= index < k
    if not row_or_none:
        problems.append(f"index {index!r} is not a candidate row or -1 (K = {k})")
    if not light:
        problems += _selection_value_problems(selection, index if row_or_none else None)
    for name, shape in (("normalised_costs", (t, k)), ("total_cost", (k,))):
        if np.shape(getattr(selection, name)) != shape:
            problems.append(f"{name} has shape {np.shape(getattr(selection, name))}, expected {shape}")
    return "; ".join(problems) or None


def _selection_value_problems(selection: Selection, index: int | None) -> list[str]:
    """The rules of :func:`selection_problem` about values: braking, fallback, index -1
    (``index`` None: not a candidate row or -1, reported already)."""
    problems = []
    if index is None:
        pass
    elif selection.braking and index != -1:
        problems.append(f"braking={selection.braking} but index={index}")
    elif index == -1 and not selection.braking and selection.control_sequence is None:
        problems.append("index -1 without braking (a command of the selector's own) needs its control_sequence")
    if selection.fallback not in ("", *FALLBACKS):
        problems.append(f"fallback {selection.fallback!r} is not one of '', {', '.join(repr(f) for f in FALLBACKS)}")
    elif bool(selection.braking) != (selection.fallback == "brake"):
        problems.append(
            f"braking={selection.braking} with fallback {selection.fallback!r}: "
            "a selector brakes exactly when its fallback is 'brake'"
        )
    return problems


def control_sequence_problem(sequence: NDArray[np.float64], h: int, command: tuple[float, float]) -> str | None:
    """A selector's own control sequence: (H, 2) finite values that begin with its command."""
    if sequence.shape != (h, 2) or not np.all(np.isfinite(sequence)):
        return f"control_sequence has shape {sequence.shape}; expected ({h}, 2) finite values"
    if not (sequence[0, 0] == command[0] and sequence[0, 1] == command[1]):
        return f"control_sequence begins with {tuple(sequence[0])}, not the command {command}"
    return None
