"""navkit: local robot navigation among moving obstacles, built from plugins.

The enhanced Dynamic Window Approach of Hahn 2025 and its conventional baseline are two
compositions of the same machinery::

    import navkit
    planner = navkit.build_local_planner("enhanced")
    decision = planner.plan(navkit.RobotState(0, 0, 0), goal=(5, 0),
                            obstacles=navkit.observations([[2, 0.5]], 0.15, time_s=0.0))
    v, omega = decision.command
"""

from navkit.assembly.composition import (
    PlannerComposition,
    load_composition,
    preset_names,
)
from navkit.assembly.loading import Plugins, get_plugin_manager, load_plugins
from navkit.assembly.registry import ComponentInfo, ComponentRegistry
from navkit.errors import ConfigError, NavkitError, PluginError, UnknownComponentError
from navkit.local_planner import LocalPlanner, build_local_planner, observations
from navkit.plugin import (
    CandidateEvaluation,
    Component,
    Constraint,
    ConstraintResult,
    CostTerm,
    Decision,
    DynamicWindow,
    MotionModel,
    ObstacleObservations,
    Prediction,
    Predictor,
    RobotLimits,
    RobotState,
    Selection,
    Selector,
    Sensor,
    TickContext,
    TickExplanation,
    TrajectoryBatch,
    TrajectoryGenerator,
    TrajectoryRequest,
    hookimpl,
    rollout,
    rollout_controls,
    rollout_time_axis,
)

# What a component may import, exported here too: the same objects as navkit.plugin's.
from navkit.plugin import Planner as Planner  # the old spelling of Selector, not in __all__

__version__ = "0.1.0"

__all__ = [
    "CandidateEvaluation",
    "Component",
    "ComponentInfo",
    "ComponentRegistry",
    "ConfigError",
    "Constraint",
    "ConstraintResult",
    "CostTerm",
    "Decision",
    "DynamicWindow",
    "LocalPlanner",
    "MotionModel",
    "NavkitError",
    "ObstacleObservations",
    "PlannerComposition",
    "PluginError",
    "Plugins",
    "Prediction",
    "Predictor",
    "RobotLimits",
    "RobotState",
    "Selection",
    "Selector",
    "Sensor",
    "TickContext",
    "TickExplanation",
    "TrajectoryBatch",
    "TrajectoryGenerator",
    "TrajectoryRequest",
    "UnknownComponentError",
    "build_local_planner",
    "get_plugin_manager",
    "hookimpl",
    "load_composition",
    "load_plugins",
    "observations",
    "preset_names",
    "rollout",
    "rollout_controls",
    "rollout_time_axis",
]
