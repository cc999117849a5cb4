"""``navkit check-plugin`` and the opt-in pytest plugin, on plugins installed in tmp_path
the way pip would leave them (found through the real importlib.metadata discovery)."""

from __future__ import annotations

import io
import re
import sys
from pathlib import Path

import pytest

import navkit
from navkit.cli.main import main
from navkit.testing import install_distribution
from navkit.testing.check_plugin import check_plugin, planned_checks, survey_plugin

pytest_plugins = ["pytester"]

GOOD_SOURCE = '''
"""A plugin with one conforming cost term."""

from dataclasses import dataclass

import navkit


@dataclass(frozen=True)
class Straightness(navkit.CostTerm):
    """Turn rate [rad/s]: |omega| of each candidate's first command."""

    name = "straightness"
    unit = "rad/s"

    def cost(self, context):
        return abs(context.candidates[:, 1])


@navkit.hookimpl
def register_cost_terms():
    return [Straightness]
'''

BROKEN_COSTS_SOURCE = '''
"""Cost terms that break rules, knowingly or not."""

from dataclasses import dataclass

import numpy as np

import navkit


@dataclass(frozen=True)
class AlwaysNan(navkit.CostTerm):
    """NaN for every candidate."""

    name = "always_nan"

    def cost(self, context):
        return np.full(len(context.candidates), np.nan)


@dataclass(frozen=True)
class KnownNan(AlwaysNan):
    """NaN for every candidate, as it declares."""

    name = "known_nan"
    expected_failures = {"check_cost_term_returns_one_finite_cost_per_candidate": "NaN until the map is loaded"}


@dataclass(frozen=True)
class StaleDeclaration(navkit.CostTerm):
    """Zero everywhere, yet declares it is not deterministic."""

    name = "stale_declaration"
    expected_failures = {"check_cost_term_is_deterministic": "random tie-breaking"}

    def cost(self, context):
        return np.zeros(len(context.candidates))


@dataclass(frozen=True)
class NeedsMap(navkit.CostTerm):
    """Distance to a map file's walls [m]: needs the file."""

    name = "needs_map"
    map_file: str

    def cost(self, context):
        return np.zeros(len(context.candidates))


@navkit.hookimpl
def register_cost_terms():
    return [AlwaysNan, KnownNan, StaleDeclaration, NeedsMap]
'''


@pytest.fixture
def installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """Install a distribution in tmp_path/site (on sys.path); its modules are forgotten afterwards."""
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.syspath_prepend(str(site))
    modules: list[str] = []

    def install(dist_name: str, entry_points: dict[str, str], files: dict[str, str]) -> None:
        install_distribution(site, dist_name, "1.0", entry_points, files)
        modules.extend(Path(f).stem for f in files)

    yield install
    for module in modules:
        sys.modules.pop(module, None)


@pytest.fixture
def broken(installed) -> str:
    """navkit-broken: cost terms that break rules, a module that fails to import, one
    with no hooks."""
    installed(
        "navkit-broken",
        {"costs": "navkit_broken_costs", "needs_libfoo": "navkit_broken_import", "idle": "navkit_broken_idle"},
        {
            "navkit_broken_costs.py": BROKEN_COSTS_SOURCE,
            "navkit_broken_import.py": 'raise ImportError("needs libfoo, which is not installed")\n',
            "navkit_broken_idle.py": '"""Forgot its hooks."""\n',
        },
    )
    return "navkit-broken"


def run(target: str) -> tuple[int, str]:
    out = io.StringIO()
    status = check_plugin(target, out)
    return status, out.getvalue()


def row(output: str, component: str, check: str) -> str:
    """The RESULT cell of one row of the table."""
    found = [line for line in output.splitlines() if re.match(rf"^{re.escape(component)}\s+{re.escape(check)}\s", line)]
    assert len(found) == 1, f"no single row for {component} / {check} in:\n{output}"
    return re.split(r"\s{2,}", found[0], maxsplit=2)[2]


# --- check-plugin ---------------------------------------------------------------------------


