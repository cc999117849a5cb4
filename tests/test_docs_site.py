"""The documentation site builds in strict mode (a broken link, anchor or nav entry fails it),
and its generated reference pages name every command, hook, kind of component and built-in
component there is."""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import logging
import os
import re
import sys
from pathlib import Path

import pytest

import navkit
from conftest import require_extra
from navkit.cli import reference
from navkit.cli.main import build_parser
from navkit.plugin import hookspecs
from navkit.plugin.components import KINDS
from navkit.plugin.markers import PROJECT_NAME

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built with ``mkdocs build --strict`` into a temporary folder."""
    require_extra("mkdocs", "docs")
    from mkdocs.commands.build import build
    from mkdocs.config import load_config

    site_dir = tmp_path_factory.mktemp("site")
    warnings = _Warnings()
    logging.getLogger("mkdocs").addHandler(warnings)
    # Built from another working directory: nothing in mkdocs.yml or its hooks may depend on it.
    here = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("elsewhere"))
    try:
        build(load_config(str(ROOT / "mkdocs.yml"), strict=True, site_dir=str(site_dir)))
    except SystemExit as exc:  # mkdocs' Abort: strict mode met a warning
        pytest.fail(f"mkdocs build --strict failed: {exc}\n" + "\n".join(warnings.messages))
    finally:
        os.chdir(here)
        logging.getLogger("mkdocs").removeHandler(warnings)
    return site_dir


class _Warnings(logging.Handler):
    """The warnings mkdocs logs, for the failure message."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def _page(site: Path, path: str) -> str:
    """The text of a built page (``reference/cli.md`` is ``reference/cli/index.html``)."""
    html = site / path.removesuffix(".md") / "index.html"
    assert html.is_file(), f"the site has no page {path}"
    return html.read_text(encoding="utf-8")


def test_site_builds_in_strict_mode_with_the_home_page_and_every_reference_page(site):
    assert (site / "index.html").is_file()
    for path in reference.PAGES:
        _page(site, path)


def test_site_leaves_out_the_data_folders_but_keeps_the_figures(site):
    assert not list(site.rglob("*.csv")) and not list(site.rglob("*.py")) and not list(site.rglob("*.parquet"))
    assert (site / "reproduction" / "case_ii_20" / "trials.png").is_file()


def test_site_is_in_material_with_a_content_column_wider_than_materials(site):
    """Material's grid is 61rem; the site's stylesheet widens it, so that the CLI reference's
    default column and 100-character code lines fit (docs/stylesheets/site.css)."""
    page = _page(site, "reference/cli.md")
    assert 'name="generator" content="mkdocs-' in page and "mkdocs-material-" in page
    assert "stylesheets/site.css" in page
    css = (site / "stylesheets" / "site.css").read_text(encoding="utf-8")
    (width,) = re.findall(r"\.md-grid\s*\{\s*max-width:\s*([0-9.]+)rem;", css)
    assert float(width) > 61


def test_site_anchors_are_githubs(site):
    """The toc's slugify is navkit.cli.reference.slug (set by the site's hook), not Python-Markdown's own."""
    assert "## Reports: `--report DIR`" in (ROOT / "docs" / "sweeps.md").read_text(encoding="utf-8")
    # GitHub: lower case, ":" and "`" dropped, each space a "-"; Python-Markdown's own gives reports-report-dir.
    assert 'id="reports---report-dir"' in _page(site, "sweeps.md")


def test_site_hook_without_navkit_says_which_mkdocs_to_use(monkeypatch):
    """A mkdocs installed apart from navkit cannot generate the reference pages: the hook
    stops the build with one line naming the command that works."""
    require_extra("mkdocs", "docs")
    from mkdocs.exceptions import PluginError

    monkeypatch.setitem(sys.modules, "navkit.cli", None)  # import navkit.cli now fails
    spec = importlib.util.spec_from_file_location("site_hook_without_navkit", ROOT / "docs" / "_hooks" / "reference.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    with pytest.raises(PluginError) as error:
        hook.on_config(None)
    message = str(error.value)
    assert "\n" not in message and sys.executable in message
    assert message.startswith("docs/_hooks/reference.py: ") and message.endswith(".venv/bin/mkdocs build --strict")


def _commands(parser: argparse.ArgumentParser, prefix: str = "navkit") -> list[str]:
    """``navkit run``, ``navkit show preset``, ...: every command the parser takes, nested ones too."""
    names = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                names += [f"{prefix} {name}", *_commands(sub, f"{prefix} {name}")]
    return names


def test_cli_reference_names_every_command(site):
    text = _page(site, "reference/cli.md")
    commands = _commands(build_parser())
    assert {"navkit run", "navkit compare", "navkit sweep"} <= set(commands)
    for command in commands:
        assert f"<code>{command}</code>" in text, f"reference/cli.md has no entry for `{command}`"


def test_cli_reference_gives_every_argument_with_its_help():
    text = reference.cli_page()
    assert "`--trials TRIALS`" in text and "paired trials (default: 20, as the paper)" in text


def test_hooks_reference_names_every_hookspec(site):
    text = _page(site, "reference/hooks.md")
    specs = [
        name for name, fn in inspect.getmembers(hookspecs, inspect.isfunction) if hasattr(fn, f"{PROJECT_NAME}_spec")
    ]
    assert {"register_cost_terms", "tick"} <= set(specs)
    for name in specs:
        assert f'<h3 id="{name}">' in text, f"reference/hooks.md has no section for the hook {name}"
        assert f"{name}(" in text, f"reference/hooks.md does not give the signature of {name}"


def test_components_reference_names_every_kind_and_every_builtin_component(site):
    text = _page(site, "reference/components.md")
    for kind in KINDS:
        assert f'<h2 id="{kind}">' in text, f"reference/components.md has no section for the kind {kind}"
    registry = navkit.load_plugins(load_external=False).registry
    for kind in KINDS:
        for name in registry.names(kind):
            assert f'id="{reference.slug(f"{name} ({kind})")}"' in text, (
                f"reference/components.md has no entry for the {kind} {name}"
            )


def test_components_reference_gives_each_parameter_with_its_default():
    info = navkit.load_plugins(load_external=False).registry.get("trajectory_generator", "dwa_grid")
    table = "\n".join(reference.parameters_table(info))
    assert "| `linear_samples` | an integer | `11` |" in table


def test_docstring_fields_become_a_parameter_list_and_roles_code_spans():
    doc = """Something happened.

    :param now_s: the instant [s], see :class:`~navkit.plugin.robot.RobotState`.
    :return: nothing.
    """
    assert reference.docstring_markdown(doc) == (
        "Something happened.\n\nParameters:\n\n- `now_s`: the instant [s], see `RobotState`.\n\nReturns: nothing."
    )
