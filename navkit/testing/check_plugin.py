"""``navkit check-plugin``: what an installed plugin registers, and whether it conforms.

Given a distribution name (``navkit-example-plugin``) or a module name
(``navkit_example_plugin.cost_terms``), :func:`survey_plugin` finds the plugins it
stands for: the entry points of the ``navkit`` group the distribution declares, or the
entry points naming the module, or else the module itself as a plugin. Each is loaded on
its own into a fresh plugin manager beside navkit's built-ins (and no other external
plugin), and the components it registered are those the registry gains over the
built-ins alone.

:func:`planned_checks` turns the survey into one :class:`PlannedCheck` per (component,
conformance check) pair, plus one per plugin that fails to load or registers nothing,
and one per component that cannot be built with its default parameters.
:func:`check_plugin` runs them and prints a table; the opt-in pytest plugin
(:mod:`navkit.testing.pytest_plugin`) turns the same list into one test each.
"""

from __future__ import annotations

import copy
import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, TextIO

from navkit.assembly.loading import (
    BUILTIN_DISTRIBUTION,
    ENTRY_POINT_GROUP,
    load_plugins,
)
from navkit.assembly.parameters import parameters_of
from navkit.assembly.registry import ComponentInfo, ComponentRegistry
from navkit.errors import NavkitError, PluginError, did_you_mean, missing_extra
from navkit.plugin.hookspecs import REGISTRATION_HOOKS
from navkit.sim.scenario import load_scenario
from navkit.testing.conformance import (
    ConformanceError,
    checks_for,
    declared_expected_failures,
)

#: The kind shown for a plugin's own problems (it does not import, it registers nothing).
PLUGIN_KIND = "plugin"


@dataclass(frozen=True)
class SurveyedPlugin:
    """One plugin of the target and what it registered.

    name: the entry point's name (for a module checked without one, the module's name).
    value: what the entry point points at, ``module`` or ``module:attribute``.
    distribution: ``"name version"`` of the distribution declaring it, or None.
    components: what it registered, in the order ``navkit plugins`` lists them.
    error: why it could not be loaded (empty when it could): the import error, or what
        the plugin manager refused.
    """

    name: str
    value: str
    distribution: str | None
    components: tuple[ComponentInfo, ...] = ()
    error: str = ""

    @property
    def summary(self) -> str:
        """One line: what it registered, or what went wrong."""
        if self.error:
            return "does not import" if self.error.startswith("Error importing plugin") else "does not load"
        if not self.components:
            return "registers no component"
        return ", ".join(f"{info.kind} {info.name}" for info in self.components)


@dataclass(frozen=True)
class PluginSurvey:
    """The plugins one target stands for. ``registry`` holds the built-ins and every
    plugin of the target that loaded (None if they do not load together)."""

    target: str
    description: str
    plugins: tuple[SurveyedPlugin, ...]
    registry: ComponentRegistry | None = field(default=None, repr=False)
    registry_error: str = ""


@dataclass(frozen=True)
class PlannedCheck:
    """One row of ``navkit check-plugin``'s table, one test of the pytest plugin.

    kind, name: the component's (``plugin`` and the plugin's name for a plugin's
        own problems).
    check: the conformance check's name, or ``loads``, ``registers_a_component``,
        ``builds_with_default_parameters``.
    run: raises on failure; None when nothing can be run (``not_run`` says why).
    expected_failure: the reason the component declares for failing this check, or "".
    """

    kind: str
    name: str
    check: str
    run: Callable[[], None] | None
    expected_failure: str = ""
    not_run: str = ""

    @property
    def component(self) -> str:
        return f"{self.kind} {self.name}"

    @property
    def test_id(self) -> str:
        """``<kind>-<name>-<check>``, as :func:`~navkit.testing.conformance.parametrize_with_checks` names its tests."""
        return f"{self.kind}-{self.name}-{self.check}"


# --- finding the plugins --------------------------------------------------------------------


def _distribution_label(dist: importlib.metadata.Distribution | None) -> str | None:
    return f"{dist.metadata['Name']} {dist.version}" if dist is not None else None


