"""Bad input gets a clear navkit error naming what was wrong, never a raw traceback; and
what one component or observer does cannot change what another sees."""

from __future__ import annotations

import dataclasses
import types
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

import navkit
from navkit.cli.main import main
from navkit.testing import make_context
from navkit_builtins.predictors import KalmanPredictor, LinearPredictor

if TYPE_CHECKING:
    from collections import OrderedDict  # noqa: F401  (only for the unresolvable annotation below)

ENHANCED = (Path(navkit.__file__).parent / "assembly" / "presets" / "enhanced.toml").read_text()


def _error_for(tmp_path: Path, registry, text: str | bytes) -> str:
    path = tmp_path / "planner.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(navkit.ConfigError) as info:
        navkit.build_local_planner(path, registry=registry)
    return str(info.value)


# --- files --------------------------------------------------------------------------------


def test_a_file_that_is_not_utf8_is_named(tmp_path, registry):
    message = _error_for(tmp_path, registry, b"description = '\xff\xfe'\n")
    assert "planner.toml" in message and "UTF-8" in message


def test_an_infinite_horizon_is_a_config_error(tmp_path, registry):
    message = _error_for(tmp_path, registry, ENHANCED.replace("horizon_s = 2.0", "horizon_s = inf"))
    assert "trajectories" in message and "finite positive" in message


def test_a_candidate_grid_too_large_to_plan_is_refused_at_load(tmp_path, registry):
    message = _error_for(tmp_path, registry, ENHANCED.replace("linear_samples = 11", "linear_samples = 100000000000"))
    assert "trajectories" in message and "at most" in message


def test_an_empty_label_is_refused(tmp_path, registry):
    message = _error_for(
        tmp_path, registry, ENHANCED.replace('name = "predicted_collision"', 'name = "predicted_collision"\nlabel = ""')
    )
    assert "constraints[0].label" in message


# --- components that cannot be built or read ------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _NeedsAFile(navkit.CostTerm):
    """A term whose constructor fails with an error of its own."""

    name = "needs_a_file"
    path: str = "missing.csv"

    def __post_init__(self):
        raise FileNotFoundError(self.path)

    def cost(self, context):
        return np.zeros(len(context.candidates))


def _plugin(*classes, hook="register_cost_terms"):
    module = types.ModuleType(f"plugin_{classes[0].__name__.lower()}")
    setattr(module, hook, navkit.hookimpl(lambda: list(classes)))
    return module


def test_a_constructor_raising_any_error_names_the_component_and_key(tmp_path):
    registry = navkit.load_plugins(plugins=[_plugin(_NeedsAFile)]).registry
    message = _error_for(tmp_path, registry, ENHANCED + '\n[[cost_terms]]\nname = "needs_a_file"\nweight = 1.0\n')
    assert "cost_terms[6]" in message and "needs_a_file" in message and "FileNotFoundError" in message


@dataclasses.dataclass(frozen=True)
class _ListParameter(navkit.CostTerm):
    """A term whose parameter type no TOML value can give."""

    name = "list_parameter"
    values: list[float] = dataclasses.field(default_factory=list)

    def cost(self, context):
        return np.zeros(len(context.candidates))


@dataclasses.dataclass(frozen=True)
class _UnresolvableAnnotation(navkit.CostTerm):
    """A term annotated with a name that exists only for type checkers."""

    name = "unresolvable"
    table: OrderedDict = None  # type: ignore[assignment]

    def cost(self, context):
        return np.zeros(len(context.candidates))


@pytest.mark.parametrize(
    "component, words", [(_ListParameter, "cannot give"), (_UnresolvableAnnotation, "cannot be resolved")]
)
def test_a_component_with_unreadable_parameters_is_refused_at_registration(component, words):
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[_plugin(component)])
    # The error names the plugin that registered the component, and what is wrong.
    assert f"plugin_{component.__name__.lower()}" in str(info.value)
    assert words in str(info.value)


# --- what a selector returns ---------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _TupleSelector(navkit.Selector):
    """Returns a bare tuple instead of a Selection."""

    name = "tuple_planner"

    def select(self, context, evaluation):
        return (0, (0.0, 0.0))


@dataclasses.dataclass(frozen=True)
class _FarIndexSelector(navkit.Selector):
    """Claims a candidate that does not exist."""

    name = "far_index"

    def select(self, context, evaluation):
        k = len(context.candidates)
        return navkit.Selection(10**6, tuple(context.candidates[0]), False, np.zeros((1, 3)), np.zeros(k))


