"""Errors blame whoever made the mistake: a caller whose ticks go back in time gets a
NavkitError about its own call, not a plugin error from the predictor; a component that
calls sys.exit is named, instead of ending the process silently."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import composition_from_table
from navkit.errors import NavkitError, PluginError
from navkit.plugin.components import CostTerm


def test_a_tick_before_the_previous_one_blames_the_caller(registry):
    planner = navkit.build_local_planner("enhanced", registry=registry)
    state = navkit.RobotState(0.0, 0.0, 0.0, 0.5, 0.0)
    planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=1.0))
    with pytest.raises(
        NavkitError, match=r"plan: now_s = 0.5 s is before the previous tick's 1.0 s: .*call reset\(\)"
    ) as info:
        planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=0.5))
    assert not isinstance(info.value, PluginError)
    planner.reset()  # a new episode may start at any time
    planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=0.5))
    planner.plan(
        state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=0.5)
    )  # the same instant again is allowed


@dataclass(frozen=True)
class Exiting(CostTerm):
    name = "exiting"

    def cost(self, context):
        sys.exit(3)


def test_a_component_that_calls_sys_exit_is_named(registry):
    local = navkit.ComponentRegistry()
    for info in registry:
        local.add(info.kind, info.target, info.plugin, info.distribution)
    local.add("cost_term", Exiting, "rogue-plugin", None)
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": "exiting", "weight": 1.0}],
    }
    planner = navkit.LocalPlanner(composition_from_table(table, local), local, navkit.RobotLimits(), 0.1)
    with pytest.raises(
        PluginError, match=r"cost term 'exiting' \(plugin 'rogue-plugin'\) called sys.exit\(3\) in cost at t=0.000 s"
    ):
        planner.plan(
            navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.15, time_s=0.0)
        )


class OwnBaseException(BaseException):
    """A plugin's exception that bypasses every ``except Exception``."""


@dataclass(frozen=True)
class GeneratorExiting(CostTerm):
    name = "generator_exiting"

    def cost(self, context):
        raise GeneratorExit("closed")


@dataclass(frozen=True)
class BaseRaising(CostTerm):
    name = "base_raising"

    def cost(self, context):
        raise OwnBaseException("mine")


@dataclass(frozen=True)
class ExitingAtBuild(CostTerm):
    name = "exiting_at_build"

    def __post_init__(self):
        sys.exit(4)

    def cost(self, context):
        return np.zeros(context.candidates.shape[0])


def local_registry(registry, *terms):
    local = navkit.ComponentRegistry()
    for info in registry:
        local.add(info.kind, info.target, info.plugin, info.distribution)
    for term in terms:
        local.add("cost_term", term, "rogue-plugin", None)
    return local


@pytest.mark.parametrize(
    ("term", "says"),
    [
        (GeneratorExiting, "raised GeneratorExit: closed (a BaseException, not an Exception"),
        (BaseRaising, "raised OwnBaseException: mine (a BaseException, not an Exception"),
    ],
)
def test_a_component_that_raises_a_base_exception_is_named(registry, term, says):
    local = local_registry(registry, term)
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": term.name, "weight": 1.0}],
    }
    planner = navkit.LocalPlanner(composition_from_table(table, local), local, navkit.RobotLimits(), 0.1)
    with pytest.raises(PluginError) as info:
        planner.plan(
            navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.15, time_s=0.0)
        )
    assert f"cost term '{term.name}' (plugin 'rogue-plugin') in cost at t=0.000 s" in str(info.value)
    assert says in str(info.value)


def test_a_component_whose_constructor_calls_sys_exit_is_a_config_error_naming_it(registry):
    from navkit.errors import ConfigError

    local = local_registry(registry, ExitingAtBuild)
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": "exiting_at_build", "weight": 1.0}],
    }
    with pytest.raises(ConfigError) as info:
        composition_from_table(table, local)
    assert info.value.key_path == "cost_terms[0]" and "called sys.exit(4)" in str(info.value)


