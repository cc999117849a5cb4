"""Compositions that extend others (``extends = ...``), and ``navkit show`` printing a
preset or scenario whole, as TOML that loads back to the same thing."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

import navkit
from navkit.assembly.composition import (
    composition_from_table,
    load_composition,
    preset_names,
    read_composition,
)
from navkit.cli.main import main
from navkit.errors import ConfigError
from navkit.local_planner import LocalPlanner
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario, scenario_from_table, scenario_names, scenario_table


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


def terms(composition: navkit.PlannerComposition) -> list[tuple[str, str, float | None, dict]]:
    return [(s.label, s.name, s.weight, dict(s.params)) for s in composition.cost_terms]


@pytest.fixture
def enhanced(registry: navkit.ComponentRegistry) -> navkit.PlannerComposition:
    return load_composition("enhanced", registry)


# --- the rules ----------------------------------------------------------------------------------


def test_three_lines_append_a_term_and_keep_everything_else(tmp_path, registry, enhanced):
    path = write(tmp_path, "faster.toml", 'extends = "enhanced"\n[cost_terms.velocity]\nweight = 0.2\n')
    extended = load_composition(path, registry)
    assert terms(extended) == terms(enhanced) + [("velocity", "velocity", 0.2, {})]
    for part in ("trajectories", "rollout", "predictor", "selector", "constraints"):
        assert getattr(extended, part) == getattr(enhanced, part), part
    assert extended.description == "Extends enhanced, changing cost_terms.velocity"


def test_an_item_named_by_its_label_is_edited_in_place(tmp_path, registry, enhanced):
    path = write(
        tmp_path,
        "x.toml",
        'extends = "enhanced"\n[cost_terms.heading]\nweight = 0.3\n[cost_terms.clearance]\ngain = 2.0\n',
    )
    extended = load_composition(path, registry)
    expected = [
        (
            label,
            name,
            0.3 if label == "heading" else weight,
            {**params, "gain": 2.0} if label == "clearance" else params,
        )
        for label, name, weight, params in terms(enhanced)
    ]
    assert terms(extended) == expected


def test_a_labelled_item_of_a_base_file_is_found_by_its_label(tmp_path, registry):
    write(
        tmp_path,
        "base.toml",
        """
[predictor]
name = "static"
[selector]
name = "dwa"
[[cost_terms]]
name = "clearance"
label = "near"
weight = 1.0
gain = 3.0
[[cost_terms]]
name = "clearance"
label = "far"
weight = 1.0
gain = 1.0
""",
    )
    path = write(tmp_path, "x.toml", 'extends = "base.toml"\n[cost_terms.far]\nweight = 0.25\n')
    assert terms(load_composition(path, registry)) == [
        ("near", "clearance", 1.0, {"gain": 3.0}),
        ("far", "clearance", 0.25, {"gain": 1.0}),
    ]


def test_remove_drops_an_item_and_an_array_replaces_the_list(tmp_path, registry, enhanced):
    dropped = load_composition(
        write(tmp_path, "a.toml", 'extends = "enhanced"\n[cost_terms.count]\nremove = true\n'), registry
    )
    assert [t[0] for t in terms(dropped)] == [t[0] for t in terms(enhanced) if t[0] != "count"]
    replaced = load_composition(
        write(
            tmp_path,
            "b.toml",
            """extends = "enhanced"
[[cost_terms]]
name = "heading"
weight = 1.0
""",
        ),
        registry,
    )
    assert terms(replaced) == [("heading", "heading", 1.0, {})]
    assert replaced.constraints == enhanced.constraints


def test_naming_another_component_replaces_the_table_but_keeps_the_time_axis(tmp_path, registry):
    write(
        tmp_path,
        "base.toml",
        """
[trajectories]
name = "dwa_grid"
horizon_s = 3.0
step_s = 0.2
linear_samples = 5
[predictor]
name = "kalman"
dynamics = "constant_acceleration"
[selector]
name = "dwa"
[[cost_terms]]
name = "heading"
weight = 1.0
""",
    )
    path = write(
        tmp_path,
        "x.toml",
        """extends = "base.toml"
