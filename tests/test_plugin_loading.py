"""Plugin discovery and registration: built-ins through entry points, in-process plugins,
registration errors attributed to the plugin, lifecycle hooks, external-plugin switches."""

from __future__ import annotations

import sys
import types
from dataclasses import dataclass
from pathlib import Path

import pytest

import navkit
from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
from navkit.plugin.components import CostTerm
from navkit.testing import LifecycleRecorder, install_distribution

# What DESIGN.md says ships built in (the kinds this release implements).
BUILTINS = {
    "predictor": {"static", "linear", "kalman"},
    "constraint": {"collision", "predicted_collision"},
    "cost_term": {"heading", "velocity", "goal_distance", "clearance", "future_clearance", "risk", "count"},
    "selector": {"dwa"},
    "sensor": {"perfect"},
}


def plugin_module(name: str, **hooks: object) -> types.ModuleType:
    """An in-process plugin: a module object named ``name`` holding hook implementations."""
    module = types.ModuleType(name)
    for hook_name, fn in hooks.items():
        setattr(module, hook_name, fn)
    return module


def cost_term_class(term_name: str) -> type[CostTerm]:
    @dataclass(frozen=True)
    class ZeroCost(CostTerm):
        """Costs nothing."""

        name = term_name

        def cost(self, context):
            return context.candidates[:, 0] * 0.0

    return ZeroCost


def registering(*classes: type) -> object:
    @navkit.hookimpl
    def register_cost_terms():
        return list(classes)

    return register_cost_terms


# --- a minimal installed third-party distribution (for the external-plugin switches) ----

EXTERNAL_SOURCE = '''
from dataclasses import dataclass
import navkit
from navkit.plugin.components import CostTerm


@dataclass(frozen=True)
class ExternalZero(CostTerm):
    """A third-party cost term that costs nothing."""

    name = "external_zero"

    def cost(self, context):
        return context.candidates[:, 0] * 0.0


@navkit.hookimpl
def register_cost_terms():
    return [ExternalZero]
'''


@pytest.fixture
def external_distribution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """Installs (on sys.path) distribution 'navkit-external-zero' with one `navkit` entry point."""
    module_name = "navkit_external_zero_plugin"
    install_distribution(
        tmp_path,
        "navkit-external-zero",
        "1.2.3",
        {"external_zero": module_name},
        {f"{module_name}.py": EXTERNAL_SOURCE},
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    yield "external_zero"
    sys.modules.pop(module_name, None)


# --- built-ins --------------------------------------------------------------------------


@pytest.mark.parametrize("kind", sorted(BUILTINS))
def test_registry_lists_every_builtin_of_each_kind(registry: navkit.ComponentRegistry, kind: str) -> None:
    assert BUILTINS[kind] <= set(registry.names(kind))


def test_builtins_are_attributed_to_the_navkit_distribution_and_version(registry: navkit.ComponentRegistry) -> None:
    # The built-ins come from navkit's own entry points: distribution "navkit <its version>".
    expected = f"navkit {navkit.__version__}"
    found = {(kind, name): registry.get(kind, name).distribution for kind, names in BUILTINS.items() for name in names}
    assert found == {key: expected for key in found}


def test_builtins_are_defined_in_the_navkit_builtins_package(registry: navkit.ComponentRegistry) -> None:
    # pyproject.toml packages plugins/ as navkit_builtins; the built-ins are its classes.
    modules = {registry.get(kind, name).module for kind, names in BUILTINS.items() for name in names}
    assert all(m.startswith("navkit_builtins.") for m in modules), modules


# --- registration errors ------------------------------------------------------------------


def test_two_plugins_registering_one_cost_term_name_is_an_error_naming_both() -> None:
    first = plugin_module("alpha_plugin", register_cost_terms=registering(cost_term_class("shared_name")))
    second = plugin_module("beta_plugin", register_cost_terms=registering(cost_term_class("shared_name")))
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[first, second])
    message = str(info.value)
    assert "'shared_name'" in message and "'alpha_plugin'" in message and "'beta_plugin'" in message


def test_plugin_reusing_a_builtin_cost_term_name_is_an_error_naming_the_builtin_plugin() -> None:
    intruder = plugin_module("intruder_plugin", register_cost_terms=registering(cost_term_class("heading")))
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[intruder])
    message = str(info.value)
    # "heading" is registered by the built-in entry point navkit.cost_terms (pyproject.toml).
    assert "'heading'" in message and "'navkit.cost_terms'" in message and "'intruder_plugin'" in message