def test_a_conforming_plugin_passes_every_check_and_exits_0(installed):
    installed("navkit-straight", {"straight": "navkit_straight"}, {"navkit_straight.py": GOOD_SOURCE})
    status, output = run("navkit-straight")
    assert status == 0
    assert output.splitlines()[:2] == [
        "distribution navkit-straight 1.0: 1 plugin",
        "  straight = navkit_straight: cost_term straightness",
    ]
    # The three checks of every component and the three of a cost term.
    assert row(output, "cost_term straightness", "check_cost_term_is_deterministic") == "passed"
    assert output.rstrip().endswith("6 passed, 0 failed, 0 expected failures")


def test_a_module_is_checked_through_the_entry_point_naming_it(installed):
    installed("navkit-straight", {"straight": "straight_costs"}, {"straight_costs.py": GOOD_SOURCE})
    status, output = run("straight_costs")
    assert status == 0 and output.startswith(
        "module straight_costs: 1 plugin\n  straight = straight_costs: cost_term straightness"
    )


def test_a_module_no_entry_point_names_is_checked_as_a_plugin_itself(installed):
    installed("navkit-unlisted", {}, {"navkit_unlisted.py": GOOD_SOURCE})
    status, output = run("navkit_unlisted")
    assert status == 0
    assert output.splitlines()[1] == "  navkit_unlisted = navkit_unlisted: cost_term straightness"


def test_a_module_that_fails_to_import_is_a_failure_not_an_unknown_name(installed):
    installed("navkit-unlisted", {}, {"navkit_unlisted_boom.py": 'raise RuntimeError("no GPU found")\n'})
    status, output = run("navkit_unlisted_boom")
    assert status == 1
    assert row(output, "plugin navkit_unlisted_boom", "loads") == (
        'FAILED: Error importing plugin "navkit_unlisted_boom" (navkit_unlisted_boom, in-process): '
        "RuntimeError: no GPU found"
    )


def test_a_non_finite_cost_fails_the_finite_check_only(broken):
    status, output = run(broken)
    assert status == 1
    assert row(output, "cost_term always_nan", "check_cost_term_returns_one_finite_cost_per_candidate") == (
        "FAILED: cost_term 'always_nan' breaks check_cost_term_returns_one_finite_cost_per_candidate: "
        "tick 0: cost is nan for admissible candidate 0; expected finite values: "
        "return a (K,) float array with one finite cost per row of context.candidates"
    )
    assert row(output, "cost_term always_nan", "check_cost_term_is_deterministic") == "passed"
    assert row(output, "cost_term always_nan", "check_cost_term_scores_each_candidate_on_its_own") == "passed"


def test_a_declared_failure_is_an_xfail_with_its_reason(broken):
    _, output = run(broken)
    assert (
        row(output, "cost_term known_nan", "check_cost_term_returns_one_finite_cost_per_candidate")
        == "xfail: NaN until the map is loaded"
    )


def test_a_declared_failure_that_passes_fails(broken):
    _, output = run(broken)
    assert row(output, "cost_term stale_declaration", "check_cost_term_is_deterministic") == (
        "FAILED: expected to fail (random tie-breaking) but passed"
    )


def test_a_component_needing_parameters_is_reported_not_checked(broken):
    _, output = run(broken)
    assert row(output, "cost_term needs_map", "builds_with_default_parameters") == (
        "not checked: needs parameters without defaults (map_file): give it some in a test of its own"
    )


def test_a_plugin_that_does_not_import_is_named_with_its_error(broken):
    _, output = run(broken)
    assert "  needs_libfoo = navkit_broken_import: does not import" in output.splitlines()
    assert row(output, "plugin needs_libfoo", "loads") == (
        'FAILED: Error importing plugin "needs_libfoo" (navkit_broken_import, from distribution navkit-broken 1.0): '
        "ImportError: needs libfoo, which is not installed"
    )


def test_a_plugin_that_registers_nothing_fails(broken):
    _, output = run(broken)
    assert "  idle = navkit_broken_idle: registers no component" in output.splitlines()
    assert row(output, "plugin idle", "registers_a_component") == (
        'FAILED: plugin "idle" (navkit_broken_idle) registers no component: no register_* hook returned anything; '
        "return a list of component classes from a function marked @navkit.hookimpl and named for a registration "
        "hook (register_trajectory_generators, register_predictors, register_constraints, register_cost_terms, "
        "register_selectors, register_planners, register_sensors, register_motion_models, register_scenarios)"
    )


