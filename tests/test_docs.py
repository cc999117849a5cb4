"""The documentation says what the code does.

Every hook has a section in docs/hooks.md headed by its exact signature; every parameter
of every built-in component has a row with its default, in docs/configuration.md (and
so have the composition's own sections, the robot's limits and every cost term's span
floor) or, for sensors and motion models, in docs/scenarios.md; docs/scenarios.md has a
row for every key of a scenario file, with its default, and names every shipped
scenario; every default docs/paper-notes.md states is the code's; the example plugin in
docs/examples/ imports, registers and plans; docs/plugin-guide.md has a row for every
keyword of navkit.testing.make_context, with its default; every Python block of the docs runs (the
test_* functions it defines included) and every TOML block parses (compositions and
scenarios are validated); the shipped presets are shown verbatim; docs/formats.md has a
row for every key `navkit predict-eval --json` prints, for every episode field, contact
key and summary key, and names every key of results.json; relative links between the docs
resolve. Sweeps: every TOML block of docs/sweeps.md with an [axes] table is a sweep spec that
validates (every point built); docs/sweeps.md names every key of a spec; docs/formats.md,
"Sweep folders", has a row for every column of the sweep tables, every key of a summary
group and every key of sweep.json.
"""

import dataclasses
import importlib.util
import inspect
import json
import math
import re
import sys
import tomllib
import types
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import navkit
from navkit.assembly.composition import RolloutSettings, composition_from_table, load_composition, preset_names
from navkit.assembly.parameters import parameters_of
from navkit.plugin import hookspecs
from navkit.plugin.markers import PROJECT_NAME
from navkit.sim.scenario import ObstacleGroup, Range, RobotSpec, StaticObject, scenario_from_table

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
EXAMPLES = DOCS / "examples"
EXAMPLE_MODULE = EXAMPLES / "left_turn_plugin.py"
EXAMPLE_COMPOSITION = EXAMPLES / "left_turn.toml"
#: The example plugin package docs/plugin-guide.md walks through (built and tested by test_example_package.py).
EXAMPLE_PACKAGE = EXAMPLES / "navkit-example-plugin"
EXAMPLE_PACKAGE_FILES = (
    "pyproject.toml",
    "src/navkit_example_plugin/cost_terms.py",
    "src/navkit_example_plugin/predictors.py",
    "tests/test_smooth_turning.py",
    "tests/test_damped_velocity.py",
    "enhanced_smooth.toml",
)
DOC_PAGES = (
    "architecture.md",
    "configuration.md",
    "formats.md",
    "hooks.md",
    "paper-notes.md",
    "gym.md",
    "navground.md",
    "planners.md",
    "plugin-guide.md",
    "scenarios.md",
    "sweeps.md",
    "sensitivity.md",
)
#: Kinds of component documented with the scenario file format rather than with compositions.
SCENARIO_KINDS = ("sensor", "motion_model")


# --- reading markdown ------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Section:
    level: int
    heading: str
    body: list[str]  # the lines up to the next heading of the same or a higher level


@dataclasses.dataclass(frozen=True)
class CodeBlock:
    language: str
    text: str
    line: int


def _lines_outside_code(lines: list[str]) -> Iterator[tuple[int, str, bool]]:
    """(index, line, inside a fenced block) for every line."""
    fenced = False
    for i, line in enumerate(lines):
        if line.startswith("```"):
            fenced = not fenced
            yield i, line, True
            continue
        yield i, line, fenced


def sections(page: str) -> list[Section]:
    lines = (DOCS / page).read_text().splitlines()
    heads = [
        (i, len(m.group(1)), m.group(2).strip())
        for i, line, fenced in _lines_outside_code(lines)
        if not fenced and (m := re.match(r"^(#{1,6})\s+(.*)$", line))
    ]
    result = []
    for n, (i, level, heading) in enumerate(heads):
        end = next((j for j, lv, _ in heads[n + 1 :] if lv <= level), len(lines))
        result.append(Section(level, heading, lines[i + 1 : end]))
    return result


def code_blocks(page: str) -> list[CodeBlock]:
    lines = (DOCS / page).read_text().splitlines(keepends=True)
    blocks, language, start, body = [], None, 0, []
    for i, line in enumerate(lines):
        if line.startswith("```"):
            if language is None:
                language, start, body = line[3:].strip(), i + 1, []
            else:
                blocks.append(CodeBlock(language, "".join(body), start + 1))
                language = None
        elif language is not None:
            body.append(line)
    assert language is None, f"{page}: unclosed code block from line {start}"
    return blocks


