"""Helpers for testing components: hand-built tick contexts and the conformance checks.

``make_context`` builds a :class:`~navkit.plugin.context.TickContext` from plain numbers, so a
cost term or constraint can be tested on a situation worked out by hand. The
conformance suite (:mod:`navkit.testing.conformance`) runs the rules every component of
a kind must follow; run it on your own plugin with pytest, or let the opt-in pytest
plugin :mod:`navkit.testing.pytest_plugin` (``-p navkit.testing.pytest_plugin``) run it
on every component an installed distribution registers, as ``navkit check-plugin`` does.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from navkit.plugin.context import TickContext
from navkit.plugin.markers import hookimpl
from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.rollout import rollout, rollout_controls, rollout_time_axis
from navkit.plugin.window import DynamicWindow

__all__ = ["LifecycleRecorder", "install_distribution", "make_context"]


def make_context(
    *,
    state: RobotState | None = None,
    goal: ArrayLike = (5.0, 0.0),
    candidates: ArrayLike | None = None,
    controls: ArrayLike | None = None,
    obstacle_positions: ArrayLike = (),
    obstacle_radii: float | ArrayLike = 0.15,
    obstacle_ids: Sequence[int] | None = None,
    obstacle_velocities: ArrayLike | None = None,
    predicted_positions: ArrayLike | None = None,
    covariance: ArrayLike | None = None,
    holds_course_until_s: ArrayLike | None = None,
    max_speed_m_s: ArrayLike | float | None = None,
    limits: RobotLimits | None = None,
    horizon_s: float = 2.0,
    step_s: float = 0.1,
    control_period_s: float = 0.1,
    now_s: float = 0.0,
    static_geometry: Any = None,
) -> TickContext:
    """A tick context from plain numbers.

    state: default at the origin facing +x, at rest. candidates: (K, 2) [v, omega];
    default the 11 x 21 grid of the dynamic window reachable from ``state``, each held
    over the horizon. controls: (K, H, 2) control sequences instead (candidates are then
    their first rows), rolled out step by step (:func:`navkit.plugin.rollout.rollout_controls`).
    obstacle_positions: (N, 2) current centres [m]. The prediction is, in order of
    precedence: ``predicted_positions`` (N, H, 2) as given; constant velocity from
    ``obstacle_velocities`` (N, 2) [m/s]; otherwise obstacles stay put.
    holds_course_until_s: (N,) instants [s] until which each obstacle holds its predicted
    course, and max_speed_m_s: (N,) or one speed bound [m/s] for all, go into the
    prediction as given (``Prediction``'s fields of those names; default None: not known).
    control_period_s [s] sets the dynamic window and ``TickContext.control_period_s``.
    """
    state = state or RobotState(0.0, 0.0, 0.0)
    limits = limits or RobotLimits()
    time_axis = rollout_time_axis(horizon_s, step_s)
    window = DynamicWindow.reachable(state, limits, control_period_s)
    if controls is not None:
        sequences = np.asarray(controls, dtype=float).reshape(-1, len(time_axis), 2)
        cands = sequences[:, 0, :].copy()
        trajectories = rollout_controls(state, sequences, time_axis)
    else:
        sequences = None
        cands = window.sample(11, 21) if candidates is None else np.asarray(candidates, dtype=float).reshape(-1, 2)
        trajectories = rollout(state, cands, time_axis)
    positions = np.asarray(obstacle_positions, dtype=float).reshape(-1, 2)
    n = positions.shape[0]
    ids = np.arange(n) if obstacle_ids is None else np.asarray(obstacle_ids)
    radii = np.broadcast_to(np.asarray(obstacle_radii, dtype=float), (n,))
    observed = ObstacleObservations(ids, positions, radii, now_s)
    if predicted_positions is not None:
        predicted = np.asarray(predicted_positions, dtype=float).reshape(n, len(time_axis), 2)
    elif obstacle_velocities is not None:
        velocities = np.asarray(obstacle_velocities, dtype=float).reshape(n, 2)
        predicted = positions[:, None, :] + time_axis[None, :, None] * velocities[:, None, :]
    else:
        predicted = np.broadcast_to(positions[:, None, :], (n, len(time_axis), 2))
    until = (
        None if holds_course_until_s is None else np.broadcast_to(np.asarray(holds_course_until_s, dtype=float), (n,))
    )
    bound = None if max_speed_m_s is None else np.broadcast_to(np.asarray(max_speed_m_s, dtype=float), (n,))
    prediction = Prediction(
        ids,
        now_s + time_axis,
        predicted,
        None if covariance is None else np.asarray(covariance),
        holds_course_until_s=until,
        max_speed_m_s=bound,
    )
    return TickContext(
        now_s=now_s,
        state=state,
        limits=limits,
        goal=np.asarray(goal, dtype=float),
        candidates=cands,
        time_axis=time_axis,
        trajectories=trajectories,
        obstacles=observed,
        prediction=prediction,
        window=window,
        static_geometry=static_geometry,
        controls=sequences,
        control_period_s=control_period_s,
    )


class LifecycleRecorder:
    """An observer plugin that records every lifecycle call it receives, in order, as
    ``(hook name, {argument: value})`` in ``calls``. Register it with
    ``navkit.load_plugins(plugins=[recorder])``."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, Any]]] = []

    @hookimpl
    def episode_start(self, scenario: str, planner: str, seed: int) -> None:
        self.calls.append(("episode_start", {"scenario": scenario, "planner": planner, "seed": seed}))

    @hookimpl
    def tick(self, now_s: float, state: RobotState, decision: Any) -> None:
        self.calls.append(("tick", {"now_s": now_s, "state": state, "decision": decision}))

    @hookimpl
    def episode_end(self, scenario: str, planner: str, seed: int, outcome: str) -> None:
        self.calls.append(("episode_end", {"scenario": scenario, "planner": planner, "seed": seed, "outcome": outcome}))


def install_distribution(
    root: Path, dist_name: str, version: str, entry_points: dict[str, str], files: dict[str, str]
) -> None:
    """Write the modules ``files`` (file name -> source) and a ``<name>-<version>.dist-info``
    declaring ``entry_points`` (name -> module) in the ``navkit`` group under ``root``: an
    installed distribution as importlib.metadata sees it once ``root`` is on sys.path."""
    for filename, text in files.items():
        (root / filename).write_text(text)
    info = root / f"{dist_name.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist_name}\nVersion: {version}\n")
    lines = "".join(f"{name} = {target}\n" for name, target in entry_points.items())
    (info / "entry_points.txt").write_text(f"[navkit]\n{lines}")


__all__ = ["LifecycleRecorder", "install_distribution", "make_context"]