def test_registration_hook_that_raises_is_reported_with_the_plugin_name() -> None:
    @navkit.hookimpl
    def register_cost_terms():
        raise RuntimeError("database unreachable")

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("flaky_plugin", register_cost_terms=register_cost_terms)])
    message = str(info.value)
    assert "'flaky_plugin'" in message and "register_cost_terms" in message and "database unreachable" in message


def test_registration_hook_that_raises_chains_the_original_exception() -> None:
    @navkit.hookimpl
    def register_cost_terms():
        raise RuntimeError("database unreachable")

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("flaky_plugin", register_cost_terms=register_cost_terms)])
    assert isinstance(info.value.__cause__, RuntimeError)


def test_hookimpl_with_misspelled_hook_name_is_an_error_naming_the_plugin() -> None:
    @navkit.hookimpl
    def register_cost_term():  # missing the final "s": no such hook spec
        return []

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("typo_plugin", register_cost_term=register_cost_term)])
    message = str(info.value)
    assert message.startswith("plugin 'typo_plugin' (typo_plugin): register_cost_term is marked @navkit.hookimpl")


def test_a_misspelt_hook_name_gets_the_closest_hook_and_the_list_of_hooks() -> None:
    @navkit.hookimpl
    def register_cost_term():  # one letter from register_cost_terms
        return []

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("typo_plugin", register_cost_term=register_cost_term)])
    message = str(info.value)
    assert "is not a navkit hook; did you mean 'register_cost_terms'?" in message
    # hookspecs.py declares nine registration hooks (register_planners the old spelling) and three lifecycle ones.
    assert message.endswith(
        "navkit's hooks: episode_end, episode_start, register_constraints, register_cost_terms, "
        "register_motion_models, register_planners, register_predictors, register_scenarios, register_selectors, "
        "register_sensors, register_trajectory_generators, tick"
    )
    assert "unknown hook" not in message and "<module" not in message  # pluggy's wording, naming an object


def test_a_marked_function_near_no_hook_name_gets_the_list_alone() -> None:
    @navkit.hookimpl
    def blink():
        return None

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("odd_plugin", blink=blink)])
    message = str(info.value)
    assert "blink is marked @navkit.hookimpl but is not a navkit hook; navkit's hooks: episode_end," in message
    assert "did you mean" not in message


def test_hook_functions_without_the_marker_ask_for_it() -> None:
    def register_cost_terms():  # @navkit.hookimpl forgotten: pluggy passes over it in silence
        return [cost_term_class("forgotten")]

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("forgetful_plugin", register_cost_terms=register_cost_terms)])
    assert str(info.value) == (
        "plugin 'forgetful_plugin' (forgetful_plugin): no function is marked as a hook, so navkit never calls "
        "register_cost_terms; did you mean to mark it with @navkit.hookimpl?"
    )


def test_several_unmarked_hook_functions_are_named_together_and_a_misspelt_one_gets_its_hook() -> None:
    def register_constraints():
        return []

    def register_cost_term():
        return []

    plugin = plugin_module(
        "forgetful_plugin", register_constraints=register_constraints, register_cost_term=register_cost_term
    )
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin])
    message = str(info.value)
    assert "never calls register_constraints, register_cost_term; did you mean to mark them with @navkit.hookimpl?" in (
        message
    )
    assert message.endswith("(register_cost_term is not a hook name either; did you mean 'register_cost_terms'?)")


def test_an_observer_without_the_marker_asks_for_it() -> None:
    class Observer:
        def tick(self, now_s, state, decision):  # a lifecycle hook's name, unmarked
            pass

    with pytest.raises(navkit.PluginError, match="never calls tick; did you mean to mark it with @navkit.hookimpl"):
        navkit.load_plugins(plugins=[Observer()])


def test_a_plugin_marking_its_hooks_may_keep_unmarked_helpers_named_register() -> None:
    def register_defaults():  # a helper of the plugin's own, not a hook
        return []

    plugin = plugin_module(
        "tidy_plugin", register_cost_terms=registering(cost_term_class("tidy")), register_defaults=register_defaults
    )
    assert "tidy" in navkit.load_plugins(plugins=[plugin]).registry.names("cost_term")


def test_a_hook_function_left_unmarked_beside_marked_ones_asks_for_the_marker() -> None:
    def register_predictors():  # @navkit.hookimpl forgotten here only
        return []

    plugin = plugin_module(
        "half_plugin", register_cost_terms=registering(cost_term_class("half")), register_predictors=register_predictors
    )
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin])
    assert str(info.value) == (
        "plugin 'half_plugin' (half_plugin): register_predictors is named for a hook but not marked, so navkit never "
        "calls register_predictors; did you mean to mark it with @navkit.hookimpl?"
    )