def table_rows(body: list[str]) -> Iterator[dict[str, str]]:
    """Each row of each table in ``body`` as {header: cell}, cells stripped."""
    header: list[str] | None = None
    for line in body:
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
        if header is None:
            header = [c.lower() for c in cells]
        elif set(line.replace("|", "").strip()) <= {"-", " ", ":"}:
            continue
        else:
            yield dict(zip(header, cells, strict=True))


def slug(heading: str) -> str:
    """The anchor a Markdown renderer gives a heading."""
    text = heading.strip().lower().replace("`", "")
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


# --- hooks.md --------------------------------------------------------------------------


def hook_specs() -> list[types.FunctionType]:
    """Every hook specification function defined in navkit.plugin.hookspecs."""
    return [
        fn
        for _, fn in inspect.getmembers(hookspecs, inspect.isfunction)
        if fn.__module__ == hookspecs.__name__ and getattr(fn, f"{PROJECT_NAME}_spec", None) is not None
    ]


def _annotation(annotation: Any) -> str | None:
    if annotation is inspect.Signature.empty:
        return None
    return annotation if isinstance(annotation, str) else inspect.formatannotation(annotation)


def rendered_signature(fn: types.FunctionType) -> str:
    """``name(arg: type, ...) -> return``, annotations as written in hookspecs.py."""
    signature = inspect.signature(fn)
    params = []
    for p in signature.parameters.values():
        text = p.name if _annotation(p.annotation) is None else f"{p.name}: {_annotation(p.annotation)}"
        if p.default is not inspect.Parameter.empty:
            text += f" = {p.default!r}"
        params.append(text)
    returned = _annotation(signature.return_annotation)
    return f"{fn.__name__}({', '.join(params)})" + (f" -> {returned}" if returned else "")


def test_hookspecs_define_hooks():
    names = {fn.__name__ for fn in hook_specs()}
    assert set(hookspecs.REGISTRATION_HOOKS) <= names
    assert {"episode_start", "tick", "episode_end"} <= names


@pytest.mark.parametrize("hook", hook_specs(), ids=lambda fn: fn.__name__)
def test_every_hook_has_a_section_headed_by_its_signature(hook):
    signature = rendered_signature(hook)
    matching = [s for s in sections("hooks.md") if signature in s.heading]
    assert matching, f"docs/hooks.md has no heading containing `{signature}`"
    summary = inspect.getdoc(hook).splitlines()[0]
    assert summary in "\n".join(matching[0].body), (
        f"the section for {hook.__name__} lacks its docstring summary {summary!r}"
    )


def test_every_signature_heading_in_hooks_md_is_a_hook():
    signatures = {rendered_signature(fn) for fn in hook_specs()}
    for section in sections("hooks.md"):
        m = re.fullmatch(r"`([a-z_]+\(.*\).*)`", section.heading)
        if m:
            assert m.group(1) in signatures, (
                f"docs/hooks.md documents {m.group(1)!r}, which is not a hook in navkit.plugin.hookspecs"
            )


# --- configuration.md --------------------------------------------------------------------


def builtin_components() -> list[navkit.ComponentInfo]:
    registry = navkit.load_plugins(load_external=False).registry
    return [info for info in registry if info.kind != "scenario"]


def toml_value(value: Any) -> str:
    """A default as written in TOML (None, which TOML cannot write, as ``none``)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and value == type(value)():
        return "{}"  # a table of a settings dataclass, every key at its default (its rows follow)
    raise TypeError(f"no TOML rendering for default {value!r}")


def nested_dataclasses(annotation: Any) -> list[type]:
    """Dataclasses a parameter of this type is built from (tables in TOML)."""
    if dataclasses.is_dataclass(annotation) and isinstance(annotation, type):
        return [annotation]
    return [dc for arg in typing.get_args(annotation) for dc in nested_dataclasses(arg)]


def parameters_with_nesting(cls: type, nested: bool = True) -> list[tuple[str, Any]]:
    """(qualified name, Parameter) of cls's parameters and, with ``nested``, of any nested
    dataclass's."""
    result = []
    for name, param in parameters_of(cls).items():
        result.append((f"{cls.__name__}.{name}", param))
        for inner in nested_dataclasses(param.annotation) if nested else []:
            result.extend(parameters_with_nesting(inner))
    return result


