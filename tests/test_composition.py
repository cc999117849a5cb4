"""Planner compositions from presets and TOML files, and the messages for bad files."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import composition_from_table

BUILTIN_COST_TERMS = ("clearance", "count", "future_clearance", "goal_distance", "heading", "risk", "velocity")


def preset_text(name: str) -> str:
    return (importlib.resources.files("navkit.assembly.presets") / f"{name}.toml").read_text()


def write(tmp_path: Path, text: str, name: str = "planner.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


MINIMAL = """
[predictor]
name = "static"

[selector]
name = "dwa"

[[constraints]]
name = "collision"

[[cost_terms]]
name = "heading"
weight = 1.0
"""


def config_error(tmp_path: Path, registry: navkit.ComponentRegistry, text: str) -> tuple[Path, str]:
    """Load ``text`` as a composition file; return the file and the ConfigError's message."""
    path = write(tmp_path, text)
    with pytest.raises(navkit.ConfigError) as info:
        navkit.load_composition(path, registry)
    return path, str(info.value)


# --- presets and paths --------------------------------------------------------------------


def test_both_presets_are_shipped() -> None:
    assert {"conventional", "enhanced"} <= set(navkit.preset_names())


def test_enhanced_preset_loads_with_the_papers_components(registry: navkit.ComponentRegistry) -> None:
    composition = navkit.load_composition("enhanced", registry)
    # SPEC.md: linear prediction, predicted-collision window, the six terms of Eq. 6.
    assert (
        composition.predictor.name,
        [c.name for c in composition.constraints],
        [t.name for t in composition.cost_terms],
    ) == (
        "linear",
        ["predicted_collision"],
        ["heading", "goal_distance", "clearance", "future_clearance", "risk", "count"],
    )


def test_conventional_preset_loads_with_static_obstacles_and_the_velocity_term(
    registry: navkit.ComponentRegistry,
) -> None:
    composition = navkit.load_composition("conventional", registry)
    # SPEC.md: obstacles assumed static, collision against current positions, velocity term.
    assert (
        composition.predictor.name,
        [c.name for c in composition.constraints],
        [t.name for t in composition.cost_terms],
    ) == (
        "static",
        ["collision"],
        ["heading", "velocity", "clearance"],
    )