def declaring_distributions() -> list[str]:
    """Names of the installed distributions that declare ``navkit`` entry points."""
    names = {
        ep.dist.metadata["Name"]
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
        if ep.dist is not None
    }
    return sorted(names, key=str.lower)


def _unknown(target: str, problem: str) -> NavkitError:
    known = declaring_distributions()
    return NavkitError(
        f"check-plugin {target!r}: {problem}{did_you_mean(target, known)}; "
        f"distributions declaring navkit entry points: {', '.join(known) or '(none)'}"
    )


def _module_exists(name: str) -> bool:
    """Whether ``name`` is a module to try importing: one that imports, or whose parent
    package exists but fails to import (loading it then reports the error)."""
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError as exc:  # a missing parent package, or one missing a dependency
        return exc.name is None or not (name == exc.name or name.startswith(exc.name + "."))
    except ValueError:  # an empty or relative name
        return False
    except Exception:  # the parent package fails to import: that is the plugin's error to report
        return True


def _entry_points_of(target: str) -> tuple[str, list[importlib.metadata.EntryPoint]] | None:
    """(description, entry points) of the distribution or else the module ``target``
    names, None if neither declares or is named by any."""
    try:
        dist = importlib.metadata.distribution(target)
    except (importlib.metadata.PackageNotFoundError, ValueError):
        dist = None
    declared = (
        sorted(dist.entry_points.select(group=ENTRY_POINT_GROUP), key=lambda e: e.name) if dist is not None else []
    )
    if declared:
        return f"distribution {_distribution_label(dist)}", declared
    pointing = [ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.module == target]
    if pointing:
        return f"module {target}", sorted(pointing, key=lambda e: e.name)
    if dist is not None and not _module_exists(target):
        raise _unknown(
            target,
            f"distribution {_distribution_label(dist)} declares no entry point in the {ENTRY_POINT_GROUP!r} group",
        )
    return None


def _load_entry_point(ep: importlib.metadata.EntryPoint) -> object:
    label = _distribution_label(ep.dist)
    try:
        return ep.load()
    except (Exception, SystemExit) as exc:  # a plugin's own import error, whatever its type
        raise PluginError(
            f'Error importing plugin "{ep.name}" ({ep.value}, from distribution {label or "unknown"}): '
            f"{type(exc).__name__}: {exc}"
        ) from exc


def _load_module(name: str) -> object:
    try:
        return importlib.import_module(name)
    except (Exception, SystemExit) as exc:
        raise PluginError(f'Error importing plugin "{name}" ({name}, in-process): {type(exc).__name__}: {exc}') from exc


def _survey_one(
    name: str, value: str, distribution: str | None, load: Callable[[], object], builtin_keys: set[tuple[str, str]]
) -> tuple[SurveyedPlugin, object | None]:
    try:
        plugin = load()
        registry = load_plugins(load_external=False, plugins=[plugin]).registry
    except NavkitError as exc:
        return SurveyedPlugin(name, value, distribution, error=str(exc)), None
    gained = tuple(info for info in registry if (info.kind, info.name) not in builtin_keys)
    return SurveyedPlugin(name, value, distribution, gained), plugin