def assert_documented(section: Section, cls: type, page: str = "configuration.md", nested: bool = True) -> None:
    rows = {row.get("key", ""): row for row in table_rows(section.body)}
    for qualified, param in parameters_with_nesting(cls, nested):
        row = rows.get(f"`{param.name}`")
        assert row is not None, f"docs/{page}, section {section.heading!r}: no row for `{param.name}` ({qualified})"
        expected = (
            "required" if param.required else ("none" if param.default is None else f"`{toml_value(param.default)}`")
        )
        assert row.get("default", "").startswith(expected), (
            f"docs/{page}, section {section.heading!r}: `{param.name}` ({qualified}) defaults to "
            f"{expected} in the code, but the page says {row.get('default')!r}"
        )


def section_headed(page: str, text: str) -> Section:
    matching = [s for s in sections(page) if text in s.heading]
    assert matching, f"docs/{page} has no heading containing {text!r}"
    return matching[0]


@pytest.mark.parametrize("info", builtin_components(), ids=lambda info: f"{info.kind}:{info.name}")
def test_every_builtin_component_parameter_is_documented(info):
    """In docs/scenarios.md for sensors and motion models, docs/configuration.md otherwise."""
    page = "scenarios.md" if info.kind in SCENARIO_KINDS else "configuration.md"
    section = section_headed(page, f"{info.kind.replace('_', ' ')} `{info.name}`")
    assert_documented(section, info.target, page)


@pytest.mark.parametrize("info", [i for i in builtin_components() if i.kind == "cost_term"], ids=lambda info: info.name)
def test_every_builtin_cost_term_span_floor_is_in_configuration_md(info):
    section = section_headed("configuration.md", f"cost term `{info.name}`")
    rows = {row.get("key", ""): row for row in table_rows(section.body)}
    assert "`span_floor`" in rows, f"docs/configuration.md, section {section.heading!r}: no row for `span_floor`"
    expected = f"`{toml_value(float(info.target.span_floor))}`"
    assert rows["`span_floor`"].get("default", "").startswith(expected), (
        f"cost term {info.name!r} has span_floor {info.target.span_floor} in the code, "
        f"but docs/configuration.md says {rows['`span_floor`'].get('default')!r}"
    )


@pytest.mark.parametrize(("heading", "cls"), [("`[trajectories]`", RolloutSettings), ("the robot", navkit.RobotLimits)])
def test_composition_settings_and_robot_limits_are_in_configuration_md(heading, cls):
    assert_documented(section_headed("configuration.md", heading), cls)


def code_defaults() -> dict[str, set[str]]:
    """Every default a built-in parameter, composition setting, robot limit, obstacle group
    key or cost term span floor has, by key name, written as TOML."""
    from navkit.sim.scenario import ObstacleGroup

    classes = [info.target for info in builtin_components()] + [RolloutSettings, navkit.RobotLimits, ObstacleGroup]
    defaults: dict[str, set[str]] = {}
    for cls in classes:
        for _, param in parameters_with_nesting(cls):
            if not param.required:
                defaults.setdefault(param.name, set()).add(toml_value(param.default))
        if isinstance(cls, type) and issubclass(cls, navkit.CostTerm):
            defaults.setdefault("span_floor", set()).add(toml_value(float(cls.span_floor)))
    return defaults


def test_every_default_paper_notes_states_is_the_codes():
    text = (DOCS / "paper-notes.md").read_text()
    stated = re.findall(r"`(\w+)` \(default(?: [^`(]*?=)?\s+`([^`]+)`", text)
    assert len(stated) >= 15, "the pattern `key` (default `value`) no longer finds the stated defaults"
    defaults = code_defaults()
    for key, value in stated:
        assert key in defaults, f"docs/paper-notes.md states a default for `{key}`, which is no parameter of a built-in"
        assert value in defaults[key], (
            f"docs/paper-notes.md says `{key}` defaults to {value}; the code has {sorted(defaults[key])}"
        )


@pytest.mark.parametrize("preset", preset_names())
def test_configuration_md_shows_each_shipped_preset_verbatim(preset):
    shipped = (ROOT / "navkit" / "assembly" / "presets" / f"{preset}.toml").read_text().strip()
    shown = [b.text.strip() for b in code_blocks("configuration.md") if b.language == "toml"]
    assert shipped in shown, f"docs/configuration.md does not show navkit/assembly/presets/{preset}.toml as it ships"