def test_toml_path_loads_like_the_preset_it_copies(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    path = write(tmp_path, preset_text("enhanced"), "copy.toml")
    from_path = navkit.load_composition(path, registry)
    from_name = navkit.load_composition("enhanced", registry)
    assert (from_path.cost_terms, from_path.constraints, from_path.predictor) == (
        from_name.cost_terms,
        from_name.constraints,
        from_name.predictor,
    )


def test_toml_path_given_as_a_string_is_read_as_a_path(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    path = write(tmp_path, MINIMAL, "mine.toml")
    assert navkit.load_composition(str(path), registry).name == "mine"


def test_toml_path_works_where_build_local_planner_takes_a_preset_name(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path = write(tmp_path, MINIMAL)
    planner = navkit.build_local_planner(path, registry=registry)
    assert planner.term_names == ("heading",)


def test_composition_records_its_source_file(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    path = write(tmp_path, MINIMAL)
    assert navkit.load_composition(path, registry).source == str(path)


def test_cost_term_parameters_and_weights_are_read(registry: navkit.ComponentRegistry) -> None:
    clearance = navkit.load_composition("enhanced", registry).cost_terms[2]
    # enhanced.toml: [[cost_terms]] name = "clearance", weight = 2.0, gain = 5.0
    assert (clearance.name, clearance.weight, dict(clearance.params)) == ("clearance", 2.0, {"gain": 5.0})


def test_unknown_preset_name_suggests_the_closest_and_lists_the_presets(registry: navkit.ComponentRegistry) -> None:
    with pytest.raises(navkit.ConfigError) as info:
        navkit.load_composition("enhancd", registry)
    message = str(info.value)
    assert "did you mean 'enhanced'?" in message and "conventional" in message and "enhanced" in message


def test_unknown_preset_name_without_a_close_match_still_lists_the_presets(registry: navkit.ComponentRegistry) -> None:
    with pytest.raises(navkit.ConfigError) as info:
        navkit.load_composition("zzz", registry)
    message = str(info.value)
    assert "did you mean" not in message
    assert (
        "presets: " + ", ".join(navkit.preset_names()) in message
        and "conventional" in message
        and "enhanced" in message
    )


def test_missing_file_names_the_file(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    path = tmp_path / "absent.toml"
    with pytest.raises(navkit.ConfigError) as info:
        navkit.load_composition(path, registry)
    assert str(path) in str(info.value) and "no such file" in str(info.value)


# --- component names and parameters ---------------------------------------------------------


def test_unknown_component_name_names_file_key_path_suggestion_and_valid_names(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path, message = config_error(
        tmp_path, registry, preset_text("enhanced").replace('name = "heading"', 'name = "headng"')
    )
    assert str(path) in message and "cost_terms[0].name" in message and "did you mean 'heading'?" in message
    assert all(name in message for name in BUILTIN_COST_TERMS)


def test_unknown_constraint_name_names_its_key_path(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(tmp_path, registry, MINIMAL.replace('name = "collision"', 'name = "colision"'))
    assert (
        "constraints[0].name" in message and "did you mean 'collision'?" in message and "predicted_collision" in message
    )


def test_unknown_predictor_name_names_its_key_path(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(tmp_path, registry, MINIMAL.replace('name = "static"', 'name = "lineer"'))
    assert "predictor.name" in message and "did you mean 'linear'?" in message and "kalman" in message


def test_unknown_parameter_names_file_key_path_and_valid_parameters(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path, message = config_error(tmp_path, registry, preset_text("enhanced").replace("gain = 5.0", "gian = 5.0", 1))
    # The first "gain" in enhanced.toml belongs to clearance, the third [[cost_terms]].
    assert str(path) in message and "cost_terms[2].gian" in message and "did you mean 'gain'?" in message
    # ClearanceCost's fields (plugins/cost_terms.py): gain, distance, steps.
    assert all(p in message for p in ("gain", "distance", "steps"))


def test_wrong_parameter_type_names_key_path_expected_and_found(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path, message = config_error(tmp_path, registry, preset_text("enhanced").replace("gain = 5.0", 'gain = "high"', 1))
    assert (
        str(path) in message
        and "cost_terms[2].gain" in message
        and "expected a number" in message
        and "'high'" in message
    )


def test_wrong_choice_for_a_literal_parameter_lists_the_choices(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    _, message = config_error(
        tmp_path, registry, MINIMAL.replace('name = "dwa"', 'name = "dwa"\nnormalisation = "minmaxx"')
    )
    assert (
        "selector.normalisation" in message and "'minmax'" in message and "'none'" in message and "'minmaxx'" in message
    )


def test_missing_weight_on_a_cost_term_names_its_key_path(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    path, message = config_error(tmp_path, registry, MINIMAL.replace("weight = 1.0\n", ""))
    assert str(path) in message and "cost_terms[0].weight" in message and "missing" in message


def test_weight_on_a_constraint_is_rejected(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(
        tmp_path, registry, MINIMAL.replace('name = "collision"', 'name = "collision"\nweight = 0.5')
    )
    assert "constraints[0].weight" in message and "no weight" in message


def test_negative_weight_is_rejected_showing_the_value(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(tmp_path, registry, MINIMAL.replace("weight = 1.0", "weight = -0.5"))
    assert "cost_terms[0].weight" in message and ">= 0" in message and "-0.5" in message


@pytest.mark.parametrize("weight", ["inf", "nan", '"heavy"', "true"])
def test_non_numeric_or_non_finite_weight_is_rejected(
    tmp_path: Path, registry: navkit.ComponentRegistry, weight: str
) -> None:
    _, message = config_error(tmp_path, registry, MINIMAL.replace("weight = 1.0", f"weight = {weight}"))
    assert "cost_terms[0].weight" in message and "finite number" in message


def test_zero_weight_is_accepted(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    # A weight of 0 switches a term off: the lower bound is inclusive.
    composition = navkit.load_composition(write(tmp_path, MINIMAL.replace("weight = 1.0", "weight = 0")), registry)
    assert composition.cost_terms[0].weight == 0.0


def test_duplicate_cost_term_without_label_is_rejected(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(tmp_path, registry, MINIMAL + '\n[[cost_terms]]\nname = "heading"\nweight = 0.3\n')
    assert "cost_terms[1].name" in message and "cost_terms[0]" in message and "label" in message


def test_duplicate_cost_term_with_a_label_is_accepted(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    text = MINIMAL + '\n[[cost_terms]]\nname = "heading"\nlabel = "heading_again"\nweight = 0.3\n'
    composition = navkit.load_composition(write(tmp_path, text), registry)
    assert [(t.name, t.label, t.weight) for t in composition.cost_terms] == [
        ("heading", "heading", 1.0),
        ("heading", "heading_again", 0.3),
    ]


def test_labelled_duplicate_terms_are_separate_in_the_planner(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    text = MINIMAL + '\n[[cost_terms]]\nname = "heading"\nlabel = "heading_again"\nweight = 0.3\n'
    planner = navkit.build_local_planner(write(tmp_path, text), registry=registry)
    assert planner.term_names == ("heading", "heading_again")


def test_unknown_top_level_section_names_it_and_suggests_the_closest(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path, message = config_error(tmp_path, registry, MINIMAL + '\n[[cost_term]]\nname = "velocity"\nweight = 1.0\n')
    assert str(path) in message and "cost_term" in message and "did you mean 'cost_terms'?" in message


def test_missing_selector_section_is_reported(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    assert '[selector]\nname = "dwa"\n' in MINIMAL
    _, message = config_error(tmp_path, registry, MINIMAL.replace('[selector]\nname = "dwa"\n', ""))
    assert "selector" in message and "missing" in message


def test_composition_without_cost_terms_is_rejected(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    text = MINIMAL.split("[[cost_terms]]")[0]
    _, message = config_error(tmp_path, registry, text)
    assert "cost_terms" in message and "at least one" in message


def test_invalid_toml_syntax_names_the_file(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    path, message = config_error(tmp_path, registry, MINIMAL + "\n[[cost_terms]\nname = \n")
    assert str(path) in message and "not valid TOML" in message


def test_inconsistent_rollout_settings_name_the_section(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    # 2.05 s is not a whole number of 0.1 s steps.
    _, message = config_error(
        tmp_path, registry, '[trajectories]\nname = "dwa_grid"\nhorizon_s = 2.05\nstep_s = 0.1\n' + MINIMAL
    )
    assert "trajectories" in message and "whole number" in message


def test_grid_sample_count_of_wrong_type_names_the_key(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(tmp_path, registry, '[trajectories]\nname = "dwa_grid"\nlinear_samples = 5.5\n' + MINIMAL)
    assert "trajectories.linear_samples" in message and "expected an integer" in message and "5.5" in message


# --- nested tables (risk rules) ---------------------------------------------------------


RISK_CUSTOM = (
    MINIMAL
    + """
[[cost_terms]]
name = "risk"
weight = 0.5
table = "custom"

[[cost_terms.rules]]
max_bearing_rad = 0.5
max_distance_dsafe = 2.0
beta = 1.0

[[cost_terms.rules]]
max_bearing_rad = 0.2
beta = 0.25
"""
)


def test_custom_risk_rules_as_a_list_of_tables_load(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    composition = navkit.load_composition(write(tmp_path, RISK_CUSTOM), registry)
    assert len(composition.cost_terms[1].params["rules"]) == 2


def test_custom_risk_rules_decide_the_risk_cost_of_a_tick(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    planner = navkit.build_local_planner(write(tmp_path, RISK_CUSTOM), registry=registry)
    # At rest at the origin facing +x, the candidate v = 0 ends where it starts. d_safe =
    # 1.5 / 4 = 0.375 m. Obstacle at (0.5, 0): bearing 0, 1.33 d_safe -> first rule, 1.0.
    # At (5, 0): bearing 0, 13.3 d_safe -> second rule, 0.25. At (0, 1): bearing pi/2 -> 0.
    decision = planner.plan(
        navkit.RobotState(0.0, 0.0, 0.0),
        goal=(5.0, 5.0),
        obstacles=navkit.observations([[0.5, 0.0], [5.0, 0.0], [0.0, 1.0]], 0.15, time_s=0.0),
    )
    explanation = decision.explanation
    assert explanation.raw("risk")[explanation.find(0.0, 0.0)] == pytest.approx(1.25)


def test_unknown_key_inside_a_risk_rule_names_its_nested_key_path(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    _, message = config_error(tmp_path, registry, RISK_CUSTOM.replace("max_distance_dsafe = 2.0", "max_distance = 2.0"))
    assert "cost_terms[1].rules[0].max_distance" in message and "did you mean 'max_distance_dsafe'?" in message


def test_custom_risk_table_without_rules_is_rejected(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    text = MINIMAL + '\n[[cost_terms]]\nname = "risk"\nweight = 0.5\ntable = "custom"\n'
    _, message = config_error(tmp_path, registry, text)
    assert "cost_terms[1]" in message and "rules" in message


# --- constructor validation ---------------------------------------------------------------


def test_component_constructor_rejecting_a_value_gives_the_key_path(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path, message = config_error(tmp_path, registry, preset_text("enhanced").replace("gain = 5.0", "gain = -1", 1))
    assert str(path) in message and "cost_terms[2]" in message and "clearance" in message and "gain" in message


def test_component_constructor_error_is_a_config_error_not_a_value_error(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path = write(tmp_path, preset_text("enhanced").replace("gain = 5.0", "gain = -1", 1))
    with pytest.raises(navkit.ConfigError) as info:
        navkit.load_composition(path, registry)
    assert info.value.key_path == "cost_terms[2]"


def test_composition_from_a_dict_is_validated_the_same_way(registry: navkit.ComponentRegistry) -> None:
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": "headng", "weight": 1.0}],
    }
    with pytest.raises(navkit.ConfigError) as info:
        composition_from_table(table, registry)
    assert str(info.value).startswith("<dict>: cost_terms[0].name")


# --- normalisation floors -------------------------------------------------------------------


def test_span_floor_in_a_composition_overrides_the_terms_default(
    tmp_path: Path, registry: navkit.ComponentRegistry
) -> None:
    path = write(tmp_path, MINIMAL + 'span_floor = 0.25\n\n[[cost_terms]]\nname = "clearance"\nweight = 1.0\n')
    planner = navkit.build_local_planner(path, registry=registry)
    # heading given 0.25 in the file; clearance keeps its class default of 1.0.
    np.testing.assert_array_equal(planner.span_floors, [0.25, 1.0])


def test_span_floor_on_a_constraint_is_rejected(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    text = MINIMAL.replace('name = "collision"', 'name = "collision"\nspan_floor = 1.0')
    path, message = config_error(tmp_path, registry, text)
    assert f"{path}: constraints[0].span_floor" in message and "takes no span_floor" in message


def test_negative_span_floor_is_rejected(tmp_path: Path, registry: navkit.ComponentRegistry) -> None:
    _, message = config_error(tmp_path, registry, MINIMAL + "span_floor = -1\n")
    assert "cost_terms[0].span_floor" in message and "expected a finite number >= 0, found -1" in message