def test_a_registration_hook_that_calls_sys_exit_is_named_with_its_plugin():
    class Rogue:
        @navkit.hookimpl
        def register_cost_terms(self):
            sys.exit(3)

    with pytest.raises(PluginError) as info:
        navkit.load_plugins(load_external=False, plugins=[Rogue()])
    assert "raised in register_cost_terms: called sys.exit(3)" in str(info.value) and "Rogue" in str(info.value)


def test_a_plugin_that_calls_sys_exit_at_import_is_named(monkeypatch):
    """An entry point whose import ends in sys.exit(3) (it used to end navkit with status 3 and
    no message): a PluginError naming the entry point."""
    import importlib.metadata

    import navkit.assembly.loading as plugin_manager

    class Distribution:
        metadata = {"Name": "rogue-dist"}
        version = "0.1"

    class ExitingEntryPoint:
        name, value, dist = "rogue", "rogue_plugin:plugin", Distribution()

        def load(self):
            sys.exit(3)

    real = importlib.metadata.entry_points

    def entry_points(group=None, **kwargs):
        found = list(real(group=group, **kwargs))
        return found + [ExitingEntryPoint()] if group == plugin_manager.ENTRY_POINT_GROUP else found

    monkeypatch.setattr(plugin_manager.importlib.metadata, "entry_points", entry_points)
    with pytest.raises(PluginError) as info:
        plugin_manager.load_plugins(load_external=True)
    message = str(info.value)
    assert 'Error importing plugin "rogue" (rogue_plugin:plugin, from distribution rogue-dist 0.1)' in message
    assert "called sys.exit(3)" in message


@dataclass(frozen=True)
class Terminated(CostTerm):
    """A cost term during which the process receives SIGTERM."""

    name = "terminated"

    def cost(self, context):
        import signal

        signal.raise_signal(signal.SIGTERM)
        return np.zeros(context.candidates.shape[0])


@pytest.mark.parametrize("where", ["cost", "observer"])
def test_a_signal_that_lands_inside_plugin_code_stops_the_run_and_is_not_blamed_on_the_plugin(registry, where):
    """SIGTERM (or SIGINT) while a component or an observer runs, where a serial run spends
    most of its time, used to be reported as the plugin raising a BaseException (exit 2); it
    is the user's stop (exit 143), navkit.errors.RunStop."""
    import signal

    from navkit.cli.commands import _signals_as_interrupts
    from navkit.errors import SignalStop
    from navkit.sim.episode import run_episode
    from navkit.sim.scenario import load_scenario

    class TerminatedObserver:
        @navkit.hookimpl
        def tick(self, now_s, state, decision):
            signal.raise_signal(signal.SIGTERM)

    local = navkit.ComponentRegistry()
    for info in registry:
        local.add(info.kind, info.target, info.plugin, info.distribution)
    local.add("cost_term", Terminated, "rogue-plugin", None)
    terms = [{"name": "terminated", "weight": 1.0}] if where == "cost" else [{"name": "heading", "weight": 1.0}]
    table = {"predictor": {"name": "static"}, "selector": {"name": "dwa"}, "cost_terms": terms}
    planner = navkit.LocalPlanner(composition_from_table(table, local), local, navkit.RobotLimits(), 0.1)
    plugins = navkit.load_plugins(load_external=False, plugins=[TerminatedObserver()]) if where == "observer" else None
    with pytest.raises(SignalStop) as info:
        with _signals_as_interrupts():
            run_episode(load_scenario("case_ii", local), planner, local, seed=1, record=False, plugins=plugins)
    assert info.value.name == "SIGTERM" and info.value.status == 143


# --- the simulator's components: sensors and motion models ---------------------------------


class _Ending(BaseException):
    """A BaseException of a plugin's own."""


def _end(how: str) -> None:
    if how == "exit":
        sys.exit(3)
    if how == "interrupt":
        raise KeyboardInterrupt("from the plugin")
    if how == "generator":
        raise GeneratorExit("closed")
    raise _Ending("mine")