@pytest.mark.parametrize("base", ["conventional", "enhanced"])
def test_each_map_preset_is_its_base_plus_the_static_map(base):
    # docs/configuration.md says so.
    plain, with_map = (
        tomllib.loads((ROOT / "navkit" / "assembly" / "presets" / f"{name}.toml").read_text())
        for name in (base, f"{base}_map")
    )
    assert with_map.pop("constraints") == plain.pop("constraints") + [{"name": "static_collision"}]
    assert with_map.pop("cost_terms") == plain.pop("cost_terms") + [{"name": "static_clearance", "weight": 0.5}]
    for table in (plain, with_map):
        table.pop("description")
    assert with_map == plain


# --- scenarios.md ------------------------------------------------------------------------


def test_scenarios_md_has_a_row_for_every_top_level_key():
    from navkit.sim.scenario import SCENARIO_KEYS

    rows = {row.get("key", "") for row in table_rows(section_headed("scenarios.md", "Top-level keys").body)}
    for key in SCENARIO_KEYS:
        forms = {f"`{key}`", f"`[{key}]`", f"`[[{key}]]`"}
        assert forms & rows, f"docs/scenarios.md, section 'Top-level keys': no row for `{key}`"


@pytest.mark.parametrize(
    ("heading", "cls"),
    [
        ("`[arena]`", Range),
        ("`[robot]`", RobotSpec),
        ("`[[static]]`", StaticObject),
        ("`[[obstacles]]`", ObstacleGroup),
    ],
)
def test_every_scenario_table_key_is_in_scenarios_md(heading, cls):
    # motion is a component table (its parameters are the motion model's), spawn a range.
    assert_documented(section_headed("scenarios.md", heading), cls, "scenarios.md", nested=False)


def test_robot_table_takes_every_robot_limit_with_its_default():
    # docs/scenarios.md and docs/configuration.md say so.
    spec = parameters_of(RobotSpec)
    for name, param in parameters_of(navkit.RobotLimits).items():
        assert name in spec and spec[name].default == param.default, (
            f"[robot] {name}: not a RobotLimits field with its default"
        )


def test_scenarios_md_lists_every_shipped_scenario():
    registry = navkit.load_plugins(load_external=False).registry
    listed = {row.get("scenario", "") for row in table_rows(section_headed("scenarios.md", "Shipped scenarios").body)}
    shipped = {f"`{name}`" for name in registry.names("scenario")}
    assert shipped - listed == set(), (
        f"docs/scenarios.md does not list the shipped scenarios {sorted(shipped - listed)}"
    )
    assert listed - shipped == set(), f"docs/scenarios.md lists {sorted(listed - shipped)}, which navkit does not ship"


# --- formats.md --------------------------------------------------------------------------


def test_formats_md_has_a_row_for_every_predict_eval_json_key(capsys):
    from navkit.cli.main import main

    argv = [
        "predict-eval",
        "head_on",
        "--predictors",
        "linear",
        "--trials",
        "1",
        "--horizon-s",
        "0.5",
        "--json",
        "--no-external-plugins",
    ]
    assert main(argv) == 0
    document = json.loads(capsys.readouterr().out)
    printed = set(document) | {f"predictors[].{key}" for key in document["predictors"][0]}
    rows = {
        row.get("key", "").strip("`") for row in table_rows(section_headed("formats.md", "`navkit predict-eval`").body)
    }
    assert printed == rows, (
        f"docs/formats.md, `navkit predict-eval`: undocumented {sorted(printed - rows)}, "
        f"not printed {sorted(rows - printed)}"
    )


def test_formats_md_names_every_key_of_results_json():
    from navkit.experiments.compare import compare

    results = compare("head_on", ["conventional"], trials=1, load_external=False).results
    shown = next(b.text for b in code_blocks("formats.md") if b.language == "json")
    for key in results:
        assert f'"{key}":' in shown, f"docs/formats.md: the results.json sketch lacks the key {key!r}"


def _documented_keys(section: str) -> set[str]:
    """Every key a table row of ``section`` of formats.md names (rows may name several, comma-separated)."""
    rows = table_rows(section_headed("formats.md", section).body)
    return {key.strip().strip("`") for row in rows for key in row.get("key", "").split(",") if key.strip()}