def test_a_plugin_that_forgot_the_marker_is_asked_about_it_not_told_it_registers_nothing(installed):
    unmarked = GOOD_SOURCE.replace("@navkit.hookimpl\n", "")
    installed("navkit-unmarked", {"unmarked": "navkit_unmarked"}, {"navkit_unmarked.py": unmarked})
    status, output = run("navkit-unmarked")
    assert status == 1
    assert row(output, "plugin unmarked", "loads") == (
        "FAILED: plugin 'navkit_unmarked' (navkit_unmarked): no function is marked as a hook, so navkit never calls "
        "register_cost_terms; did you mean to mark it with @navkit.hookimpl?"
    )
    assert "registers no component" not in output


def test_a_misspelt_hook_is_answered_with_the_closest_hook(installed):
    misspelt = GOOD_SOURCE.replace("def register_cost_terms", "def register_cost_term")
    installed("navkit-misspelt", {"misspelt": "navkit_misspelt"}, {"navkit_misspelt.py": misspelt})
    _, output = run("navkit-misspelt")
    cell = row(output, "plugin misspelt", "loads")
    assert cell.startswith(
        "FAILED: plugin 'navkit_misspelt' (navkit_misspelt): register_cost_term is marked @navkit.hookimpl but is not "
        "a navkit hook; did you mean 'register_cost_terms'? navkit's hooks: "
    )
    assert "unknown hook" not in cell


def test_the_summary_counts_every_row(broken):
    # always_nan 1 failure; known_nan 1 xfail; stale_declaration 1 xpass; the two plugins;
    # 5 + 5 + 5 passes of the three cost terms that build; needs_map not checked.
    _, output = run(broken)
    assert output.rstrip().splitlines()[-1] == "15 passed, 4 failed, 1 expected failure, 1 not checked"


def test_the_plugins_are_surveyed_in_entry_point_order(broken):
    survey = survey_plugin(broken)
    assert [(p.name, p.summary) for p in survey.plugins] == [
        ("costs", "cost_term always_nan, cost_term known_nan, cost_term needs_map, cost_term stale_declaration"),
        ("idle", "registers no component"),
        ("needs_libfoo", "does not import"),
    ]


def test_the_command_line_exits_1_on_a_failure(broken, capsys):
    assert main(["check-plugin", broken]) == 1
    assert "FAILED" in capsys.readouterr().out


def test_the_command_line_checks_navkits_own_plugins():
    # Every built-in but replay, which needs a recording, builds with its defaults.
    status, output = run("navkit")
    assert status == 0
    assert row(output, "motion_model replay", "builds_with_default_parameters").startswith(
        "not checked: needs parameters"
    )


#: The components whose docstrings say "Needs navkit[crowd]" (plugins/crowds.py, crowdnav.py,
#: agent_selectors.py): pysocialforce or pyrvo.
NEEDS_CROWD = {
    "selector orca",
    "selector social_force",
    "motion_model orca",
    "motion_model social_force",
    "motion_model crowdnav_circle_crossing",
}


@pytest.fixture
def without_the_crowd_extra(monkeypatch):
    """navkit[crowd] uninstalled, as far as importing goes: None in sys.modules makes
    ``import pyrvo`` (and pysocialforce) raise ImportError."""
    for module in ("pyrvo", "pysocialforce"):
        monkeypatch.setitem(sys.modules, module, None)


def test_without_an_extra_its_components_are_not_checked_and_the_run_passes(without_the_crowd_extra):
    status, output = run("navkit")
    assert status == 0
    assert "FAILED" not in output
    missing = [line for line in output.splitlines() if "not checked: needs navkit[crowd]" in line]
    assert {" ".join(line.split()[:2]) for line in missing} == NEEDS_CROWD
    assert row(output, "motion_model orca", "check_motion_model_generates_finite_positions") == (
        "not checked: needs navkit[crowd] (pyrvo is not installed)"
    )
    assert row(output, "selector social_force", "check_selector_is_deterministic") == (
        "not checked: needs navkit[crowd] (pysocialforce is not installed)"
    )
    summary = output.rstrip().splitlines()[-1]
    assert f", 0 failed, 0 expected failures, {len(missing) + 1} not checked" in summary  # + replay