def test_hookimpl_with_arguments_its_spec_does_not_offer_is_an_error_naming_the_plugin() -> None:
    @navkit.hookimpl
    def register_cost_terms(config):  # the spec takes no arguments
        return []

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("greedy_plugin", register_cost_terms=register_cost_terms)])
    assert "'greedy_plugin'" in str(info.value)


def test_registration_returning_a_class_that_is_not_a_component_is_an_error() -> None:
    class NotACostTerm:
        name = "impostor"

        def cost(self, context):
            return context.candidates[:, 0]

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("impostor_plugin", register_cost_terms=registering(NotACostTerm))])
    message = str(info.value)
    assert "'impostor_plugin'" in message and "CostTerm" in message


def test_registration_returning_an_abstract_component_is_an_error_naming_the_missing_method() -> None:
    class Unfinished(CostTerm):  # no cost(): still abstract
        name = "unfinished"

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("unfinished_plugin", register_cost_terms=registering(Unfinished))])
    message = str(info.value)
    assert "'unfinished_plugin'" in message and "cost" in message


def test_registration_returning_a_non_list_is_an_error() -> None:
    @navkit.hookimpl
    def register_cost_terms():
        return "heading"

    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins(plugins=[plugin_module("stringly_plugin", register_cost_terms=register_cost_terms)])
    assert "'stringly_plugin'" in str(info.value)


def test_in_process_plugin_component_is_attributed_to_its_plugin_and_no_distribution() -> None:
    plugin = plugin_module("local_plugin", register_cost_terms=registering(cost_term_class("local_zero")))
    info = navkit.load_plugins(plugins=[plugin]).registry.get("cost_term", "local_zero")
    assert (info.plugin, info.distribution) == ("local_plugin", None)


def test_each_load_builds_a_fresh_manager_so_in_process_plugins_do_not_leak() -> None:
    plugin = plugin_module("once_plugin", register_cost_terms=registering(cost_term_class("once_only")))
    navkit.load_plugins(plugins=[plugin])
    assert "once_only" not in navkit.load_plugins().registry.names("cost_term")


def test_the_same_in_process_plugin_can_be_loaded_twice_in_separate_loads() -> None:
    # Were the manager shared, the second registration would clash with the first.
    plugin = plugin_module("twice_plugin", register_cost_terms=registering(cost_term_class("twice")))
    navkit.load_plugins(plugins=[plugin])
    assert "twice" in navkit.load_plugins(plugins=[plugin]).registry.names("cost_term")


# --- lifecycle hooks --------------------------------------------------------------------


Recorder = LifecycleRecorder


def test_lifecycle_hooks_reach_an_observer_with_their_arguments() -> None:
    recorder = Recorder()
    plugins = navkit.load_plugins(plugins=[recorder])
    state = navkit.RobotState(0.0, 0.0, 0.0)
    decision = object()  # observers receive the decision as given; its type is not their business here
    plugins.episode_start(scenario="case_ii", planner="enhanced", seed=7)
    plugins.tick(now_s=0.1, state=state, decision=decision)
    plugins.episode_end(scenario="case_ii", planner="enhanced", seed=7, outcome="goal")
    assert recorder.calls == [
        ("episode_start", {"scenario": "case_ii", "planner": "enhanced", "seed": 7}),
        ("tick", {"now_s": 0.1, "state": state, "decision": decision}),
        ("episode_end", {"scenario": "case_ii", "planner": "enhanced", "seed": 7, "outcome": "goal"}),
    ]


def test_lifecycle_hook_implementation_may_accept_fewer_arguments_than_its_spec() -> None:
    outcomes: list[str] = []

    @navkit.hookimpl
    def episode_end(outcome):
        outcomes.append(outcome)

    @navkit.hookimpl
    def tick():
        outcomes.append("tick")

    plugins = navkit.load_plugins(plugins=[plugin_module("terse_observer", episode_end=episode_end, tick=tick)])
    plugins.tick(now_s=0.0, state=navkit.RobotState(0.0, 0.0, 0.0), decision=None)
    plugins.episode_end(scenario="s", planner="p", seed=1, outcome="timeout")
    assert outcomes == ["tick", "timeout"]


def test_lifecycle_hooks_reach_every_observer() -> None:
    first, second = Recorder(), Recorder()
    second.__name__ = "second_recorder"  # two instances of one class need distinct plugin names
    plugins = navkit.load_plugins(plugins=[first, second])
    plugins.episode_start(scenario="s", planner="p", seed=3)
    assert [len(first.calls), len(second.calls)] == [1, 1]


