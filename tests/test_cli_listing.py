"""``navkit presets``, ``navkit scenarios``, ``navkit plugins`` (text and --json with every
parameter) and ``navkit --version``."""

from __future__ import annotations

import importlib.metadata
import json
import re

import pytest

import navkit
from navkit.assembly.composition import preset_names, read_composition
from navkit.assembly.parameters import parameters_of
from navkit.assembly.registry import plain_value
from navkit.cli.main import main
from navkit.sim.scenario import load_scenario


def run(capsys, *args: str) -> str:
    assert main([*args]) == 0
    return capsys.readouterr().out


def entries(text: str) -> dict[str, str]:
    """name -> description of a listing: a line per name at the margin, then its
    description wrapped on indented lines."""
    out: dict[str, str] = {}
    name = None
    for line in text.splitlines():
        if not line.strip():
            name = None
        elif not line.startswith(" "):
            name = line.split()[0]
            out[name] = ""
        elif name is not None:
            out[name] = f"{out[name]} {line.strip()}".strip()
    return out


@pytest.mark.parametrize("command", ["presets", "scenarios"])
def test_preset_and_scenario_listings_fit_a_narrow_terminal(capsys, monkeypatch, command):
    monkeypatch.setenv("COLUMNS", "50")
    text = run(capsys, *([command] if command == "presets" else [command, "--no-external-plugins"]))
    assert max(len(line) for line in text.splitlines()) <= 50


def test_presets_lists_each_preset_with_its_whole_description(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    listed = entries(run(capsys, "presets"))
    assert set(listed) >= set(preset_names())
    for name in preset_names():
        assert listed[name] == " ".join(read_composition(name).table["description"].split())


def test_scenarios_lists_each_scenario_with_its_whole_description(capsys, monkeypatch, registry):
    monkeypatch.setenv("COLUMNS", "80")
    listed = entries(run(capsys, "scenarios", "--no-external-plugins"))
    for name in registry.names("scenario"):
        description = load_scenario(name, registry).description
        assert listed[name] == " ".join(description.split()), name


def test_version_is_the_installed_distributions(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert (
        capsys.readouterr().out.strip()
        == f"navkit {importlib.metadata.version('navkit')}"
        == f"navkit {navkit.__version__}"
    )


@pytest.mark.parametrize("columns", [80, 60, 45])
def test_plugins_text_fits_a_terminal_and_never_cuts_a_summary(capsys, monkeypatch, registry, columns):
    monkeypatch.setenv("COLUMNS", str(columns))
    text = run(capsys, "plugins", "--no-external-plugins")
    # a line wider than the terminal is one word too long to break, after its indent
    assert all(len(line) <= columns or " " not in line.strip() for line in text.splitlines())
    assert "site-packages" not in text and "/work/" not in text
    # each summary, its wrapped lines joined, is the component's summary whole; a name is
    # unique within its kind (the motion model orca and the selector orca are two)
    summaries: dict[tuple[str, str], str] = {}
    kind, key = None, None
    for line in text.splitlines():
        if line.endswith("s:") and not line.startswith(" "):
            kind = line[: -len("s:")].replace(" ", "_")
        elif line.startswith("  ") and not line.startswith("   "):
            key = (kind, line.split()[0])
            summaries[key] = ""
        elif line.startswith("      ") and key:
            summaries[key] = f"{summaries[key]} {line.strip()}".strip()
    for info in registry:
        assert summaries[(info.kind, info.name)] == info.summary


def test_summaries_are_whole_sentences(registry):
    for info in registry:
        if info.kind == "scenario":
            continue
        doc = " ".join((info.target.__doc__ or "").split())
        assert doc.startswith(info.summary), info.name
        # a summary ends a sentence: at a full stop that is not the end of "Eq." or "al."
        assert re.search(r"[.!?)]$", info.summary), (info.name, info.summary)
        assert not re.search(r"\b(Eq|al|e\.g|i\.e)\.$", info.summary), info.summary


def strict_json(text: str):
    def refuse(constant: str):
        raise AssertionError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_plugins_json_lists_every_parameter_with_type_default_unit_and_doc(capsys, registry):
    document = strict_json(run(capsys, "plugins", "--json", "--no-external-plugins"))
    by_key = {(c["kind"], c["name"]): c for c in document["components"]}
    assert document["navkit"] == navkit.__version__
    for info in registry:
        component = by_key[(info.kind, info.name)]
        expected = [] if info.kind == "scenario" else list(parameters_of(info.target))
        assert [p["name"] for p in component["parameters"]] == expected
        for p in component["parameters"]:
            assert set(p) == {"name", "type", "required", "default", "unit", "doc"}
            assert p["doc"], f"{info.kind} {info.name}: parameter {p['name']} has no documentation"
    heading = {p["name"]: p for p in by_key[("cost_term", "heading")]["parameters"]}
    assert heading["arrival_radius_m"]["unit"] == "m" and heading["arrival_radius_m"]["type"] == "a number"
    assert heading["arrival_radius_m"]["default"] == plain_value(
        parameters_of(registry.get("cost_term", "heading").target)["arrival_radius_m"].default
    )
    count = {p["name"]: p for p in by_key[("cost_term", "count")]["parameters"]}
    assert count["max_distance_m"]["default"] == "inf"  # JSON has no infinity: TOML's spelling
    goal = {p["name"]: p for p in by_key[("cost_term", "goal_distance")]["parameters"]}
    assert goal["measure"]["type"] == "one of 'closest', 'final'"


def test_a_parameter_doc_gives_its_unit_apart_from_its_text():
    from dataclasses import dataclass

    from navkit.assembly.parameters import ParameterDoc, parameter_docs

    @dataclass(frozen=True)
    class Example:
        gap_m: float = 0.5
        """[m] The least gap
        kept."""
        samples: int = 3
        """How many."""
        undocumented: int = 1

    docs = parameter_docs(Example)
    assert docs == {"gap_m": ParameterDoc("m", "The least gap kept."), "samples": ParameterDoc("", "How many.")}


@pytest.mark.parametrize("columns", [45, 100])
def test_a_narrow_or_wide_listing_names_the_same_components_with_their_modules(capsys, monkeypatch, registry, columns):
    from test_cli import shown_module, table_rows  # the listing's parser, as test_cli reads it at 80 columns

    monkeypatch.setenv("COLUMNS", str(columns))
    rows = table_rows(run(capsys, "plugins", "--no-external-plugins"))
    assert rows == {(i.kind, i.name, shown_module(i), i.distribution) for i in registry}
