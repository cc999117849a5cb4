"""The navkit commands of the README's and the docs' code blocks are commands navkit takes.

A command written out (``$ navkit compare case_ii --planners conventional enhanced``) parses
with navkit's own parser as written: every command, option and choice exists and every
value reads. A synopsis (``navkit sweep SPEC.toml [--out DIR] ...``, with placeholders and
brackets) names only options its command has. Running them is left to the tests of each
command; this checks that none of them has gone stale.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from navkit.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# A synopsis, not a command to run: an optional part in brackets, alternatives, a repeat
# or an upper-case placeholder (SCENARIO, SPEC.toml, DIR); navkit[crowd] is an extra's name.
SYNOPSIS = re.compile(r"\[|\||\.\.\.|\b[A-Z][A-Z_]{2,}\b")


def _commands(page: Path) -> list[tuple[int, str]]:
    """(line number, command) for every navkit command in a code block of ``page``: a
    console block's ``$ `` lines (with the indented synopsis lines that continue them), a
    shell block's lines and each part of a ``&&`` chain, ``.venv/bin/`` dropped; and the
    commands of a table's first column that holds only commands (the README's table)."""
    text = page.read_text(encoding="utf-8")
    found = []
    for block in re.finditer(r"^```(\w*)\n(.*?)^```", text, flags=re.S | re.M):
        language, body = block.group(1), block.group(2).replace("\\\n", " ")
        first_line = text[: block.start()].count("\n") + 2
        lines = body.splitlines()
        for index, line in enumerate(lines):
            if language == "console":
                if not line.startswith("$ "):
                    continue
                line = line[2:]
                for more in lines[index + 1 :]:  # a synopsis wrapped onto indented lines
                    if not more.startswith(" ") or not more.strip().startswith("["):
                        break
                    line += " " + more.strip()
            elif language not in ("sh", "bash", ""):
                continue
            for part in line.split("&&"):
                command = re.sub(r"^\.venv/bin/", "", part.split(" # ")[0].strip())
                if command.startswith("navkit "):
                    found.append((first_line + index, command))
    for number, line in enumerate(text.splitlines(), start=1):  # a table's first column
        first_column = line.split(" | ")[0].removeprefix("| ")
        if first_column.startswith("`navkit ") and re.fullmatch(r"(`[^`]*`(, )?)+", first_column):
            found += [(number, span.replace("\\|", "|")) for span in re.findall(r"`(navkit [^`]*)`", first_column)]
    return found


CASES = [
    pytest.param(page, line, command, id=f"{page.relative_to(ROOT)}:{line}")
    for page in PAGES
    for line, command in _commands(page)
]


def test_the_readme_and_the_docs_show_navkit_commands():
    """The search finds the README's main job and the docs' examples (or the tests below test nothing)."""
    commands = [command for _, _, command in (case.values for case in CASES)]
    assert "navkit compare case_ii --planners conventional enhanced enhanced_safe --trials 20" in commands
    assert any(command.startswith("navkit sweep SPEC.toml [") for command in commands)
    assert len(commands) >= 20


def _subcommand(argv: list[str]) -> argparse.ArgumentParser:
    """The parser of ``argv``'s (possibly nested) command: ``show preset`` is ``show``'s ``preset``."""
    parser = build_parser()
    for word in argv:
        (choices,) = [
            action.choices for action in parser._actions if isinstance(action, argparse._SubParsersAction)
        ] or [None]
        if not choices or word not in choices:
            break
        parser = choices[word]
    return parser


@pytest.mark.parametrize(("page", "line", "command"), CASES)
def test_each_command_of_the_docs_is_one_navkit_takes(page, line, command):
    argv = shlex.split(command.replace("$", "X"))[1:]  # a shell variable ($s) becomes a plain value
    where = f"{page.relative_to(ROOT)}:{line}: {command}"
    if SYNOPSIS.search(command.replace("navkit[", "")):
        options = {word.split("=")[0] for word in re.findall(r"--[a-z][a-z-]*", command)}
        parser = _subcommand(argv)
        known = set(parser._option_string_actions)
        assert options <= known, f"{where}: no option {sorted(options - known)}; {parser.prog} takes {sorted(known)}"
        return
    error = io.StringIO()
    with contextlib.redirect_stderr(error), contextlib.redirect_stdout(io.StringIO()):
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            assert exc.code == 0, f"{where}: {error.getvalue().strip().splitlines()[-1]}"
