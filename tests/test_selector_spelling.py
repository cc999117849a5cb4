"""The selection stage is the *selector*; its old spelling, *planner*, is still read.

"Planner" means a local planner (docs/architecture.md, "A word on names"). Up to 0.1 the
selection stage was called the planner: a composition's ``[planner]`` table, the hook
``register_planners``, the class ``navkit.Planner`` and the kind ``"planner"``. Each old
spelling must still give what the new one gives, and a file may not write both.
"""

from __future__ import annotations

import dataclasses
import types
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import composition_from_table, composition_table, load_composition
from navkit.errors import ConfigError
from navkit.experiments.sweep.spec import parse_path
from navkit.plugin.components import KINDS

BODY = """
[predictor]
name = "linear"

[{section}]
name = "dwa"
fallback = "brake"

[[constraints]]
name = "predicted_collision"

[[cost_terms]]
name = "heading"
weight = 1.0
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_planner_table_reads_as_the_selector_table_it_spells(tmp_path, registry):
    old = load_composition(write(tmp_path, "old.toml", BODY.format(section="planner")), registry)
    new = load_composition(write(tmp_path, "new.toml", BODY.format(section="selector")), registry)
    assert (old.selector.kind, old.selector.name, old.selector.params) == ("selector", "dwa", {"fallback": "brake"})
    assert composition_table(old, registry) == composition_table(new, registry)
    assert "planner" not in composition_table(old, registry)  # written back in the new spelling


def test_a_file_that_writes_both_spellings_is_refused_naming_the_file(tmp_path, registry):
    text = BODY.format(section="selector") + '\n[planner]\nname = "mppi"\n'
    path = write(tmp_path, "both.toml", text)
    with pytest.raises(ConfigError) as info:
        load_composition(path, registry)
    message = str(info.value)
    assert str(path) in message and "[planner]" in message and "[selector]" in message
    assert info.value.key_path == "planner"


def test_an_extension_edits_the_bases_selector_through_either_spelling(tmp_path, registry):
    base = load_composition("enhanced", registry)
    assert base.selector.params.get("fallback", "escape") != "brake"  # the edit must change something
    for section in ("planner", "selector"):
        path = write(tmp_path, f"{section}.toml", f'extends = "enhanced"\n[{section}]\nfallback = "brake"\n')
        extended = load_composition(path, registry)
        assert extended.selector.name == base.selector.name == "dwa"
        assert extended.selector.params == {**base.selector.params, "fallback": "brake"}
        assert extended.cost_terms == base.cost_terms


def test_a_message_about_an_old_table_names_the_key_the_file_wrote(tmp_path, registry):
    path = write(tmp_path, "typo.toml", BODY.format(section="planner").replace('name = "dwa"', 'name = "dwx"'))
    with pytest.raises(ConfigError) as info:
        load_composition(path, registry)
    assert info.value.key_path.startswith("planner") and "'dwa'" in str(info.value)


def test_a_table_given_in_python_takes_either_spelling(registry):
    table = {
        "predictor": {"name": "static"},
        "planner": {"name": "dwa", "normalisation": "none"},
        "cost_terms": [{"name": "heading", "weight": 1.0}],
    }
    composition = composition_from_table(table, registry)
    assert (composition.selector.name, composition.selector.params) == ("dwa", {"normalisation": "none"})


@dataclasses.dataclass(frozen=True)
class _FirstRow(navkit.Planner):  # the old class name
    """Commands the first admissible candidate."""

    name = "first_row"

    def select(self, context, evaluation):
        index = int(np.flatnonzero(evaluation.admissible)[0])
        k = len(context.candidates)
        total = np.where(evaluation.admissible, 0.0, np.nan)
        normalised = np.full((len(evaluation.term_names), k), np.nan)
        return navkit.Selection(index, tuple(map(float, context.candidates[index])), False, normalised, total)


def test_a_plugin_of_the_old_spelling_registers_a_selector_that_plans():
    assert navkit.Planner is navkit.Selector and KINDS["selector"] is navkit.Selector
    module = types.ModuleType("plugin_old_spelling")
    module.register_planners = navkit.hookimpl(lambda: [_FirstRow])
    registry = navkit.load_plugins(plugins=[module], load_external=False).registry
    info = registry.get("selector", "first_row")
    assert (info.kind, info.plugin) == ("selector", "plugin_old_spelling")
    assert registry.get("planner", "first_row") is info  # the old kind name, read as the new
    assert "first_row" in registry.names("planner") == registry.names("selector")

    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "first_row"},
        "cost_terms": [{"name": "heading", "weight": 1.0}],
    }
    planner = navkit.build_local_planner(composition_from_table(table, registry), registry=registry)
    decision = planner.plan(navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.ObstacleObservations.empty(0.0))
    # nothing in the way, so every candidate is admissible and the first row is chosen
    assert decision.index == 0 and not decision.braking
    assert decision.command == tuple(decision.explanation.candidates[0])


def test_a_sweep_path_of_the_old_spelling_reaches_the_selector_table():
    assert parse_path("planner.fallback") == parse_path("selector.fallback") == ["selector", "fallback"]
    assert parse_path("obstacles[0].motion.speed_m_s")[0] == "obstacles"  # other first keys untouched