def test_observer_that_raises_is_named_in_the_error() -> None:
    @navkit.hookimpl
    def tick(now_s):
        raise ValueError("disk full")

    plugins = navkit.load_plugins(plugins=[plugin_module("loud_observer", tick=tick)])
    with pytest.raises(navkit.PluginError) as info:
        plugins.tick(now_s=1.0, state=navkit.RobotState(0.0, 0.0, 0.0), decision=None)
    message = str(info.value)
    assert "'loud_observer'" in message and "tick" in message and "disk full" in message


# --- keeping external plugins out ---------------------------------------------------------


def test_external_plugin_loads_by_default(external_distribution: str) -> None:
    # The fixture's distribution is on sys.path and the variable is unset: it loads.
    assert "external_zero" in navkit.load_plugins().registry.names("cost_term")


@pytest.mark.parametrize("value", ["1", "true", "YES", " on "])
def test_disable_env_var_keeps_external_plugins_out(
    external_distribution: str, monkeypatch: pytest.MonkeyPatch, value: str
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, value)
    assert "external_zero" not in navkit.load_plugins().registry.names("cost_term")


def test_disable_env_var_still_loads_every_builtin(external_distribution: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "1")
    registry = navkit.load_plugins().registry
    assert all(BUILTINS[kind] <= set(registry.names(kind)) for kind in BUILTINS)


@pytest.mark.parametrize("value", ["0", "false", "no", "off", ""])
def test_falsy_env_var_values_let_external_plugins_load(
    external_distribution: str, monkeypatch: pytest.MonkeyPatch, value: str
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, value)
    assert "external_zero" in navkit.load_plugins().registry.names("cost_term")


def test_load_external_false_keeps_external_plugins_out_whatever_the_env_var(
    external_distribution: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "0")
    registry = navkit.load_plugins(load_external=False).registry
    assert "external_zero" not in registry.names("cost_term")


def test_load_external_false_still_loads_every_builtin(external_distribution: str) -> None:
    registry = navkit.load_plugins(load_external=False).registry
    assert all(BUILTINS[kind] <= set(registry.names(kind)) for kind in BUILTINS)


def test_load_external_true_overrides_the_disable_env_var(
    external_distribution: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "1")
    assert "external_zero" in navkit.load_plugins(load_external=True).registry.names("cost_term")


def test_invalid_env_var_value_is_an_error_listing_the_accepted_values(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "maybe")
    with pytest.raises(navkit.NavkitError) as info:
        navkit.load_plugins()
    message = str(info.value)
    assert DISABLE_EXTERNAL_ENV in message and "'maybe'" in message
    assert all(accepted in message for accepted in ("1", "true", "0", "false"))


# --- a component extending another is not summarised as its base ---------------------------------


@dataclass(frozen=True)
class _SteadyCost(CostTerm):
    """Prefers holding the turn rate. Each candidate pays |omega - omega now|."""

    name = "steady"

    def cost(self, context):
        return abs(context.candidates[:, 1] - context.state.omega)


class _SteadierCost(_SteadyCost):
    name = "steadier"


# A dataclass writes its signature as the docstring; the summary names the nearest base
# with words of its own.
@dataclass(frozen=True)
class _SteadiestCost(_SteadierCost):
    name = "steadiest"


class _OwnWordsCost(_SteadyCost):
    """Prefers holding the turn rate twice as hard."""

    name = "own_words"


@dataclass(frozen=True)
class _UndocumentedCost(CostTerm):
    name = "undocumented"

    def cost(self, context):
        return context.candidates[:, 0] * 0.0


def test_an_extension_without_a_docstring_is_summarised_as_extending_its_base():
    classes = (_SteadyCost, _SteadierCost, _SteadiestCost, _OwnWordsCost, _UndocumentedCost)
    plugin = plugin_module("steady_plugin", register_cost_terms=registering(*classes))
    registry = navkit.load_plugins(plugins=[plugin], load_external=False).registry
    summary = {info.name: info.summary for info in registry if info.plugin == "steady_plugin"}
    assert summary == {
        "steady": "Prefers holding the turn rate.",
        "steadier": "Extends cost term 'steady': Prefers holding the turn rate.",
        "steadiest": "Extends cost term 'steady': Prefers holding the turn rate.",
        "own_words": "Prefers holding the turn rate twice as hard.",
        "undocumented": "",  # not navkit.CostTerm's own docstring
    }
