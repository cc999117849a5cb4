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


def _rem(css: str, rule: str, prop: str) -> float:
    """The first ``prop: N rem`` of ``rule`` in a stylesheet [rem]."""
    match = re.search(re.escape(rule) + r"\s*\{[^}]*?" + re.escape(prop) + r":\s*([0-9.]+)rem", css)
    assert match, f"no {rule} {{{prop}: ...rem}} in the stylesheet"
    return float(match.group(1))


def test_site_is_in_material_with_a_content_column_that_holds_100_characters_of_code(site):
    """The column's width at a 1440 px window, from the built stylesheets: the grid (at most
    its max-width), less the one sidebar (toc.integrate puts the table of contents in the
    navigation) and the content's margins; at that width the root font is 125 % of 16 px.
    A code line is 0.68 rem per character times Roboto Mono's advance, 0.6 em, plus the
    block's padding (1.18 em each side). Material's own grid (61 rem, two sidebars) leaves
    688 px, less than the 848 px of a 100-character line; the site's must hold it."""
    page = _page(site, "reference/cli.md")
    assert 'name="generator" content="mkdocs-' in page and "mkdocs-material-" in page
    assert '"toc.integrate"' in page and "md-sidebar--secondary" not in page
    (material_css,) = (site / "assets" / "stylesheets").glob("main.*.min.css")
    material = material_css.read_text(encoding="utf-8")
    ours = (site / "stylesheets" / "site.css").read_text(encoding="utf-8")
    stylesheets = re.findall(r'<link rel="stylesheet" href="([^"]+)"', page)
    assert stylesheets.index("../../stylesheets/site.css") > stylesheets.index(
        f"../../assets/stylesheets/{material_css.name}"
    )

    px_per_rem, window_px = 1.25 * 16, 1440
    sidebar_rem = _rem(material, ".md-sidebar", "width")
    margins_rem = 2 * _rem(material, ".md-content__inner", "margin-left")
    line_px = (100 * 0.68 * 0.6 + 2 * 1.1764705882 * 0.68) * px_per_rem

    def column_px(grid_rem: float, sidebars: int) -> float:
        return min(grid_rem * px_per_rem, window_px) - (sidebars * sidebar_rem + margins_rem) * px_per_rem

    assert _rem(material, ".md-grid", "max-width") == 61
    assert column_px(61, sidebars=2) == pytest.approx(688) and line_px == pytest.approx(848, abs=1)
    assert column_px(_rem(ours, ".md-grid", "max-width"), sidebars=1) > line_px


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