[predictor]
name = "linear"
[trajectories]
name = "dwa_resolution"
""",
    )
    extended = load_composition(path, registry)
    # 'dynamics' and 'linear_samples' belonged to the old components; merged, they would be unknown keys.
    assert (extended.predictor.name, dict(extended.predictor.params)) == ("linear", {})
    assert (extended.trajectories.name, dict(extended.trajectories.params)) == ("dwa_resolution", {})
    assert (extended.rollout.horizon_s, extended.rollout.step_s) == (3.0, 0.2)


def test_a_chain_resolves_base_paths_from_each_files_folder(tmp_path, registry, enhanced):
    (tmp_path / "lib").mkdir()
    write(tmp_path / "lib", "slow.toml", 'extends = "enhanced"\n[cost_terms.goal_distance]\nweight = 0.1\n')
    write(
        tmp_path / "lib", "careful.toml", 'extends = "slow.toml"\n[constraints.predicted_collision]\nmargin_m = 0.1\n'
    )
    top = write(tmp_path, "top.toml", 'extends = "lib/careful.toml"\ndescription = "top"\n')
    resolved = read_composition(top)
    assert [p.name for p in resolved.chain] == ["top.toml", "careful.toml", "slow.toml", "enhanced.toml"]
    composition = load_composition(top, registry)
    assert composition.description == "top"
    assert dict(composition.constraints[0].params)["margin_m"] == 0.1
    assert [t[2] for t in terms(composition)] == [0.1 if t[0] == "goal_distance" else t[2] for t in terms(enhanced)]


# --- errors ---------------------------------------------------------------------------------------


def error(path: Path, registry) -> ConfigError:
    with pytest.raises(ConfigError) as caught:
        load_composition(path, registry)
    return caught.value


def test_a_loop_is_an_error_naming_the_files(tmp_path, registry):
    write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    b = write(tmp_path, "b.toml", 'extends = "a.toml"\n')
    exc = error(b, registry)
    assert (exc.source, exc.key_path) == (str(tmp_path / "a.toml"), "extends")
    assert "a loop of extensions" in exc.problem and "b.toml extends" in exc.problem and "a.toml extends" in exc.problem
    itself = write(tmp_path, "self.toml", 'extends = "self.toml"\n')
    assert "a loop of extensions" in error(itself, registry).problem


def test_a_chain_deeper_than_the_limit_is_refused_at_once_and_one_at_the_limit_loads(tmp_path, registry):
    from navkit.assembly.composition import MAX_EXTENDS_DEPTH

    def chain(folder, files):
        """files.toml: c0 extends c1 ... the last extends enhanced, each adding nothing."""
        folder.mkdir()
        for i in range(files - 1):
            write(folder, f"c{i}.toml", f'extends = "c{i + 1}.toml"\n')
        write(folder, f"c{files - 1}.toml", 'extends = "enhanced"\n')
        return folder / "c0.toml"

    # MAX_EXTENDS_DEPTH - 1 files, then the preset: the longest chain allowed.
    at_limit = chain(tmp_path / "ok", MAX_EXTENDS_DEPTH - 1)
    assert len(read_composition(at_limit).chain) == MAX_EXTENDS_DEPTH
    assert load_composition(at_limit, registry).name == "c0"
    too_deep = chain(tmp_path / "deep", 1000)  # was a RecursionError after about 45 s
    exc = error(too_deep, registry)
    assert exc.key_path == "extends" and f"more than {MAX_EXTENDS_DEPTH} files" in exc.problem
    one_more = chain(tmp_path / "one_more", MAX_EXTENDS_DEPTH)
    assert f"more than {MAX_EXTENDS_DEPTH} files" in error(one_more, registry).problem
    assert str(too_deep) in exc.problem


def test_an_unknown_base_lists_the_presets(tmp_path, registry):
    exc = error(write(tmp_path, "x.toml", 'extends = "enhancd"\n'), registry)
    assert exc.key_path == "extends" and "did you mean 'enhanced'" in exc.problem
    assert all(name in exc.problem for name in preset_names())
    missing = error(write(tmp_path, "y.toml", 'extends = "nowhere/base.toml"\n'), registry)
    assert missing.key_path == "extends" and "no composition file" in missing.problem


def test_an_unknown_label_names_the_extension_the_key_and_the_base_items(tmp_path, registry):
    path = write(tmp_path, "x.toml", 'extends = "enhanced"\n[cost_terms.headng]\nweight = 0.3\n')
    exc = error(path, registry)
    assert (exc.source, exc.key_path) == (str(path), "cost_terms.headng.name")
    assert "did you mean 'heading'" in exc.problem and "no item of enhanced is labelled 'headng'" in exc.problem


def test_a_bad_value_in_an_extension_is_blamed_on_the_extension(tmp_path, registry):
    path = write(tmp_path, "x.toml", 'extends = "enhanced"\n[cost_terms.heading]\nweight = -1\n')
    exc = error(path, registry)
    assert (exc.source, exc.key_path) == (str(path), "cost_terms.heading.weight")


@pytest.mark.parametrize(
    "text, key_path, words",
    [
        (
            'extends = "enhanced"\n[cost_terms.count]\nremove = true\nweight = 1.0\n',
            "cost_terms.count",
            "takes no other key",
        ),
        (
            'extends = "enhanced"\n[cost_terms.nothing]\nremove = true\n',
            "cost_terms.nothing",
            "no item labelled 'nothing' to remove",
        ),
        (
            'extends = "enhanced"\n[cost_terms.heading]\nlabel = "h"\n',
            "cost_terms.heading.label",
            "remove it and add it under the new label",
        ),
        ('extends = "enhanced"\ncost_terms = 3\n', "cost_terms", "expected [cost_terms.LABEL] tables"),
        ("extends = 3\n", "extends", "expected a preset name or the path"),
        ('extends = "enhanced"\n[windw]\n', "windw", "unknown section"),
    ],
)
def test_malformed_extensions_are_clear_errors(tmp_path, registry, text, key_path, words):
    exc = error(write(tmp_path, "x.toml", text), registry)
    assert exc.key_path == key_path and words in exc.problem, str(exc)


def test_a_table_with_extends_is_refused_where_no_file_can_resolve_it(registry):
    with pytest.raises(ConfigError, match="cannot extend"):
        composition_from_table({"extends": "enhanced"}, registry)


# --- navkit show --------------------------------------------------------------------------------


def built(spec, registry):
    """The component a spec builds (as navkit builds it, values converted to their declared
    types): what decides behaviour, whatever defaults were written out."""
    return navkit.assembly.parameters.build(
        registry.get(spec.kind, spec.name).target, spec.params, "test", spec.key_path
    )


def same_planner(a: navkit.PlannerComposition, b: navkit.PlannerComposition, registry) -> None:
    assert a.rollout == b.rollout and a.description == b.description
    for part in ("trajectories", "predictor", "selector"):
        assert built(getattr(a, part), registry) == built(getattr(b, part), registry), part
    for x, y in zip(a.constraints + a.cost_terms, b.constraints + b.cost_terms, strict=True):
        assert (x.kind, x.label, x.weight, x.span_floor, built(x, registry)) == (
            y.kind,
            y.label,
            y.weight,
            y.span_floor,
            built(y, registry),
        )


def shown(capsys, *args: str) -> str:
    assert main(["show", *args, "--no-external-plugins"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("preset", preset_names())
def test_show_preset_prints_toml_that_loads_back_to_the_same_planner(preset, capsys, tmp_path, registry):
    text = shown(capsys, "preset", preset)
    back = load_composition(write(tmp_path, "shown.toml", text), registry)
    same_planner(back, load_composition(preset, registry), registry)
    # every parameter is written out: each table has every field of its component
    table = tomllib.loads(text)
    assert set(table["predictor"]) == {
        "name",
        *navkit.assembly.parameters.parameters_of(registry.get("predictor", back.predictor.name).target),
    }


def test_show_preset_of_an_extension_is_the_resolved_whole(capsys, tmp_path, registry):
    path = write(tmp_path, "faster.toml", 'extends = "enhanced"\n[cost_terms.velocity]\nweight = 0.2\n')
    text = shown(capsys, "preset", str(path))
    assert text.startswith(f"# {path} extends ") and "extends =" not in text
    back = load_composition(write(tmp_path, "shown.toml", text), registry)
    same_planner(back, load_composition(path, registry), registry)
    scenario = load_scenario("head_on", registry)
    planners = [
        LocalPlanner(c, registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry)
        for c in (back, load_composition(path, registry))
    ]
    runs = [run_episode(scenario, planner, registry, seed=3, record=False) for planner in planners]
    assert runs[0].metrics == runs[1].metrics


def test_show_an_unknown_preset_is_one_line_listing_the_presets(capsys):
    assert main(["show", "preset", "enhancd"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "did you mean 'enhanced'" in err and "conventional" in err


def canonical(scenario: navkit.Scenario, registry) -> navkit.Scenario:
    """The scenario with each component spec replaced by the component it builds."""
    groups = tuple(dataclasses.replace(g, motion=built(g.motion, registry)) for g in scenario.obstacles)
    return dataclasses.replace(
        scenario, source="", obstacles=groups, sensors=tuple(built(s, registry) for s in scenario.sensors)
    )


@pytest.mark.parametrize("name", scenario_names(navkit.load_plugins(load_external=False).registry))
def test_show_scenario_prints_toml_that_loads_back_to_the_same_scenario(name, capsys, registry):
    text = shown(capsys, "scenario", name)
    original = load_scenario(name, registry)
    back = scenario_from_table(tomllib.loads(text), registry, source="shown")
    assert canonical(back, registry) == canonical(original, registry)
    assert scenario_table(back, registry) == scenario_table(original, registry)


def test_the_shown_scenario_writes_every_robot_limit(capsys, registry):
    table = tomllib.loads(shown(capsys, "scenario", "case_i1"))
    assert set(table["robot"]) >= {
        f.name for f in dataclasses.fields(navkit.RobotLimits) if f.name != "safety_distance_m"
    }


# --- an extension's description ---------------------------------------------------------------


def test_an_extension_without_a_description_says_what_it_extends_and_changes(tmp_path, registry, enhanced):
    path = write(
        tmp_path,
        "steady.toml",
        'extends = "enhanced"\n[predictor]\nname = "kalman"\n[cost_terms.heading]\nweight = 0.3\n'
        "[cost_terms.velocity]\nweight = 0.2\n",
    )
    extended = load_composition(path, registry)
    assert "Hahn" in enhanced.description  # the base's words, which must not describe the extension
    assert extended.description == "Extends enhanced, changing predictor, cost_terms.heading, cost_terms.velocity"


def test_an_extension_of_an_extension_names_its_own_base_as_written(tmp_path, registry):
    (tmp_path / "lib").mkdir()
    write(
        tmp_path / "lib",
        "careful.toml",
        'extends = "enhanced"\ndescription = "careful"\n[cost_terms.velocity]\nweight = 0.2\n',
    )
    top = write(tmp_path, "top.toml", 'extends = "lib/careful.toml"\n[[cost_terms]]\nname = "heading"\nweight = 1.0\n')
    assert load_composition(top, registry).description == "Extends lib/careful.toml, changing cost_terms"


def test_an_extension_that_changes_nothing_says_so(tmp_path, registry):
    path = write(tmp_path, "same.toml", 'extends = "enhanced"\n')
    assert load_composition(path, registry).description == "Extends enhanced, changing nothing"


def test_an_extensions_own_description_is_kept(tmp_path, registry):
    path = write(
        tmp_path, "own.toml", 'extends = "enhanced"\ndescription = "mine"\n[cost_terms.velocity]\nweight = 0.2\n'
    )
    assert load_composition(path, registry).description == "mine"