def _leaf_keys(document: dict, prefix: str = "") -> set[str]:
    """``a.b.c`` for every value of a nested dict that is not itself a dict."""
    keys = set()
    for key, value in document.items():
        keys |= _leaf_keys(value, f"{prefix}{key}.") if isinstance(value, dict) else {prefix + key}
    return keys


def test_formats_md_has_a_row_for_every_episode_field_and_contact_key():
    from navkit.experiments.records import CONTACT_FIELDS, EPISODE_FIELDS

    documented = _documented_keys("`navkit compare`: `results.json`")
    expected = {"trial", "seed", *EPISODE_FIELDS, "contacts", *(f"contacts[].{key}" for key in CONTACT_FIELDS)}
    assert expected <= documented, f"docs/formats.md, results.json: no row for {sorted(expected - documented)}"


def test_formats_md_has_a_row_for_every_summary_key():
    from navkit.experiments.statistics import summarise

    episode = {
        "outcome": "goal",
        "arrival_time_s": 1.0,
        "min_clearance_m": 0.5,
        "time_no_admissible_s": 0.0,
        "time_stationary_s": 0.1,
        "time_stationary_admissible_s": 0.1,
        "contacts": [],
    }
    keys = _leaf_keys(summarise([episode]))
    documented = _documented_keys("`navkit compare`: `results.json`")
    assert keys <= documented, f"docs/formats.md, summary: no row for {sorted(keys - documented)}"


# --- the example plugin ------------------------------------------------------------------


@pytest.fixture
def example_module() -> Iterator[types.ModuleType]:
    """docs/examples/left_turn_plugin.py, imported from its file path."""
    spec = importlib.util.spec_from_file_location("left_turn_plugin", EXAMPLE_MODULE)
    module = importlib.util.module_from_spec(spec)
    previous = sys.modules.get(spec.name)
    sys.modules[spec.name] = module  # dataclasses resolve the module's annotations through sys.modules
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        if previous is None:
            sys.modules.pop(spec.name, None)
        else:
            sys.modules[spec.name] = previous


def test_example_plugin_registers_its_cost_term(example_module):
    plugins = navkit.load_plugins(plugins=[example_module])
    info = plugins.registry.get("cost_term", "left_turn")
    assert info.target is example_module.LeftTurnCost
    assert (info.plugin, info.distribution) == ("left_turn_plugin", None)


def test_example_composition_builds_a_planner_that_plans_a_tick(example_module):
    registry = navkit.load_plugins(plugins=[example_module]).registry
    planner = navkit.build_local_planner(EXAMPLE_COMPOSITION, registry=registry)
    assert planner.term_names[-1] == "left_turn"
    state = navkit.RobotState(0.0, 0.0, 0.0, v=0.8)
    planner.plan(state, goal=(6.0, 0.0), obstacles=navkit.observations([[2.0, 0.1]], 0.15, time_s=0.0))
    decision = planner.plan(state, goal=(6.0, 0.0), obstacles=navkit.observations([[1.95, 0.1]], 0.15, time_s=0.1))
    v, omega = decision.command
    assert not decision.braking and decision.window.contains(v, omega)
    explanation = decision.explanation
    left_turn = explanation.raw("left_turn")
    # Within 1 m of the obstacle, a candidate turning right for the 2 s horizon pays 2 |omega|.
    turning_right = explanation.candidates[:, 1] < 0
    assert np.allclose(left_turn[turning_right], -2.0 * explanation.candidates[turning_right, 1])
    assert np.all(left_turn[~turning_right] == 0.0)


def test_example_composition_is_the_enhanced_preset_plus_left_turn():
    # The plugin guide says so; keep it true when the preset changes.
    example = tomllib.loads(EXAMPLE_COMPOSITION.read_text())
    preset = tomllib.loads((ROOT / "navkit" / "assembly" / "presets" / "enhanced.toml").read_text())
    assert example["cost_terms"][-1]["name"] == "left_turn"
    example["cost_terms"] = example["cost_terms"][:-1]
    for table in (example, preset):
        table.pop("description")
    assert example == preset