@pytest.mark.parametrize(
    "selector, words", [(_TupleSelector, "expected a navkit Selection"), (_FarIndexSelector, "not a candidate row")]
)
def test_a_malformed_selection_names_the_selector(selector, words):
    registry = navkit.load_plugins(plugins=[_plugin(selector, hook="register_selectors")]).registry
    table = navkit.load_composition("enhanced", registry)
    composition = dataclasses.replace(
        table, selector=dataclasses.replace(table.selector, name=selector.name, label=selector.name, params={})
    )
    local = navkit.LocalPlanner(composition, registry, navkit.RobotLimits(), 0.1)
    with pytest.raises(navkit.PluginError) as info:
        local.plan(navkit.RobotState(0, 0, 0), (5, 0), navkit.ObstacleObservations.empty(0.0))
    assert f"selector {selector.name!r}" in str(info.value) and words in str(info.value)


# --- the caller's inputs ---------------------------------------------------------------------


@pytest.fixture
def enhanced(registry):
    return navkit.build_local_planner("enhanced", registry=registry)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"goal": (float("nan"), 0.0)}, "goal"),
        ({"goal": (1.0, 2.0, 3.0)}, "goal"),
        ({"state": (0.0, 0.0, 0.0)}, "RobotState"),
        ({"obstacles": np.zeros((2, 2))}, "ObstacleObservations"),
        ({"now_s": -0.2}, "before the observations"),
    ],
)
def test_bad_plan_inputs_are_the_callers_error_not_a_plugins(enhanced, kwargs, words):
    call = {
        "state": navkit.RobotState(0, 0, 0),
        "goal": (5.0, 0.0),
        "obstacles": navkit.ObstacleObservations.empty(0.0),
        **kwargs,
    }
    with pytest.raises(navkit.NavkitError) as info:
        enhanced.plan(**call)
    assert not isinstance(info.value, navkit.PluginError)
    assert words in str(info.value)


def test_fractional_track_ids_are_refused():
    with pytest.raises(ValueError, match="whole numbers"):
        navkit.ObstacleObservations(np.array([1.9, 3.2]), np.zeros((2, 2)), np.full(2, 0.1), 0.0)


def test_v_min_above_v_max_is_reported_against_v_min():
    with pytest.raises(ValueError, match="RobotLimits.v_min"):
        navkit.RobotLimits(v_min=2.0)


@pytest.mark.parametrize("predictor", [LinearPredictor, KalmanPredictor])
def test_observations_going_back_in_time_are_refused(predictor):
    p = predictor()
    p.observe(navkit.observations([[0.0, 0.0]], 0.15, time_s=1.0))
    with pytest.raises(ValueError, match="older than the previous"):
        p.observe(navkit.observations([[0.0, 0.0]], 0.15, time_s=0.5))


def test_kalman_does_not_count_a_repeated_observation_twice():
    p = KalmanPredictor()
    p.observe(navkit.observations([[0.0, 0.0]], 0.15, time_s=0.0))
    p.observe(navkit.observations([[0.1, 0.0]], 0.15, time_s=0.1))
    before = p.state_of(0)
    for _ in range(4):
        p.observe(navkit.observations([[0.1, 0.0]], 0.15, time_s=0.1))
    after = p.state_of(0)
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])


@pytest.mark.parametrize("argv", [["benchmark", "--ticks", "0"], ["benchmark", "--obstacles", "-1"]])
def test_benchmark_refuses_counts_it_cannot_use(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert "expected a whole number" in capsys.readouterr().err


# --- isolation ---------------------------------------------------------------------------------


def test_a_component_cannot_make_the_shared_distances_writable_again():
    ctx = make_context(obstacle_positions=[[1.0, 0.0]], obstacle_velocities=[[0.0, 1.0]])
    for array in (ctx.nearest_predicted, ctx.distance_to_current, ctx.sweep_distance_to_predicted, ctx.trajectories):
        with pytest.raises(ValueError):
            array.setflags(write=True)


def test_an_observer_changing_the_explanations_weights_does_not_change_the_next_tick(enhanced):
    state, goal = navkit.RobotState(0, 0, 0, 1.0, 0.0), (5.0, 2.0)
    obs = navkit.observations([[2.0, 1.0]], 0.15, time_s=0.0)
    first = enhanced.plan(state, goal, obs)
    weights = first.explanation.weights
    with pytest.raises(ValueError):
        weights[0] = 99.0
    assert weights is not enhanced.weights
    with pytest.raises(TypeError):
        first.explanation.rejection_templates["predicted_collision"] = "HACKED"


def test_a_far_obstacle_does_not_change_the_command(registry):
    # With every obstacle far away, the clearance costs differ by ~1e-63 between candidates;
    # the span floor keeps that from being stretched to the term's full weight.
    for preset in ("conventional", "enhanced"):
        state, goal = navkit.RobotState(0, 0, 0, 0.8, 0.0), (5.0, 3.0)
        free = navkit.build_local_planner(preset, registry=registry).plan(
            state, goal, navkit.ObstacleObservations.empty(0.0)
        )
        far = navkit.build_local_planner(preset, registry=registry).plan(
            state, goal, navkit.observations([[0.0, 30.0]], 0.15, time_s=0.0)
        )
        assert far.command == free.command, preset