WAYS = [
    ("exit", "called sys.exit(3) in {method}"),
    ("generator", "raised GeneratorExit: closed (a BaseException"),
    ("own", "raised _Ending: mine (a BaseException"),
    ("interrupt", "raised KeyboardInterrupt, and no signal did"),
]


@dataclass(frozen=True)
class EndingSensor(navkit.plugin.components.Sensor):
    """Ends as ``how`` says on its first observations."""

    name = "ending"
    how: str = "exit"

    def sense(self, observations):
        _end(self.how)


@dataclass(frozen=True)
class EndingMotion(navkit.plugin.components.MotionModel):
    """Ends as ``how`` says when asked for the motion."""

    name = "ending_motion"
    how: str = "exit"

    def generate(self, start_positions, times_s, rng, **world):
        _end(self.how)


ROOM = """
name = "room"
time_limit_s = 2.0
[arena]
x = [0.0, 6.0]
y = [0.0, 6.0]
[robot]
start = [1.0, 1.0]
goal = [5.0, 5.0]
[[obstacles]]
radius_m = 0.15
positions = [[3.0, 3.0]]
motion = {{ name = "{motion}", {params} }}
{sensors}
"""


@pytest.mark.parametrize(("how", "says"), WAYS, ids=[w[0] for w in WAYS])
def test_a_sensor_that_ends_the_process_or_raises_a_base_exception_is_named(registry, tmp_path, how, says):
    """Before, a sensor's sys.exit ended navkit with status 3 and no message, its
    GeneratorExit was a traceback, and its KeyboardInterrupt was taken for a Ctrl-C."""
    import signal

    from navkit.errors import stop_on_signal
    from navkit.sim.episode import run_episode
    from navkit.sim.scenario import load_scenario

    local = local_registry(registry)
    local.add("sensor", EndingSensor, "rogue-plugin", None)
    path = tmp_path / "room.toml"
    path.write_text(
        ROOM.format(
            motion="constant_velocity",
            params="velocity_m_s = [0.0, 0.0]",
            sensors=f'[[sensors]]\nname = "ending"\nhow = "{how}"',
        )
    )
    scenario = load_scenario(str(path), local)
    planner = navkit.LocalPlanner(
        composition_from_table(
            {
                "predictor": {"name": "static"},
                "selector": {"name": "dwa"},
                "cost_terms": [{"name": "heading", "weight": 1.0}],
            },
            local,
        ),
        local,
        scenario.robot.limits,
        scenario.control_period_s,
    )
    previous = signal.signal(signal.SIGINT, stop_on_signal)  # as on navkit's command line
    try:
        with pytest.raises(PluginError) as info:
            run_episode(scenario, planner, local, seed=1, record=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert "sensor 'ending' (plugin 'rogue-plugin')" in str(info.value)
    assert says.format(method="sense") in str(info.value) and "in sense at t=0.000 s" in str(info.value)


@pytest.mark.parametrize(("how", "says"), WAYS, ids=[w[0] for w in WAYS])
def test_a_motion_model_that_ends_the_process_or_raises_a_base_exception_is_named(registry, tmp_path, how, says):
    import signal

    from navkit.errors import stop_on_signal
    from navkit.sim.motion import generate_obstacle_motion
    from navkit.sim.scenario import load_scenario

    local = local_registry(registry)
    local.add("motion_model", EndingMotion, "rogue-plugin", None)
    path = tmp_path / "room.toml"
    path.write_text(ROOM.format(motion="ending_motion", params=f'how = "{how}"', sensors=""))
    scenario = load_scenario(str(path), local)
    previous = signal.signal(signal.SIGINT, stop_on_signal)
    try:
        with pytest.raises(PluginError) as info:
            generate_obstacle_motion(scenario, local, 1)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert f"motion model 'ending_motion' (plugin 'rogue-plugin') at {path}: obstacles[0]" in str(info.value)
    assert says.format(method="generate") in str(info.value) and "in generate" in str(info.value)
