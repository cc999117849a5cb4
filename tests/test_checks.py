"""Per-tick checks: light for components that declare they pass the conformance suite,
full for the others, and full for everything under ``NAVKIT_CHECKS=full``.

(This suite runs with NAVKIT_CHECKS=full, set in conftest.py; the tests here that are
about the "declared" mode say so explicitly.)
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import navkit
from navkit.assembly.composition import composition_from_table, preset_names
from navkit.cli.main import main
from navkit.errors import NavkitError, PluginError
from navkit.plugin.contracts import CHECK_MODES, CHECKS_ENV, checked_lightly, checks_mode
from navkit.plugin.explanation import Selection
from navkit_builtins.predictors import StaticPredictor
from navkit_builtins.selectors import DWASelector

#: The kinds the local planner checks every tick.
TICK_KINDS = ("trajectory_generator", "predictor", "constraint", "cost_term", "selector")
#: Presets that plan with navkit's own distances (the agent selectors need extras' simulators).
DISTANCE_PRESETS = tuple(p for p in preset_names() if p not in ("orca", "social_force"))


@dataclasses.dataclass(frozen=True)
class _ChoosesTheInadmissible(DWASelector):
    """Chooses the first inadmissible candidate, when there is one, without a fallback: a
    selector that breaks the contract in a way only the full checks see."""

    name = "chooses_the_inadmissible"

    def select(self, context, evaluation):
        selection = super().select(context, evaluation)
        rejected = np.flatnonzero(~evaluation.admissible)
        if selection.fallback or rejected.size == 0:
            return selection
        row = int(rejected[0])
        command = (float(context.candidates[row, 0]), float(context.candidates[row, 1]))
        return Selection(row, command, False, selection.normalised_costs, selection.total_cost)


@dataclasses.dataclass(frozen=True)
class _TrustedButWrong(_ChoosesTheInadmissible):
    """The same fault, in a class that declares (wrongly) that it passes the suite."""

    name = "trusted_but_wrong"
    per_tick_checks = "light"


def _local_planner(table: dict, *added: tuple[str, type], checks: str | None = None) -> navkit.LocalPlanner:
    """A planner of the composition ``table``, built from navkit's plugins and the test
    plugin's components ``added``, (kind, class) pairs."""
    registry = navkit.ComponentRegistry()
    for info in navkit.load_plugins().registry:
        registry.add(info.kind, info.target, info.plugin, info.distribution)
    for kind, target in added:
        registry.add(kind, target, "test-plugin", None)
    return navkit.LocalPlanner(
        composition_from_table(table, registry), registry, navkit.RobotLimits(), 0.1, checks=checks
    )


def _one_term(predictor: str, selector: str) -> dict:
    """A composition table: ``predictor``, ``selector`` and the velocity term alone."""
    return {
        "predictor": {"name": predictor},
        "selector": {"name": selector},
        "cost_terms": [{"name": "velocity", "weight": 1.0}],
    }


def _planner(selector: str, checks: str | None) -> navkit.LocalPlanner:
    table = {
        "predictor": {"name": "linear"},
        "selector": {"name": selector},
        "constraints": [{"name": "collision"}],
        "cost_terms": [{"name": "heading", "weight": 1.0}, {"name": "velocity", "weight": 1.0}],
    }
    return _local_planner(table, ("selector", _ChoosesTheInadmissible), ("selector", _TrustedButWrong), checks=checks)


def _plan_near_an_obstacle(planner: navkit.LocalPlanner) -> navkit.Decision:
    # An obstacle 1.2 m ahead: the fast straight candidates hit it, the turning ones do not.
    obstacles = navkit.observations([[1.2, 0.0]], 0.25, 0.0)
    return planner.plan(navkit.RobotState(0.0, 0.0, 0.0, 0.5, 0.0), (5.0, 0.0), obstacles)


def test_every_built_in_that_the_tick_checks_declares_light_checks_on_its_own_class():
    registry = navkit.load_plugins().registry
    builtins = [i for i in registry if i.kind in TICK_KINDS and i.module.startswith("navkit_builtins.")]
    assert len(builtins) >= 20
    undeclared = [(i.kind, i.name) for i in builtins if vars(i.target).get("per_tick_checks") != "light"]
    assert undeclared == []


def test_a_third_party_component_is_checked_fully_by_default():
    # Undeclared: the full checks name it, in the default mode too.
    with pytest.raises(
        PluginError, match=r"selector 'chooses_the_inadmissible' \(plugin 'test-plugin'\).*not admissible"
    ):
        _plan_near_an_obstacle(_planner("chooses_the_inadmissible", "declared"))


def test_a_declared_component_is_trusted_in_the_declared_mode_and_checked_under_full():
    # What light checks leave to the conformance suite passes unseen in "declared"...
    decision = _plan_near_an_obstacle(_planner("trusted_but_wrong", "declared"))
    assert not decision.explanation.admissible[decision.index]
    # ...and is caught, naming the component, under --checks full / NAVKIT_CHECKS=full.
    with pytest.raises(PluginError, match=r"selector 'trusted_but_wrong' \(plugin 'test-plugin'\).*not admissible"):
        _plan_near_an_obstacle(_planner("trusted_but_wrong", "full"))


def test_the_environment_variable_turns_full_checks_on(monkeypatch):
    monkeypatch.setenv(CHECKS_ENV, "full")
    assert _planner("trusted_but_wrong", None).checks == "full"
    monkeypatch.setenv(CHECKS_ENV, "declared")
    assert _planner("trusted_but_wrong", None).checks == "declared"
    monkeypatch.delenv(CHECKS_ENV)
    assert checks_mode() == "declared"


