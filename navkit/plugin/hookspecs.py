"""navkit's hook specifications: the reference for plugin authors.

A plugin is a module (or any object) with functions decorated ``@navkit.hookimpl`` whose
names are the hooks below. It is found through the ``navkit`` entry-point group::

    [project.entry-points.navkit]
    my_plugin = "my_package.navkit_plugin"

An implementation may accept fewer arguments than its spec (new arguments never break old
plugins); hooks are always called with keyword arguments.

Registration hooks are called once, when a plugin manager is built; each returns a list
of component classes (see :mod:`navkit.plugin.components`) and the host collects them into a
typed registry, attributing each to the plugin that returned it. Two plugins registering
one name for one kind is an error naming both. The planning loop calls the registered
components directly: no hook is dispatched per candidate or per tick of planning.

Lifecycle hooks are for observers (loggers, recorders): :func:`navkit.sim.episode.run_episode`
calls them when it is given the loaded plugins, as ``navkit run`` does; the trials of
``navkit compare`` run in worker processes without observers. Return values are ignored.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

from navkit.plugin.markers import PROJECT_NAME

if TYPE_CHECKING:
    from pathlib import Path

    from navkit.plugin.components import (
        Constraint,
        CostTerm,
        MotionModel,
        Predictor,
        Selector,
        Sensor,
        TrajectoryGenerator,
    )
    from navkit.plugin.explanation import Decision
    from navkit.plugin.robot import RobotState

# The spec marker is private: plugins use navkit.hookimpl only.
_hookspec = pluggy.HookspecMarker(PROJECT_NAME)


# --- registration: components ------------------------------------------------------------


@_hookspec
def register_trajectory_generators() -> list[type[TrajectoryGenerator]]:  # type: ignore[empty-body]
    """Trajectory generators (the tick's candidates: commands, control sequences and
    trajectories) this plugin provides.

    :return: a list of :class:`navkit.plugin.components.TrajectoryGenerator` subclasses.
        ``generate`` receives a :class:`navkit.plugin.components.TrajectoryRequest` and returns a
        :class:`navkit.plugin.components.TrajectoryBatch`.

    Call mode: every implementation is called. Added in 0.2.
    """


@_hookspec
def register_predictors() -> list[type[Predictor]]:  # type: ignore[empty-body]
    """Predictors this plugin provides.

    :return: a list of :class:`navkit.plugin.components.Predictor` subclasses, each with a
        unique ``name``; an empty list (or None) registers nothing.

    Call mode: every implementation is called; results are collected, never merged.
    Added in 0.1.
    """


@_hookspec
def register_constraints() -> list[type[Constraint]]:  # type: ignore[empty-body]
    """Constraints (hard admissibility tests) this plugin provides.

    :return: a list of :class:`navkit.plugin.components.Constraint` subclasses. ``evaluate``
        receives a :class:`navkit.plugin.context.TickContext` and returns a
        :class:`navkit.plugin.components.ConstraintResult` of (K,) arrays.

    Call mode: every implementation is called. Added in 0.1.
    """


@_hookspec
def register_cost_terms() -> list[type[CostTerm]]:  # type: ignore[empty-body]
    """Cost terms (objective terms, lower is better) this plugin provides.

    :return: a list of :class:`navkit.plugin.components.CostTerm` subclasses. ``cost`` receives
        a :class:`navkit.plugin.context.TickContext` and returns a (K,) float array, finite on
        admissible candidates.

    Call mode: every implementation is called. Added in 0.1.
    """


@_hookspec
def register_selectors() -> list[type[Selector]]:  # type: ignore[empty-body]
    """Selectors (the selection stage: normalise, weight, choose) this plugin provides.

    :return: a list of :class:`navkit.plugin.components.Selector` subclasses.

    Call mode: every implementation is called. Added in 0.2.
    """


@_hookspec
def register_planners() -> list[type[Selector]]:  # type: ignore[empty-body]
    """The old spelling of `register_selectors`, still read: what it returns is
    registered as selectors.

    :return: a list of :class:`navkit.plugin.components.Selector` subclasses.

    Call mode: every implementation is called. Added in 0.1.
    """


@_hookspec
def register_sensors() -> list[type[Sensor]]:  # type: ignore[empty-body]
    """Sensors (tracker models: noise, missed detections, delay) this plugin provides.

    :return: a list of :class:`navkit.plugin.components.Sensor` subclasses; they chain, each
        taking the previous one's :class:`navkit.plugin.obstacles.ObstacleObservations`.

    Call mode: every implementation is called. Added in 0.1.
    """


@_hookspec
def register_motion_models() -> list[type[MotionModel]]:  # type: ignore[empty-body]
    """Obstacle motion models this plugin provides.

    :return: a list of :class:`navkit.plugin.components.MotionModel` subclasses; ``generate``
        returns positions (M, T, 2) [m] for a group of M obstacles over T instants.

    Call mode: every implementation is called. Added in 0.1.
    """


@_hookspec
def register_scenarios() -> list[Path]:  # type: ignore[empty-body]
    """Scenario files this plugin ships.

    :return: a list of paths to TOML scenario files; each is reachable by its file
        stem (``case_ii.toml`` as ``case_ii``).

    Call mode: every implementation is called. Added in 0.1.
    """


# --- lifecycle: observers ---------------------------------------------------------------


@_hookspec
def episode_start(scenario: str, planner: str, seed: int) -> None:
    """An episode is about to run.

    :param scenario: the scenario's name.
    :param planner: the planner composition's name.
    :param seed: the trial's seed.

    Call mode: every implementation is called; return values are ignored. Added in 0.1.
    """


@_hookspec
def tick(now_s: float, state: RobotState, decision: Decision) -> None:
    """One control tick has been planned.

    :param now_s: the tick's instant [s].
    :param state: the robot's state at the start of the tick.
    :param decision: the :class:`navkit.plugin.explanation.Decision`, with its explanation.
        Observers must not modify it (its arrays are read-only).

    Call mode: every implementation is called; return values are ignored. Added in 0.1.
    """


@_hookspec
def episode_end(scenario: str, planner: str, seed: int, outcome: str) -> None:
    """An episode has ended.

    :param outcome: ``"goal"``, ``"collision"`` or ``"timeout"``.

    Call mode: every implementation is called; return values are ignored. Added in 0.1.
    """


REGISTRATION_HOOKS: dict[str, str] = {
    "register_trajectory_generators": "trajectory_generator",
    "register_predictors": "predictor",
    "register_constraints": "constraint",
    "register_cost_terms": "cost_term",
    "register_selectors": "selector",
    "register_planners": "selector",  # the old spelling
    "register_sensors": "sensor",
    "register_motion_models": "motion_model",
    "register_scenarios": "scenario",
}