EXTRA_SOURCE = '''
"""Cost terms needing modules that are not installed: one declared an extra, one not."""

from dataclasses import dataclass

import navkit
from navkit.errors import MissingExtraError


@dataclass(frozen=True)
class OnTheGpu(navkit.CostTerm):
    """Costs computed on a GPU: needs navkit-heavy[gpu]."""

    name = "on_the_gpu"

    def cost(self, context):
        raise MissingExtraError(f"cost term {self.name!r}", "cupy", "gpu", distribution="navkit-heavy")


@dataclass(frozen=True)
class Undeclared(navkit.CostTerm):
    """Imports a module no extra of its distribution provides."""

    name = "undeclared"

    def cost(self, context):
        import not_a_module_anywhere  # noqa: F401

        return context.candidates[:, 0]


@navkit.hookimpl
def register_cost_terms():
    return [OnTheGpu, Undeclared]
'''


def test_a_plugins_own_extra_is_named_and_a_plain_import_error_still_fails(installed):
    installed("navkit-heavy", {"heavy": "navkit_heavy"}, {"navkit_heavy.py": EXTRA_SOURCE})
    status, output = run("navkit-heavy")
    assert status == 1  # the undeclared import is a failure
    assert row(output, "cost_term on_the_gpu", "check_cost_term_is_deterministic") == (
        "not checked: needs navkit-heavy[gpu] (cupy is not installed)"
    )
    assert row(output, "cost_term undeclared", "check_cost_term_is_deterministic") == (
        "FAILED: ModuleNotFoundError: No module named 'not_a_module_anywhere'"
    )


def test_the_pytest_plugin_skips_a_check_whose_extra_is_missing(pytester, installed):
    installed("navkit-heavy", {"heavy": "navkit_heavy"}, {"navkit_heavy.py": EXTRA_SOURCE})
    result = pytester.runpytest(
        "-p", "navkit.testing.pytest_plugin", "--navkit-check", "navkit-heavy", "-k", "deterministic", "-rs"
    )
    result.assert_outcomes(skipped=1, failed=1, deselected=10)
    result.stdout.fnmatch_lines(["*cost_term on_the_gpu: needs navkit-heavy[[]gpu[]] (cupy is not installed)*"])


