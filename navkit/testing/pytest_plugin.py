"""An opt-in pytest plugin: the checks of ``navkit check-plugin``, one test each.

It is off until a test suite asks for it, with ``-p navkit.testing.pytest_plugin`` (on
the command line or in ``addopts``) or ``pytest_plugins = ["navkit.testing.pytest_plugin"]``
in a top-level conftest; navkit declares no ``pytest11`` entry point, so it never loads
into anyone else's pytest. Then name what to check, a distribution or a module, as
``navkit check-plugin`` takes it::

    [tool.pytest.ini_options]
    addopts = "-p navkit.testing.pytest_plugin"
    navkit_check_plugin = ["navkit-example-plugin"]

or once, on the command line: ``pytest -p navkit.testing.pytest_plugin --navkit-check
navkit-example-plugin``. Each (component, check) pair becomes a test
``<target>::test_navkit_conformance[<kind>-<name>-<check>]``, so ``-k <check name>``
selects a rule; a check the component declares it fails (its ``expected_failures``) is
``xfail(strict=True)`` with the declared reason; a component that cannot be built with
its defaults, or whose check needs an optional extra that is not installed
(:class:`navkit.errors.MissingExtraError`), is skipped with the reason; a plugin that does not import or registers
nothing is a failing ``plugin-<name>-loads`` or ``plugin-<name>-registers_a_component``.

The tests come from :func:`navkit.testing.check_plugin.planned_checks`, the list
``navkit check-plugin`` runs. Targets named in the ini file join a run that collects a
directory (``pytest``, ``pytest tests``), not one that names files or tests
(``pytest tests/test_x.py``); targets given with ``--navkit-check`` join every run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from navkit.errors import NavkitError
from navkit.testing.check_plugin import not_checked_reason, planned_checks, survey_plugin
from navkit.testing.conformance import ConformanceError

INI_OPTION = "navkit_check_plugin"
TEST_NAME = "test_navkit_conformance"


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("navkit", "navkit conformance checks")
    group.addoption(
        "--navkit-check",
        action="append",
        default=[],
        metavar="DIST_OR_MODULE",
        dest="navkit_check",
        help="run navkit's conformance checks on every component this distribution or module registers (repeatable)",
    )
    parser.addini(
        INI_OPTION,
        type="linelist",
        default=[],
        help="distributions or modules whose components get navkit's conformance checks when a directory is collected",
    )


def _collects_a_directory(config: pytest.Config) -> bool:
    here = config.invocation_params.dir
    return any((here / arg.split("::")[0]).is_dir() for arg in config.args)


def _targets(config: pytest.Config) -> list[str]:
    targets = list(config.getoption("navkit_check"))
    if _collects_a_directory(config):
        targets += config.getini(INI_OPTION)
    return list(dict.fromkeys(targets))  # in order, once each


class NavkitPluginChecks(pytest.Collector):
    """The checks of one target (a distribution or a module)."""

    def collect(self) -> list[pytest.Item]:
        return []  # filled in by pytest_collection_modifyitems

    def reportinfo(self) -> tuple[Path, int, str]:
        return self.path, 0, self.name


class NavkitCheckItem(pytest.Item):
    """One planned check (:class:`navkit.testing.check_plugin.PlannedCheck`) as a test."""

    def __init__(self, *, planned: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.planned = planned
        if planned.run is None:
            self.add_marker(pytest.mark.skip(reason=f"{planned.component}: {planned.not_run}"))
        elif planned.expected_failure:
            self.add_marker(pytest.mark.xfail(reason=planned.expected_failure, strict=True))

    def runtest(self) -> None:
        try:
            self.planned.run()
        except Exception as exc:  # a component needing an optional extra that is not installed: not checked
            reason = not_checked_reason(exc)
            if not reason:
                raise
            pytest.skip(f"{self.planned.component}: {reason}")

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> Any:

        if isinstance(excinfo.value, (ConformanceError, NavkitError)):
            return str(excinfo.value)  # the broken rule or the refused plugin, by name: the traceback adds nothing
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self) -> tuple[Path, int, str]:
        return self.path, 0, f"{self.parent.name}: {self.planned.component}, {self.planned.check}"


@pytest.hookimpl(tryfirst=True)  # before -k, -m and --lf look at the items
def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list[pytest.Item]) -> None:

    for target in _targets(config):
        try:
            planned = planned_checks(survey_plugin(target))
        except NavkitError as exc:
            raise pytest.UsageError(str(exc)) from None
        collector = NavkitPluginChecks.from_parent(session, name=target, nodeid=target)
        items += [NavkitCheckItem.from_parent(collector, name=f"{TEST_NAME}[{p.test_id}]", planned=p) for p in planned]