def survey_plugin(target: str) -> PluginSurvey:
    """The plugins ``target`` (a distribution or a module name) stands for, each loaded
    beside the built-ins alone, and what each registered.

    Raises :class:`~navkit.errors.NavkitError` for a name that is neither a distribution
    declaring ``navkit`` entry points nor an importable module; a plugin that does not
    import or load is reported in its :class:`SurveyedPlugin`, not raised.
    """
    builtins = load_plugins(load_external=False)
    builtin_keys = {(info.kind, info.name) for info in builtins.registry}
    found = _entry_points_of(target)
    if found is None and not _module_exists(target):
        raise _unknown(target, "no installed distribution or importable module has this name")
    surveyed: list[SurveyedPlugin] = []
    loaded: list[object] = []
    if found is None:  # a module no entry point names: the module itself is the plugin
        description = f"module {target} (no entry point names it; checked as a plugin in-process)"
        one, plugin = _survey_one(target, target, None, lambda: _load_module(target), builtin_keys)
        surveyed.append(one)
        loaded += [plugin] if plugin is not None else []
    else:
        description, eps = found
        for ep in eps:
            dist_name = ep.dist.metadata["Name"] if ep.dist is not None else None
            label = _distribution_label(ep.dist)
            if dist_name is not None and dist_name.lower() == BUILTIN_DISTRIBUTION:
                # navkit's own plugins are already beside themselves: read them off the built-ins.
                mine = tuple(info for info in builtins.registry if info.plugin == ep.name)
                surveyed.append(SurveyedPlugin(ep.name, ep.value, label, mine))
                continue
            one, plugin = _survey_one(ep.name, ep.value, label, lambda ep=ep: _load_entry_point(ep), builtin_keys)
            surveyed.append(one)
            loaded += [plugin] if plugin is not None else []
    try:
        registry = load_plugins(load_external=False, plugins=loaded).registry
        error = ""
    except NavkitError as exc:  # each loads alone, not together (two claim one name)
        registry, error = None, str(exc)
    return PluginSurvey(target, description, tuple(surveyed), registry, error)


# --- what to check --------------------------------------------------------------------------


def _raise(error: Exception) -> Callable[[], None]:
    def run() -> None:
        raise error

    return run


def _scenario_check(info: ComponentInfo, survey: PluginSurvey) -> Callable[[], None]:
    def run() -> None:
        if survey.registry is None:
            raise PluginError(f"the plugins of {survey.target!r} do not load together: {survey.registry_error}")
        load_scenario(info.target, survey.registry)

    return run


def _component_checks(info: ComponentInfo, survey: PluginSurvey) -> list[PlannedCheck]:

    if info.kind == "scenario":
        return [PlannedCheck(info.kind, info.name, "check_scenario_file_loads", _scenario_check(info, survey))]
    required = [p.name for p in parameters_of(info.target).values() if p.required]
    if required:
        reason = f"needs parameters without defaults ({', '.join(required)}): give it some in a test of its own"
        return [PlannedCheck(info.kind, info.name, "builds_with_default_parameters", None, not_run=reason)]
    try:
        component = info.target()
    except Exception as exc:  # defaults its own __post_init__ refuses
        error = PluginError(
            f"{info.kind} {info.name!r} cannot be built with its default parameters: {type(exc).__name__}: {exc}"
        )
        return [PlannedCheck(info.kind, info.name, "builds_with_default_parameters", _raise(error))]
    try:
        declared = declared_expected_failures(component)
    except ValueError as exc:
        return [PlannedCheck(info.kind, info.name, "declares_expected_failures", _raise(PluginError(str(exc))))]
    planned = []
    for check in checks_for(component):

        def run(check: Any = check) -> None:
            check(copy.deepcopy(component))

        planned.append(PlannedCheck(info.kind, info.name, check.__name__, run, declared.get(check.__name__, "")))
    return planned


def planned_checks(survey: PluginSurvey) -> list[PlannedCheck]:
    """Every check to run on the target: per plugin, in entry-point order, a failing
    ``loads`` or ``registers_a_component`` if it did not load or registered nothing,
    else each component's conformance checks (a scenario file: that it loads)."""
    planned: list[PlannedCheck] = []
    for plugin in survey.plugins:
        if plugin.error:
            planned.append(PlannedCheck(PLUGIN_KIND, plugin.name, "loads", _raise(PluginError(plugin.error))))
        elif not plugin.components:
            error = PluginError(
                f'plugin "{plugin.name}" ({plugin.value}) registers no component: no register_* hook returned '
                f"anything; return a list of component classes from a function marked @navkit.hookimpl and named for a "
                f"registration hook ({', '.join(REGISTRATION_HOOKS)})"
            )
            planned.append(PlannedCheck(PLUGIN_KIND, plugin.name, "registers_a_component", _raise(error)))
        for info in plugin.components:
            planned += _component_checks(info, survey)
    return planned


# --- running and reporting ------------------------------------------------------------------