def test_an_unknown_name_is_one_line_listing_the_distributions_that_declare_plugins(installed, capsys):
    installed("navkit-straight", {"straight": "navkit_straight"}, {"navkit_straight.py": GOOD_SOURCE})
    assert main(["check-plugin", "navkit-straigth"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (
        "navkit: error: check-plugin 'navkit-straigth': no installed distribution or importable module has this name; "
        "did you mean 'navkit-straight'?; distributions declaring navkit entry points: navkit, navkit-straight\n"
    )


def test_a_distribution_declaring_no_navkit_entry_point_is_bad_input(installed, capsys):
    installed("navkit-docs-only", {}, {})
    assert main(["check-plugin", "navkit-docs-only"]) == 2
    assert capsys.readouterr().err == (
        "navkit: error: check-plugin 'navkit-docs-only': distribution navkit-docs-only 1.0 declares no entry point "
        "in the 'navkit' group; distributions declaring navkit entry points: navkit\n"
    )


def test_check_plugin_and_the_pytest_plugin_share_one_list_of_checks(broken):
    ids = [p.test_id for p in planned_checks(survey_plugin(broken))]
    assert ids[:2] == ["cost_term-always_nan-check_name_is_valid", "cost_term-always_nan-check_has_docstring"]
    assert ids[-2:] == ["plugin-idle-registers_a_component", "plugin-needs_libfoo-loads"]


# --- the opt-in pytest plugin -----------------------------------------------------------------


@pytest.fixture(scope="module")
def builtins_imported() -> None:
    """navkit's built-ins imported before pytester takes its snapshot of sys.modules: it
    drops what a test imported, and some extension modules the built-ins import load
    only once per process."""
    navkit.load_plugins(load_external=False)


@pytest.fixture
def plugin_project(builtins_imported: None, pytester: pytest.Pytester) -> pytest.Pytester:
    """An inner project with one plain test, the navkit-broken and navkit-straight
    distributions installed in it, and its ini naming navkit-broken for the plugin."""
    site = pytester.mkdir("site")
    install_distribution(
        site, "navkit-straight", "1.0", {"straight": "inner_straight"}, {"inner_straight.py": GOOD_SOURCE}
    )
    install_distribution(
        site,
        "navkit-broken",
        "1.0",
        {"costs": "inner_broken_costs", "needs_libfoo": "inner_broken_import", "idle": "inner_broken_idle"},
        {
            "inner_broken_costs.py": BROKEN_COSTS_SOURCE,
            "inner_broken_import.py": 'raise ImportError("needs libfoo, which is not installed")\n',
            "inner_broken_idle.py": '"""Forgot its hooks."""\n',
        },
    )
    pytester.syspathinsert(site)
    pytester.makeini("[pytest]\nnavkit_check_plugin = navkit-broken\n")
    pytester.mkpydir("tests")
    (pytester.path / "tests" / "test_plain.py").write_text("def test_plain():\n    pass\n")
    return pytester


def test_the_plugin_adds_one_test_per_component_and_check(plugin_project):
    result = plugin_project.runpytest("-p", "navkit.testing.pytest_plugin", "-v", "-rxs")
    result.stdout.fnmatch_lines_random(
        [
            "navkit-broken::test_navkit_conformance[[]cost_term-always_nan-check_cost_term_is_deterministic[]] PASSED*",
            (
                "navkit-broken::test_navkit_conformance"
                "[[]cost_term-always_nan-check_cost_term_returns_one_finite_cost_per_candidate[]] FAILED*"
            ),
            (
                "navkit-broken::test_navkit_conformance"
                "[[]cost_term-known_nan-check_cost_term_returns_one_finite_cost_per_candidate[]] XFAIL*"
            ),
            "navkit-broken::test_navkit_conformance[[]plugin-needs_libfoo-loads[]] FAILED*",
            "navkit-broken::test_navkit_conformance[[]plugin-idle-registers_a_component[]] FAILED*",
            "navkit-broken::test_navkit_conformance[[]cost_term-needs_map-builds_with_default_parameters[]] SKIPPED*",
        ]
    )
    # As check-plugin counts: 15 checks pass (and the plain test); always_nan's finite
    # check, stale_declaration's strict xpass and the two plugins fail.
    result.assert_outcomes(passed=16, failed=4, xfailed=1, skipped=1)


def test_a_declared_failure_is_a_strict_xfail_with_its_reason(plugin_project):
    result = plugin_project.runpytest(
        "-p", "navkit.testing.pytest_plugin", "-rxX", "-k", "known_nan or stale_declaration"
    )
    result.stdout.fnmatch_lines_random(
        [
            (
                "XFAIL navkit-broken::test_navkit_conformance"
                "[[]cost_term-known_nan-check_cost_term_returns_one_finite_cost_per_candidate[]] "
                "- NaN until the map is loaded"
            ),
            "*[[]XPASS(strict)[]] random tie-breaking",
        ]
    )


def test_a_failure_reads_as_the_broken_rule(plugin_project):
    result = plugin_project.runpytest("-p", "navkit.testing.pytest_plugin", "-k", "always_nan and finite")
    result.assert_outcomes(failed=1, deselected=21)
    result.stdout.fnmatch_lines(
        [
            "cost_term 'always_nan' breaks check_cost_term_returns_one_finite_cost_per_candidate: "
            "tick 0: cost is nan for admissible candidate 0; expected finite values: "
            "return a (K,) float array with one finite cost per row of context.candidates"
        ]
    )


def test_without_the_plugin_nothing_is_added(plugin_project):
    result = plugin_project.runpytest("-W", "ignore::pytest.PytestConfigWarning")
    result.assert_outcomes(passed=1)


def test_ini_targets_stay_out_of_a_run_that_names_a_file(plugin_project):
    result = plugin_project.runpytest("-p", "navkit.testing.pytest_plugin", "tests/test_plain.py")
    result.assert_outcomes(passed=1)


def test_a_target_on_the_command_line_joins_every_run(plugin_project):
    result = plugin_project.runpytest(
        "-p", "navkit.testing.pytest_plugin", "--navkit-check", "navkit-straight", "tests/test_plain.py", "-v"
    )
    result.stdout.fnmatch_lines(
        ["navkit-straight::test_navkit_conformance[[]cost_term-straightness-check_name_is_valid[]] PASSED*"]
    )
    result.assert_outcomes(passed=7)


def test_an_unknown_target_is_a_usage_error_of_one_line(plugin_project):
    result = plugin_project.runpytest("-p", "navkit.testing.pytest_plugin", "--navkit-check", "navkit-nope")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(
        ["ERROR: check-plugin 'navkit-nope': no installed distribution or importable module has this name*"]
    )
