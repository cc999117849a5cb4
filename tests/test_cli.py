"""The ``navkit`` command line: ``plugins`` (table and JSON), the external-plugin switches,
errors as one line with exit status 2, and ``benchmark`` (never asserting on timings)."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import navkit
from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
from navkit.cli.main import main
from navkit.testing import install_distribution

# pyproject.toml's entry points: "navkit.<x>" = "navkit_builtins.<x>", one module per kind.
BUILTIN_MODULES = {
    "predictor": "navkit_builtins.predictors",
    "constraint": "navkit_builtins.constraints",
    "cost_term": "navkit_builtins.cost_terms",
    "selector": "navkit_builtins.selectors",
    "sensor": "navkit_builtins.sensors",
}
BUILTINS = {
    ("predictor", "static"),
    ("predictor", "linear"),
    ("predictor", "kalman"),
    ("constraint", "collision"),
    ("constraint", "predicted_collision"),
    ("cost_term", "heading"),
    ("cost_term", "velocity"),
    ("cost_term", "goal_distance"),
    ("cost_term", "clearance"),
    ("cost_term", "future_clearance"),
    ("cost_term", "risk"),
    ("cost_term", "count"),
    ("selector", "dwa"),
    ("sensor", "perfect"),
}
NAVKIT_DIST = f"navkit {navkit.__version__}"

EXTERNAL_SOURCE = '''
from dataclasses import dataclass
import navkit
from navkit.plugin.components import CostTerm


@dataclass(frozen=True)
class CliZero(CostTerm):
    """A third-party cost term for the CLI tests."""

    name = "cli_zero"

    def cost(self, context):
        return context.candidates[:, 0] * 0.0


@navkit.hookimpl
def register_cost_terms():
    return [CliZero]
'''


@pytest.fixture(autouse=True)
def clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    monkeypatch.setenv("COLUMNS", "80")  # the listing wraps to the terminal: the same width wherever the tests run


@pytest.fixture
def external_distribution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """Distribution 'navkit-cli-zero 2.0' with one `navkit` entry point, on sys.path."""
    module = "navkit_cli_zero_plugin"
    install_distribution(tmp_path, "navkit-cli-zero", "2.0", {"cli_zero": module}, {f"{module}.py": EXTERNAL_SOURCE})
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "navkit-cli-zero 2.0"
    sys.modules.pop(module, None)


def table_rows(output: str) -> set[tuple[str, str, str, str]]:
    """(kind, name, module, distribution) of every component ``navkit plugins`` lists: a
    heading per kind ("cost terms:"), then per component a line ``  name  (module,
    distribution)`` and its summary, indented further (a name line too long for the
    terminal has its "(module, distribution)" on the lines below, indented by four)."""
    rows = set()
    kind = name = None
    below = ""  # "(module, distribution)" on the lines under a name, wrapped
    for line in output.splitlines()[:-1]:  # the last line is the count
        if line and not line.startswith(" "):
            assert line.endswith("s:"), line
            kind = line[:-2].replace(" ", "_")
        elif line.startswith("  ") and not line.startswith("   "):
            name, _, where = line.strip().partition("  ")
            if where:
                module, _, distribution = where.strip("()").partition(", ")
                rows.add((kind, name, module, distribution))
        elif line.startswith("    ") and not line.startswith("     ") and (below or line.startswith("    (")):
            below = f"{below} {line.strip()}".strip()
            if below.endswith(")"):
                module, _, distribution = below.strip("()").partition(", ")
                rows.add((kind, name, module, distribution))
                below = ""
    return rows


def shown_module(info: navkit.ComponentInfo) -> str:
    """The module as the listing shows it: a scenario file by its folder and name."""
    return f"{Path(info.module).parent.name}/{Path(info.module).name}" if info.kind == "scenario" else info.module


def run_plugins(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    status = main(["plugins", *args])
    return status, capsys.readouterr().out


# --- navkit plugins ----------------------------------------------------------------------------


def test_plugins_exits_with_status_zero(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_plugins(capsys)[0] == 0


def test_plugins_table_lists_every_builtin_with_module_and_distribution(capsys: pytest.CaptureFixture[str]) -> None:
    rows = table_rows(run_plugins(capsys)[1])
    expected = {(kind, name, BUILTIN_MODULES[kind], NAVKIT_DIST) for kind, name in BUILTINS}
    assert expected <= rows


def test_plugins_table_lists_every_registered_component(capsys: pytest.CaptureFixture[str]) -> None:
    registry = navkit.load_plugins().registry
    expected = {(i.kind, i.name, shown_module(i), i.distribution) for i in registry}
    assert table_rows(run_plugins(capsys)[1]) == expected


def test_plugins_table_ends_with_the_component_and_plugin_counts(capsys: pytest.CaptureFixture[str]) -> None:
    plugins = navkit.load_plugins()
    last = run_plugins(capsys)[1].splitlines()[-1]
    assert (
        last
        == f"{len(plugins.registry)} components from {len(plugins.sources)} plugins; parameters: navkit plugins --json"
    )


def test_plugins_table_shows_a_third_party_component_with_its_distribution(
    capsys: pytest.CaptureFixture[str], external_distribution: str
) -> None:
    rows = table_rows(run_plugins(capsys)[1])
    assert ("cost_term", "cli_zero", "navkit_cli_zero_plugin", external_distribution) in rows


def test_plugins_json_parses_and_lists_the_same_components_as_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    table = table_rows(run_plugins(capsys)[1])
    document = json.loads(run_plugins(capsys, "--json")[1])
    registry = navkit.load_plugins().registry
    listed = {
        (c["kind"], c["name"], shown_module(registry.get(c["kind"], c["name"])), c["distribution"])
        for c in document["components"]
    }
    assert listed == table


def test_plugins_json_includes_plugin_and_summary(capsys: pytest.CaptureFixture[str]) -> None:
    document = json.loads(run_plugins(capsys, "--json")[1])
    heading = next(c for c in document["components"] if (c["kind"], c["name"]) == ("cost_term", "heading"))
    # pyproject.toml names the entry point "navkit.cost_terms"; the summary is the class
    # docstring's first sentence, whole, however many lines it spans: it ends at "(Eq. 7).",
    # the stop after "Eq" not ending it.
    doc = " ".join(inspect.getdoc(navkit.load_plugins().registry.get("cost_term", "heading").target).split())
    first_sentence = doc[: doc.index("(Eq. 7).") + len("(Eq. 7).")]
    assert (
        "\n" in inspect.getdoc(navkit.load_plugins().registry.get("cost_term", "heading").target).split(".")[0]
    )  # it spans lines
    assert (heading["plugin"], heading["summary"]) == ("navkit.cost_terms", first_sentence)


def test_no_external_plugins_flag_leaves_out_third_party_components(
    capsys: pytest.CaptureFixture[str], external_distribution: str
) -> None:
    status, output = run_plugins(capsys, "--no-external-plugins")
    names = {name for _, name, _, _ in table_rows(output)}
    assert status == 0 and "cli_zero" not in names


def test_no_external_plugins_flag_still_lists_every_builtin(
    capsys: pytest.CaptureFixture[str], external_distribution: str
) -> None:
    rows = table_rows(run_plugins(capsys, "--no-external-plugins")[1])
    assert BUILTINS <= {(kind, name) for kind, name, _, _ in rows}


def test_disable_env_var_leaves_out_third_party_components(
    capsys: pytest.CaptureFixture[str], external_distribution: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "1")
    names = {name for _, name, _, _ in table_rows(run_plugins(capsys)[1])}
    assert "cli_zero" not in names


def test_bad_env_var_value_exits_with_status_two(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "perhaps")
    assert main(["plugins"]) == 2


def test_bad_env_var_value_prints_one_line_naming_the_variable_and_the_accepted_values(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(DISABLE_EXTERNAL_ENV, "perhaps")
    main(["plugins"])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("navkit: error:")
    assert DISABLE_EXTERNAL_ENV in err and "'perhaps'" in err and "true" in err and "false" in err


# --- the console path, in a real process ---------------------------------------------------------


def run_module(*args: str, env_update: dict[str, str] | None = None, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != DISABLE_EXTERNAL_ENV}
    env.update(env_update or {})
    return subprocess.run(
        [sys.executable, "-m", "navkit", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=120
    )


def test_python_m_navkit_plugins_prints_the_table(tmp_path: Path) -> None:
    # Run from an unrelated folder: navkit must be importable as installed.
    result = run_module("plugins", cwd=tmp_path)
    expected = {(kind, name, BUILTIN_MODULES[kind], NAVKIT_DIST) for kind, name in BUILTINS}
    assert result.returncode == 0 and expected <= table_rows(result.stdout)


def test_python_m_navkit_bad_env_var_is_one_line_without_traceback(tmp_path: Path) -> None:
    result = run_module("plugins", env_update={DISABLE_EXTERNAL_ENV: "perhaps"}, cwd=tmp_path)
    assert (result.returncode, result.stdout, len(result.stderr.splitlines())) == (2, "", 1)
    assert "Traceback" not in result.stderr and DISABLE_EXTERNAL_ENV in result.stderr


# --- navkit benchmark --------------------------------------------------------------------------


def test_benchmark_runs_and_reports_a_median(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["benchmark", "--ticks", "3", "--presets", "enhanced"])
    lines = capsys.readouterr().out.splitlines()
    # One preset at the default single obstacle count (12): one timing line.
    assert status == 0 and len([line for line in lines if "median" in line]) == 1


def test_benchmark_reports_one_median_line_per_obstacle_count(capsys: pytest.CaptureFixture[str]) -> None:
    main(["benchmark", "--ticks", "3", "--presets", "enhanced", "--obstacles", "0", "5"])
    lines = [line for line in capsys.readouterr().out.splitlines() if "median" in line]
    assert [line.split("obstacles")[0].strip() for line in lines] == ["0", "5"]


def test_benchmark_with_unknown_preset_is_a_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    status = main(["benchmark", "--ticks", "1", "--presets", "enhancd"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "did you mean 'enhanced'?" in err


def test_benchmark_accepts_a_composition_file_in_place_of_a_preset(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "mine.toml"
    path.write_text((Path(navkit.__file__).parent / "assembly" / "presets" / "conventional.toml").read_text())
    status = main(["benchmark", "--ticks", "1", "--presets", str(path), "--obstacles", "2"])
    assert status == 0 and any("median" in line for line in capsys.readouterr().out.splitlines())