@pytest.fixture
def example_package(monkeypatch) -> Iterator[list[types.ModuleType]]:
    """The example package's plugin modules, imported from its src folder (not installed)."""
    monkeypatch.syspath_prepend(str(EXAMPLE_PACKAGE / "src"))
    try:
        yield [
            importlib.import_module("navkit_example_plugin.cost_terms"),
            importlib.import_module("navkit_example_plugin.predictors"),
        ]
    finally:
        for name in [m for m in sys.modules if m == "navkit_example_plugin" or m.startswith("navkit_example_plugin.")]:
            sys.modules.pop(name)


@pytest.mark.parametrize("name", EXAMPLE_PACKAGE_FILES)
def test_plugin_guide_shows_the_example_package_file_verbatim(name):
    language = "toml" if name.endswith(".toml") else "python"
    shown = [b.text for b in code_blocks("plugin-guide.md") if b.language == language]
    assert (EXAMPLE_PACKAGE / name).read_text() in shown, (
        f"docs/plugin-guide.md must show {EXAMPLE_PACKAGE.relative_to(ROOT) / name} verbatim"
    )


def test_plugin_guide_shows_every_file_of_the_example_package_that_holds_code():
    built = ("build", "dist", "__pycache__")  # what a build in place would leave
    files = {
        str(p.relative_to(EXAMPLE_PACKAGE))
        for p in EXAMPLE_PACKAGE.rglob("*")
        if p.suffix in (".py", ".toml") and not any(part in built or part.endswith(".egg-info") for part in p.parts)
    }
    assert files - set(EXAMPLE_PACKAGE_FILES) == {"src/navkit_example_plugin/__init__.py"}


def test_plugin_guide_names_every_make_context_keyword_with_its_meaning_and_default():
    from navkit.testing import make_context

    rows = {row["keyword"]: row for row in table_rows(section_headed("plugin-guide.md", "Tests: `tests/`").body)}
    for name, param in inspect.signature(make_context).parameters.items():
        row = rows.get(f"`{name}`")
        assert row is not None, f"docs/plugin-guide.md, section 'Tests': no row for make_context's `{name}`"
        assert row["meaning, shape [unit]"] and row["default"], f"make_context's `{name}`: empty cell"
        if param.default is not None and param.default != ():  # a literal default is shown as written
            assert row["default"].startswith(f"`{param.default!r}`"), (
                f"make_context's `{name}` defaults to {param.default!r}, the guide says {row['default']!r}"
            )
    assert set(rows) == {f"`{name}`" for name in inspect.signature(make_context).parameters}


def test_example_package_composition_plans_with_its_components(example_package):
    registry = navkit.load_plugins(load_external=False, plugins=example_package).registry
    planner = navkit.build_local_planner(EXAMPLE_PACKAGE / "enhanced_smooth.toml", registry=registry)
    assert planner.term_names[-1] == "smooth_turning"
    state = navkit.RobotState(0.0, 0.0, 0.0, v=0.8)
    decision = planner.plan(state, goal=(6.0, 0.0), obstacles=navkit.observations([[2.0, 0.1]], 0.15, time_s=0.0))
    # Not turning now (omega = 0): each held candidate pays |omega| beyond the 0.05 rad/s dead band.
    omega = decision.explanation.candidates[:, 1]
    assert np.allclose(decision.explanation.raw("smooth_turning"), np.maximum(0.0, np.abs(omega) - 0.05))


# --- every example in the docs runs --------------------------------------------------------


@pytest.mark.parametrize("page", DOC_PAGES)
def test_every_toml_block_parses_and_every_composition_validates(page, example_module, example_package, tmp_path):
    registry = navkit.load_plugins(load_external=False, plugins=[example_module, *example_package]).registry
    for block in code_blocks(page):
        if block.language != "toml":
            continue
        try:
            table = tomllib.loads(block.text)
        except tomllib.TOMLDecodeError as exc:
            pytest.fail(f"docs/{page}, block at line {block.line}: not valid TOML: {exc}")
        if "extends" in table:  # an extension: resolved from a file, as navkit reads it
            path = tmp_path / f"{page.replace('/', '_')}_{block.line}.toml"
            path.write_text(block.text)
            load_composition(path, registry)
        elif "predictor" in table:
            composition_from_table(table, registry, source=f"docs/{page}:{block.line}")
        if "arena" in table:
            scenario_from_table(table, registry, source=f"docs/{page}:{block.line}")
        if "axes" in table:  # a sweep spec: neither a composition nor a scenario has [axes]
            from navkit.experiments.sweep.spec import sweep_spec_from_table

            sweep_spec_from_table(table, registry, source=f"docs/{page}:{block.line}")