def test_a_subclass_of_a_built_in_does_not_inherit_its_declaration():
    assert checked_lightly(DWASelector(), "declared")
    assert not checked_lightly(_ChoosesTheInadmissible(), "declared")
    assert not checked_lightly(DWASelector(), "full")


def test_even_light_checks_keep_the_command_within_its_window():
    @dataclasses.dataclass(frozen=True)
    class _Overshoots(DWASelector):
        name = "overshoots"
        per_tick_checks = "light"

        def select(self, context, evaluation):
            s = super().select(context, evaluation)
            return Selection(s.index, (s.command[0] + 5.0, s.command[1]), False, s.normalised_costs, s.total_cost)

    planner = _local_planner(_one_term("static", "overshoots"), ("selector", _Overshoots), checks="declared")
    with pytest.raises(PluginError, match=r"selector 'overshoots'.*outside the dynamic window"):
        _plan_near_an_obstacle(planner)


@pytest.mark.parametrize("given_mode", ["none", "Full", ""])
def test_an_unknown_mode_is_refused_with_the_valid_ones(given_mode, monkeypatch):
    with pytest.raises(NavkitError, match=rf"checks '{given_mode}' is unknown; valid modes: declared, full"):
        _planner("dwa", given_mode)
    if given_mode:
        monkeypatch.setenv(CHECKS_ENV, given_mode)
        with pytest.raises(NavkitError, match=rf"checks {CHECKS_ENV}='{given_mode}' is unknown; valid modes"):
            _planner("dwa", None)


@dataclasses.dataclass
class _Renumbers(StaticPredictor):
    """Predicts every track under another id: declared light, and still caught."""

    name = "renumbers"
    per_tick_checks = "light"

    def predict(self, times_s):
        prediction = super().predict(times_s)
        return navkit.Prediction(prediction.ids[::-1] + 100, prediction.times_s, prediction.positions)


def test_a_light_predictor_is_still_checked_for_its_track_ids():
    # The tick pairs predictions with tracks by row: ids are checked whatever is declared.
    planner = _local_planner(_one_term("renumbers", "dwa"), ("predictor", _Renumbers), checks="declared")
    obstacles = navkit.observations([[2.0, 0.0], [3.0, 1.0]], 0.25, 0.0)
    with pytest.raises(
        PluginError, match=r"predictor 'renumbers' \(plugin 'test-plugin'\).*predicted ids \[101, 100\]"
    ):
        planner.plan(navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), obstacles)


def test_an_unknown_declaration_is_refused_on_the_class_or_one_it_inherits_from():
    @dataclasses.dataclass(frozen=True)
    class _OddBase(DWASelector):
        name = "odd_base"
        per_tick_checks = "lite"

    @dataclasses.dataclass(frozen=True)
    class _OddChild(_OddBase):
        name = "odd_child"

    for component in (_OddBase(), _OddChild()):
        with pytest.raises(ValueError, match=r"declares per_tick_checks = 'lite'; expected 'full' or 'light'"):
            checked_lightly(component, "declared")


def test_an_unknown_declaration_is_refused_naming_the_component():
    @dataclasses.dataclass(frozen=True)
    class _Odd(DWASelector):
        name = "odd"
        per_tick_checks = "none"

    with pytest.raises(
        PluginError, match=r"selector 'odd' \(plugin 'test-plugin'\) declares per_tick_checks = 'none'; expected"
    ):
        _local_planner(_one_term("static", "odd"), ("selector", _Odd))


@pytest.fixture(scope="module")
def planners_in_both_modes():
    registry = navkit.load_plugins().registry
    return {
        preset: [navkit.build_local_planner(preset, checks=mode, registry=registry) for mode in CHECK_MODES]
        for preset in DISTANCE_PRESETS
    }


@pytest.mark.slow
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 999))
def test_the_check_mode_never_changes_a_decision(planners_in_both_modes, seed):
    # Checks only read: every preset decides the same bits in both modes on random ticks.
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 8))
    positions = rng.uniform(-3.0, 3.0, (n, 2))
    velocities = rng.uniform(-0.8, 0.8, (n, 2))
    state = navkit.RobotState(*map(float, rng.uniform(-1, 1, 2)), float(rng.uniform(-3, 3)), float(rng.uniform(0, 1)))
    for preset, planners in planners_in_both_modes.items():
        decisions = []
        for planner in planners:
            planner.reset(seed)
            planner.plan(state, (4.0, 4.0), navkit.observations(positions - 0.1 * velocities, 0.25, 0.0))
            decisions.append(planner.plan(state, (4.0, 4.0), navkit.observations(positions, 0.25, 0.1), 0.1))
        light, full = decisions
        assert light.command == full.command and light.index == full.index, preset
        np.testing.assert_array_equal(light.explanation.total_cost, full.explanation.total_cost)
        np.testing.assert_array_equal(light.explanation.raw_costs, full.explanation.raw_costs)


def test_the_command_line_sets_the_mode_for_the_command_only(tmp_path, monkeypatch):
    monkeypatch.delenv(CHECKS_ENV, raising=False)
    out = tmp_path / "bench.json"
    argv = ["benchmark", "--presets", "conventional", "--ticks", "2", "--quiet", "--json", str(out)]
    assert main([*argv, "--checks", "full"]) == 0
    import json

    assert json.loads(out.read_text())["checks"] == "full"
    assert CHECKS_ENV not in os.environ  # put back afterwards
    assert main(argv) == 0
    assert json.loads(out.read_text())["checks"] == "declared"
