"""Vectorised unicycle rollout: where each candidate's commands take the robot."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from navkit import kernels
from navkit.plugin.robot import RobotLimits, RobotState

#: How one step of the discrete unicycle is integrated (see :func:`rollout_controls`).
Integration = Literal["move_then_turn", "turn_then_move"]
INTEGRATIONS: tuple[str, ...] = ("move_then_turn", "turn_then_move")


def rollout_time_axis(horizon_s: float, step_s: float) -> NDArray[np.float64]:
    """The rollout's time axis: (H,) seconds after now, ``step_s, 2 step_s, ..., horizon_s``.

    H = round(horizon_s / step_s); horizon_s must be a whole number of steps.
    """
    if not (step_s > 0 and horizon_s > 0 and math.isfinite(step_s) and math.isfinite(horizon_s)):
        raise ValueError(f"horizon_s and step_s must be finite positive numbers, found {horizon_s!r} and {step_s!r}")
    steps = round(horizon_s / step_s)
    if steps < 1 or abs(steps * step_s - horizon_s) > 1e-9 * max(1.0, horizon_s):
        raise ValueError(f"horizon_s ({horizon_s}) must be a whole number of steps of {step_s} s")
    return step_s * np.arange(1, steps + 1, dtype=float)


def step_durations(time_axis: NDArray[np.float64]) -> NDArray[np.float64]:
    """(H,) the duration [s] of each rollout step: from the previous instant of ``time_axis``
    (0 for the first) to its own."""
    return np.diff(np.concatenate([[0.0], time_axis]))


def acceleration_bounds(
    limits: RobotLimits, time_axis: NDArray[np.float64], control_period_s: float | None
) -> NDArray[np.float64]:
    """(H, 2) the most v [m/s] and omega [rad/s] a control sequence may change at each step
    under the acceleration limits: over one control period [s] for the first command, from
    the robot's current velocity (the first step's duration where ``control_period_s`` is
    None), and over the rollout step after that."""
    dt = step_durations(time_axis)
    if control_period_s is not None:
        dt[0] = control_period_s
    bounds: NDArray[np.float64] = np.array([limits.linear_acceleration, limits.angular_acceleration]) * dt[:, None]
    return bounds


def _check_integration(integration: str) -> None:
    if integration not in INTEGRATIONS:
        raise ValueError(f"unknown integration {integration!r}; valid integrations: {', '.join(INTEGRATIONS)}")


def rollout(
    state: RobotState,
    candidates: NDArray[np.float64],
    time_axis: NDArray[np.float64],
    integration: Integration = "move_then_turn",
) -> NDArray[np.float64]:
    """Poses reached by holding each candidate (v, omega) constant from ``state``.

    The discrete unicycle of Hahn 2025, Eq. 14, with step dt between successive entries of
    ``time_axis`` (the first step runs from 0 to time_axis[0]); ``"move_then_turn"``
    (Eq. 14) moves along the heading at the start of the step, then turns:

        x_{k+1} = x_k + v cos(theta_k) dt,  y_{k+1} = y_k + v sin(theta_k) dt,
        theta_{k+1} = theta_k + omega dt

    ``"turn_then_move"`` turns first and moves along the new heading (cos(theta_{k+1})).
    Identical to :func:`rollout_controls` on constant controls, computed in closed form:
    by numpy, or by the compiled kernel of ``navkit[fast]`` where it is selected
    (:func:`navkit.kernels.selected_kernel`; the same bits, :mod:`navkit.kernels.rollout`).

    Parameters
    ----------
    candidates: (K, 2) v [m/s], omega [rad/s].
    time_axis: (H,) strictly increasing seconds after now.

    Returns
    -------
    (K, H, 3): x [m], y [m], theta [rad] (unwrapped) at each time of ``time_axis``.
    """
    _check_integration(integration)
    candidates = np.asarray(candidates, dtype=float)
    dt = np.diff(np.concatenate([[0.0], time_axis]))  # (H,)
    if kernels.selected_kernel() == "numba":
        from navkit.kernels.rollout import held_rollout  # noqa: PLC0415 (optional: navkit[fast], numba)

        elapsed = np.concatenate([[0.0], np.cumsum(dt)[:-1]])
        poses: NDArray[np.float64] = held_rollout(
            float(state.x),
            float(state.y),
            float(state.theta),
            np.ascontiguousarray(candidates),
            np.ascontiguousarray(time_axis, dtype=float),
            dt,
            elapsed,
            integration == "move_then_turn",
        )
        return poses
    v = candidates[:, 0:1]  # (K, 1)
    omega = candidates[:, 1:2]
    poses = np.empty((candidates.shape[0], time_axis.shape[0], 3))
    # The heading after each step, then the heading the step moves along; every value is
    # computed as theta + omega t, v cos(theta) dt, ... in that order, written in place.
    theta_end = poses[:, :, 2]
    np.multiply(omega, time_axis, out=theta_end)
    theta_end += state.theta
    if integration == "move_then_turn":
        elapsed_before = np.concatenate([[0.0], np.cumsum(dt)[:-1]])  # (H,)
        theta_move = state.theta + omega * elapsed_before  # (K, H)
    else:
        theta_move = theta_end
    for axis, start, trig in ((0, state.x, np.cos), (1, state.y, np.sin)):
        step = trig(theta_move)
        step *= v
        step *= dt
        np.cumsum(step, axis=1, out=poses[:, :, axis])
        poses[:, :, axis] += start
    return poses


def rollout_controls(
    state: RobotState,
    controls: NDArray[np.float64],
    time_axis: NDArray[np.float64],
    integration: Integration = "move_then_turn",
) -> NDArray[np.float64]:
    """Poses reached by applying each candidate's control sequence from ``state``.

    controls: (K, H, 2) v [m/s], omega [rad/s]; row h is held during step h, from
    time_axis[h - 1] (0 for the first) to time_axis[h]. time_axis: (H,) seconds after now.
    integration: as for :func:`rollout`.

    Returns (K, H, 3): x [m], y [m], theta [rad] (unwrapped) at each time of ``time_axis``.
    """
    _check_integration(integration)
    controls = np.asarray(controls, dtype=float)
    dt = np.diff(np.concatenate([[0.0], time_axis]))  # (H,)
    v, omega = controls[..., 0], controls[..., 1]  # (K, H)
    theta_end = state.theta + np.cumsum(omega * dt, axis=1)  # (K, H)
    if integration == "move_then_turn":
        theta_move = np.concatenate([np.full((controls.shape[0], 1), state.theta), theta_end[:, :-1]], axis=1)
    else:
        theta_move = theta_end
    x = state.x + np.cumsum(v * np.cos(theta_move) * dt, axis=1)
    y = state.y + np.cumsum(v * np.sin(theta_move) * dt, axis=1)
    return np.stack([x, y, theta_end], axis=-1)
