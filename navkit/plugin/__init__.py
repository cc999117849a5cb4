"""Everything a component may import, and nothing else.

A component (a trajectory generator, predictor, constraint, cost term, selector, sensor,
motion model or crowd) is written against this package alone, with :mod:`navkit.errors`
for its errors and :mod:`navkit.io` for the files it reads. The import contract in
``pyproject.toml`` (``[tool.importlinter]``) holds navkit's own components to it::

    from navkit.plugin import CostTerm, TickContext, hookimpl

    class Progress(CostTerm):
        def cost(self, context: TickContext):
            return context.goal_distance_along_rollout[:, -1]

    @hookimpl
    def register_cost_terms():
        return [Progress]

The modules: :mod:`~navkit.plugin.components` (the base classes and their size limits),
:mod:`~navkit.plugin.hookspecs` and :mod:`~navkit.plugin.markers` (the hooks),
:mod:`~navkit.plugin.context` (what a tick's components read) and
:mod:`~navkit.plugin.pruning` (its exact nearest-obstacle pruning),
:mod:`~navkit.plugin.explanation`, :mod:`~navkit.plugin.fallback`,
:mod:`~navkit.plugin.contingency`, :mod:`~navkit.plugin.robot`,
:mod:`~navkit.plugin.obstacles`, :mod:`~navkit.plugin.angles`,
:mod:`~navkit.plugin.window`, :mod:`~navkit.plugin.rollout`,
:mod:`~navkit.plugin.mppi_kernels` (the compiled kernels of the built-in MPPI), and
:mod:`~navkit.plugin.contracts`, the rules every component's output must keep, which the
local planner checks each tick and the conformance suite checks once.
"""

from navkit.plugin.angles import wrap_angle
from navkit.plugin.components import (
    BYTES_PER_CANDIDATE_STEP,
    MAX_CANDIDATES,
    MAX_OBSTACLE_SPEED_M_S,
    MAX_TICK_BYTES,
    Component,
    Constraint,
    ConstraintResult,
    CostTerm,
    Crowd,
    CrowdView,
    MotionModel,
    Predictor,
    ReactiveMotionModel,
    Selector,
    Sensor,
    TrajectoryBatch,
    TrajectoryGenerator,
    TrajectoryRequest,
    check_candidate_steps,
    check_obstacle_speed,
)
from navkit.plugin.components import Planner as Planner  # the old spelling of Selector, not in __all__
from navkit.plugin.context import TickContext, check_prediction_widening
from navkit.plugin.contingency import (
    ManoeuvrePolicy,
    branch_step,
    branched_controls,
    judge,
)
from navkit.plugin.explanation import (
    CandidateEvaluation,
    Decision,
    Selection,
    TickExplanation,
)
from navkit.plugin.fallback import Fallback, choose, fallback_selection
from navkit.plugin.fused import (
    FusedArrays,
    FusedEvaluation,
    FusedPass,
    FusedSpec,
    NearestRequest,
    Proximity,
    fuses,
    steps_within,
)
from navkit.plugin.markers import PROJECT_NAME, hookimpl
from navkit.plugin.mppi_kernels import compiled_mppi
from navkit.plugin.obstacles import ObstacleObservations, Prediction
from navkit.plugin.robot import RobotLimits, RobotState
from navkit.plugin.rollout import (
    Integration,
    acceleration_bounds,
    rollout,
    rollout_controls,
    rollout_time_axis,
    step_durations,
)
from navkit.plugin.window import DynamicWindow

__all__ = [
    "BYTES_PER_CANDIDATE_STEP",
    "CandidateEvaluation",
    "Component",
    "Constraint",
    "ConstraintResult",
    "CostTerm",
    "Crowd",
    "CrowdView",
    "Decision",
    "DynamicWindow",
    "Fallback",
    "FusedArrays",
    "FusedEvaluation",
    "FusedPass",
    "FusedSpec",
    "Integration",
    "MAX_CANDIDATES",
    "MAX_OBSTACLE_SPEED_M_S",
    "MAX_TICK_BYTES",
    "ManoeuvrePolicy",
    "MotionModel",
    "NearestRequest",
    "ObstacleObservations",
    "PROJECT_NAME",
    "Prediction",
    "Predictor",
    "Proximity",
    "ReactiveMotionModel",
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
    "acceleration_bounds",
    "branch_step",
    "branched_controls",
    "check_candidate_steps",
    "check_obstacle_speed",
    "check_prediction_widening",
    "choose",
    "compiled_mppi",
    "fallback_selection",
    "fuses",
    "hookimpl",
    "judge",
    "rollout",
    "rollout_controls",
    "rollout_time_axis",
    "step_durations",
    "steps_within",
    "wrap_angle",
]