def _parametrized_calls(fn: Any) -> list[dict[str, Any]]:
    """The keyword arguments of each call a single ``pytest.mark.parametrize`` asks for."""
    marks = [m for m in getattr(fn, "pytestmark", []) if m.name == "parametrize"]
    if not marks:
        return [{}]
    assert len(marks) == 1, f"{fn.__name__}: only one parametrize mark is supported here"
    names, values = marks[0].args[:2]
    names = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    calls = []
    for value in values:
        value = value.values if hasattr(value, "values") else (value if len(names) > 1 else (value,))
        calls.append(dict(zip(names, value, strict=True)))
    return calls


@pytest.mark.parametrize("page", DOC_PAGES)
@pytest.mark.slow
def test_every_python_block_runs(page, monkeypatch):
    """A page's Python blocks run in order as one script, from the project root, with
    docs/examples importable; the test_* functions they define are then called."""
    blocks = [b for b in code_blocks(page) if b.language == "python"]
    if not blocks:
        pytest.skip(f"docs/{page} has no Python blocks")
    monkeypatch.chdir(ROOT)
    monkeypatch.syspath_prepend(str(EXAMPLES))
    monkeypatch.syspath_prepend(str(EXAMPLE_PACKAGE / "src"))  # plugin-guide.md imports the example package
    module = types.ModuleType(f"navkit_docs_{page.replace('-', '_').removesuffix('.md')}")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.delitem(sys.modules, "left_turn_plugin", raising=False)
    try:
        for block in blocks:
            code = compile(block.text, f"docs/{page}:{block.line}", "exec", dont_inherit=True)
            exec(code, module.__dict__)
        for name, fn in list(module.__dict__.items()):
            if name.startswith("test_") and callable(fn):
                for kwargs in _parametrized_calls(fn):
                    fn(**kwargs)
    finally:
        sys.modules.pop("left_turn_plugin", None)  # imported by the blocks from docs/examples
        for name in [m for m in sys.modules if m == "navkit_example_plugin" or m.startswith("navkit_example_plugin.")]:
            sys.modules.pop(name)


# --- links between pages ----------------------------------------------------------------


@pytest.mark.parametrize("page", DOC_PAGES)
def test_relative_links_resolve(page):
    text = (DOCS / page).read_text()
    for target, anchor in re.findall(r"\]\(([\w\-./]+\.md)?(?:#([\w\-]+))?\)", text):
        linked = target or page
        path = DOCS / linked
        assert path.is_file(), f"docs/{page} links to {linked}, which does not exist"
        if anchor:
            anchors = {slug(s.heading) for s in sections(linked)}
            assert anchor in anchors, f"docs/{page} links to {linked}#{anchor}, which has no such heading"


# --- sweeps.md and the sweep folders of formats.md -------------------------------------------


def _documented_cells(section: str, header: str) -> set[str]:
    """Every name a table row of ``section`` of formats.md gives in its ``header`` column
    (rows may name several, comma-separated)."""
    rows = table_rows(section_headed("formats.md", section).body)
    return {name.strip().strip("`") for row in rows for name in row.get(header, "").split(",") if name.strip()}


def test_formats_md_has_a_row_for_every_sweep_table_column():
    from navkit.experiments.sweep.report import table_columns

    documented = _documented_cells("Sweep folders", "column")
    columns = table_columns([])
    assert set(columns) - documented == set(), (
        f"docs/formats.md, Sweep folders: no row for the columns {sorted(set(columns) - documented)}"
    )
    assert "<axis name>" in documented, "docs/formats.md, Sweep folders: no row for the axis columns"


def test_formats_md_lists_the_sweep_table_columns_in_order():
    from navkit.experiments.sweep.report import ROW_META, table_columns

    rows = table_rows(section_headed("formats.md", "Sweep folders").body)
    listed = [name.strip().strip("`") for row in rows for name in row.get("column", "").split(",") if name.strip()]
    axis_at = listed.index("<axis name>")
    assert axis_at == len(ROW_META), (
        "docs/formats.md, Sweep folders: the axis columns come right after the row's meta columns"
    )
    assert [c for c in listed if c != "<axis name>"] == table_columns([]), (
        "docs/formats.md, Sweep folders: columns not in table_columns' order"
    )