@dataclass(frozen=True)
class CheckResult:
    """A planned check after running: ``result`` is passed, failed, xfail, xpass or not_run."""

    planned: PlannedCheck
    result: str
    detail: str = ""

    @property
    def failed(self) -> bool:
        return self.result in ("failed", "xpass")

    def cell(self) -> str:
        """The table's RESULT cell."""
        if self.result == "passed":
            return "passed"
        if self.result == "xfail":
            return f"xfail: {self.planned.expected_failure}"
        if self.result == "xpass":
            return f"FAILED: expected to fail ({self.planned.expected_failure}) but passed"
        if self.result == "not_run":
            return f"not checked: {self.detail}"
        return f"FAILED: {self.detail}"


def _first_line(exc: BaseException) -> str:
    """The error's first line; navkit's own errors (a broken rule, a plugin refused) speak
    for themselves, any other is prefixed with its type."""

    lines = str(exc).strip().splitlines()
    first = lines[0] if lines else ""
    return (
        first
        if isinstance(exc, (ConformanceError, NavkitError)) and first
        else f"{type(exc).__name__}: {first}".rstrip(": ")
    )


def not_checked_reason(exc: BaseException) -> str:
    """Why a check that raised ``exc`` was not run at all (its component needs an optional
    extra that is not installed: ``"needs navkit[crowd] (pyrvo is not installed)"``), or
    "" when it failed."""
    extra = missing_extra(exc)
    return f"needs {extra.requirement} ({extra.module} is not installed)" if extra is not None else ""


def run_planned(planned: PlannedCheck) -> CheckResult:
    """Run one planned check and judge it, strict about expected failures."""
    if planned.run is None:
        return CheckResult(planned, "not_run", planned.not_run)
    try:
        planned.run()
    except Exception as exc:  # a check fails by raising; a component may raise anything
        reason = not_checked_reason(exc)
        if reason:
            return CheckResult(planned, "not_run", reason)
        return CheckResult(planned, "xfail" if planned.expected_failure else "failed", _first_line(exc))
    return CheckResult(planned, "xpass" if planned.expected_failure else "passed")


def _table(results: Iterable[CheckResult]) -> list[str]:
    rows = [(r.planned.component, r.planned.check, r.cell()) for r in results]
    header = ("COMPONENT", "CHECK", "RESULT")
    widths = [max(len(header[i]), *(len(row[i]) for row in rows)) if rows else len(header[i]) for i in range(2)]
    return ["  ".join((row[0].ljust(widths[0]), row[1].ljust(widths[1]), row[2])).rstrip() for row in (header, *rows)]


def check_plugin(target: str, stream: TextIO | None = None) -> int:
    """Check every component ``target`` (a distribution or a module name) registers and
    print what each plugin registered and the table of results to ``stream``.

    Returns 0 when everything passed (expected failures allowed; a component needing a
    parameter, or an optional extra that is not installed, is not checked), 1 on any
    failure: a check that failed, an expected failure that passed, a plugin that does not
    import, does not load or registers nothing. Raises :class:`~navkit.errors.NavkitError` for
    an unknown target (the command line exits with status 2).
    """
    stream = stream if stream is not None else sys.stdout
    survey = survey_plugin(target)
    print(f"{survey.description}: {len(survey.plugins)} plugin{'s' if len(survey.plugins) != 1 else ''}", file=stream)
    for plugin in survey.plugins:
        print(f"  {plugin.name} = {plugin.value}: {plugin.summary}", file=stream)
    results = [run_planned(p) for p in planned_checks(survey)]
    print(file=stream)
    for line in _table(results):
        print(line, file=stream)
    failed = sum(r.failed for r in results)
    passed, xfail, not_run = (sum(r.result == key for r in results) for key in ("passed", "xfail", "not_run"))
    summary = f"{passed} passed, {failed} failed, {xfail} expected failure{'' if xfail == 1 else 's'}"
    print(f"\n{summary}{f', {not_run} not checked' if not_run else ''}", file=stream)
    return 1 if failed else 0


__all__ = [
    "CheckResult",
    "PlannedCheck",
    "PluginSurvey",
    "SurveyedPlugin",
    "check_plugin",
    "declaring_distributions",
    "not_checked_reason",
    "planned_checks",
    "run_planned",
    "survey_plugin",
]
