"""A third-party plugin package, installed the way pip would leave it (a package plus its
.dist-info folder on sys.path), found through the real importlib.metadata discovery."""

from __future__ import annotations

import importlib.resources
import sys
from pathlib import Path

import pytest

import navkit
from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
from navkit.testing import install_distribution

DIST_NAME = "navkit-leftturn"
DIST_VERSION = "0.3.0"
ENTRY_POINT = "leftturn"
MODULE = "navkit_leftturn_plugin"

LEFT_TURN_SOURCE = '''
"""A third-party navkit plugin: a cost term that prefers turning left."""

from dataclasses import dataclass

import navkit
from navkit.plugin.components import CostTerm


@dataclass(frozen=True)
class LeftTurnCost(CostTerm):
    """Prefers turning left: cost -omega [rad/s]."""

    name = "left_turn"
    unit = "rad/s"

    def cost(self, context):
        return -context.candidates[:, 1]


@navkit.hookimpl
def register_cost_terms():
    return [LeftTurnCost]
'''


@pytest.fixture
def left_turn_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The left-turn plugin installed in tmp_path and put on sys.path."""
    site = tmp_path / "site"
    site.mkdir()
    install_distribution(site, DIST_NAME, DIST_VERSION, {ENTRY_POINT: MODULE}, {f"{MODULE}.py": LEFT_TURN_SOURCE})
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    yield site
    sys.modules.pop(MODULE, None)


@pytest.fixture
def left_turn_composition(tmp_path: Path) -> Path:
    """The enhanced preset plus the left-turn term, as a TOML file in tmp_path."""
    enhanced = (importlib.resources.files("navkit.assembly.presets") / "enhanced.toml").read_text()
    path = tmp_path / "enhanced_left.toml"
    path.write_text(enhanced + '\n[[cost_terms]]\nname = "left_turn"\nweight = 2.0\n')
    return path


def open_field_tick(planner: navkit.LocalPlanner) -> navkit.Decision:
    """At rest at the origin facing +x, goal straight ahead at (5, 0), no obstacles."""
    return planner.plan(
        navkit.RobotState(0.0, 0.0, 0.0), goal=(5.0, 0.0), obstacles=navkit.ObstacleObservations.empty(0.0)
    )


def test_third_party_cost_term_is_discovered_through_its_entry_point(left_turn_plugin: Path) -> None:
    assert "left_turn" in navkit.load_plugins().registry.names("cost_term")


def test_third_party_cost_term_is_attributed_to_its_distribution(left_turn_plugin: Path) -> None:
    info = navkit.load_plugins().registry.get("cost_term", "left_turn")
    # "name version" from the METADATA the fixture wrote.
    assert info.distribution == f"{DIST_NAME} {DIST_VERSION}"


def test_third_party_cost_term_is_attributed_to_its_entry_point_and_module(left_turn_plugin: Path) -> None:
    info = navkit.load_plugins().registry.get("cost_term", "left_turn")
    assert (info.plugin, info.module) == (ENTRY_POINT, MODULE)


def test_third_party_plugin_does_not_change_the_builtins_attribution(left_turn_plugin: Path) -> None:
    info = navkit.load_plugins().registry.get("cost_term", "heading")
    assert info.distribution == f"navkit {navkit.__version__}"


def test_composition_file_using_the_third_party_term_loads(left_turn_plugin: Path, left_turn_composition: Path) -> None:
    composition = navkit.load_composition(left_turn_composition, navkit.load_plugins().registry)
    # The enhanced preset's six terms, then the one appended.
    assert [t.name for t in composition.cost_terms] == [
        "heading",
        "goal_distance",
        "clearance",
        "future_clearance",
        "risk",
        "count",
        "left_turn",
    ]


def test_enhanced_preset_goes_straight_in_an_open_field(left_turn_plugin: Path) -> None:
    # Reference for the next test: goal straight ahead, nothing around: omega = 0 has zero
    # heading error and the least goal distance, so the enhanced planner keeps omega = 0.
    decision = open_field_tick(navkit.build_local_planner("enhanced", registry=navkit.load_plugins().registry))
    assert decision.command[1] == pytest.approx(0.0, abs=1e-12)


def test_third_party_left_turn_term_turns_the_decision_left(
    left_turn_plugin: Path, left_turn_composition: Path
) -> None:
    # Its cost -omega is least for the largest omega: with weight 2.0 against the heading
    # term's 0.5, turning left (omega > 0) beats the straight-ahead choice of the preset.
    planner = navkit.build_local_planner(left_turn_composition, registry=navkit.load_plugins().registry)
    assert open_field_tick(planner).command[1] > 0.0


def test_third_party_term_shows_in_the_tick_explanation(left_turn_plugin: Path, left_turn_composition: Path) -> None:
    planner = navkit.build_local_planner(left_turn_composition, registry=navkit.load_plugins().registry)
    explanation = open_field_tick(planner).explanation
    # Its raw cost is -omega of each candidate, as the plugin computes it.
    assert explanation.raw("left_turn").tolist() == (-explanation.candidates[:, 1]).tolist()


def test_third_party_plugin_is_absent_when_external_plugins_are_disabled(
    left_turn_plugin: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "1")
    assert "left_turn" not in navkit.load_plugins().registry.names("cost_term")


def test_composition_using_a_disabled_plugin_fails_with_the_unknown_name_and_valid_names(
    left_turn_plugin: Path, left_turn_composition: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "1")
    with pytest.raises(navkit.ConfigError) as info:
        navkit.load_composition(left_turn_composition, navkit.load_plugins().registry)
    message = str(info.value)
    # left_turn is the 7th [[cost_terms]] table: index 6.
    assert str(left_turn_composition) in message and "cost_terms[6].name" in message and "'left_turn'" in message
    assert "valid names:" in message and all(n in message for n in ("heading", "goal_distance", "clearance", "risk"))


def test_plugin_failing_to_import_is_reported_with_its_entry_point_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    install_distribution(
        tmp_path,
        "navkit-broken",
        "0.0.1",
        {"broken_plugin": "navkit_broken_plugin"},
        {"navkit_broken_plugin.py": 'raise ImportError("needs libfoo, which is not installed")\n'},
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins()
    assert str(info.value).startswith('Error importing plugin "broken_plugin"')
    assert "needs libfoo" in str(info.value)


def test_plugin_failing_to_import_chains_the_original_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    install_distribution(
        tmp_path,
        "navkit-broken",
        "0.0.1",
        {"broken_plugin": "navkit_broken_plugin2"},
        {"navkit_broken_plugin2.py": 'raise ImportError("needs libfoo, which is not installed")\n'},
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins()
    cause = info.value.__cause__
    assert isinstance(cause, ImportError) and "needs libfoo" in str(cause)


def test_plugin_failing_to_import_is_skipped_when_external_plugins_are_disabled(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Disabled external plugins are never imported, so a broken one cannot break navkit.
    install_distribution(
        tmp_path,
        "navkit-broken",
        "0.0.1",
        {"broken_plugin": "navkit_broken_plugin3"},
        {"navkit_broken_plugin3.py": 'raise ImportError("needs libfoo")\n'},
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "1")
    assert "heading" in navkit.load_plugins().registry.names("cost_term")


def test_entry_point_naming_a_missing_module_is_reported_with_its_entry_point_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    install_distribution(tmp_path, "navkit-ghost", "1.0", {"ghost": "navkit_no_such_module"}, {})
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    with pytest.raises(navkit.PluginError) as info:
        navkit.load_plugins()
    assert str(info.value).startswith('Error importing plugin "ghost"')
    assert isinstance(info.value.__cause__, ModuleNotFoundError)