def test_sweeps_md_names_every_key_of_a_spec():
    from navkit.experiments.sweep.spec import PLANNER_KEYS, SPEC_KEYS

    text = (DOCS / "sweeps.md").read_text()
    for key in (*SPEC_KEYS, *PLANNER_KEYS, "seed", "count", "paths", "values"):
        assert f"`{key}`" in text, f"docs/sweeps.md does not name the spec key `{key}`"


def _sweep_rows(registry: Any) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """sweep.json of a one-axis, one-at-a-time sweep on head_on (the base point and one
    value), and the rows of its episodes, made without running them (goals, no contact)."""
    from navkit.experiments.records import EPISODE_FIELDS
    from navkit.experiments.sweep.run import sweep_document
    from navkit.experiments.sweep.spec import resolve_points, sweep_spec_from_table
    from navkit.experiments.sweep.tasks import episode_row, episode_tasks

    table = {
        "scenario": "head_on",
        "planners": ["conventional"],
        "trials": {"seed": 1, "count": 2},
        "axes": {"robot.v_max": [1.0]},
    }
    spec = sweep_spec_from_table(table, registry)
    resolved = resolve_points(spec, registry)
    rows = []
    for task in episode_tasks(spec, resolved, load_external=False):
        metrics = {key: 0 for key in EPISODE_FIELDS} | {
            "outcome": "goal",
            "arrival_time_s": 9.0 + task["trial"],
            "min_clearance_m": 0.4,
            "contacts": [],
        }
        point = resolved[task["point"]]
        rows.append(
            episode_row(
                task,
                point.point,
                point.axis_values[task["planner"]],
                {"motion_sha256": "0" * 64, "error": "", **metrics},
            )
        )
    return sweep_document(spec, resolved), rows


def test_formats_md_has_a_row_for_every_key_of_a_sweep_summary_group():
    from navkit.experiments.sweep.report import aggregate

    document, rows = _sweep_rows(navkit.load_plugins(load_external=False).registry)
    groups = aggregate(document, rows)
    assert len(groups) == 2 and all("collision_rate" in g for g in groups)  # scored groups have every key
    keys = set()
    for group in groups:
        keys |= set(group)
        # Nested objects' keys too, but for axis_values, whose keys are the axes' names.
        keys |= {
            f"{key}.{inner}"
            for key, value in group.items()
            if isinstance(value, dict) and key != "axis_values"
            for inner in value
        }
    assert "paired_with_base" in keys  # the point against the base: the case with most keys
    documented = _documented_cells("`summary.json`", "key")
    assert keys - documented == set(), f"docs/formats.md, summary.json: no row for {sorted(keys - documented)}"


def test_formats_md_has_a_row_for_every_key_of_sweep_json():
    document, _ = _sweep_rows(navkit.load_plugins(load_external=False).registry)
    documented = _documented_cells("`sweep.json`", "key")
    assert set(document) - documented == set(), (
        f"docs/formats.md, sweep.json: no row for {sorted(set(document) - documented)}"
    )


def test_every_test_that_docs_reliability_names_exists_in_the_file_it_names():
    """docs/reliability.md holds navkit to its rows by naming tests (``file.py::test_x``, or a
    bare ``test_x`` after a file named earlier in the cell); a renamed or deleted test would
    leave a row that nothing holds."""
    import re

    tests = Path(__file__).parent
    defined = {
        path.name: set(re.findall(r"^def (test_\w+)", path.read_text(), flags=re.M)) for path in tests.glob("test_*.py")
    }
    everywhere = set().union(*defined.values())
    text = (Path(__file__).parent.parent / "docs" / "reliability.md").read_text()
    missing = []
    named = 0
    for line in text.splitlines():
        if not line.startswith("| "):
            continue
        current = None
        for ref in re.findall(r"`([^`]+)`", line.rsplit(" | ", 1)[-1]):
            file, _, name = ref.rpartition("::")
            if file:
                current = file.removeprefix("tests/")
            if not re.fullmatch(r"test_\w+", name):
                continue
            named += 1
            if current is not None and name not in defined.get(current, set()):
                missing.append(f"{current}::{name}")
            elif current is None and name not in everywhere:
                missing.append(name)
    assert named > 100, named  # the page's rows were read
    assert not missing, missing
