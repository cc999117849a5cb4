"""The reference pages of the documentation site, written from the code itself: every
command of the command line (from :func:`navkit.cli.main.build_parser`), every hook (from
:mod:`navkit.plugin.hookspecs`) and every kind of component (from :data:`navkit.plugin.components.KINDS`)
with the built-in components and their parameters.

Each ``*_page`` function returns one Markdown page; :func:`pages` maps each page's path in
the site to its text. The site's build (``mkdocs build``, through ``docs/_hooks/reference.py``)
adds them, so a new command, hook, kind or component appears without anyone writing it
down, and a docstring is the one place its documentation lives.
"""

from __future__ import annotations

import argparse
import inspect
import re
import textwrap
import types
from collections.abc import Callable, Iterator
from typing import Any

import tomlkit

from navkit.assembly.loading import load_plugins
from navkit.assembly.registry import (
    ComponentInfo,
    ComponentRegistry,
    describe_parameters,
    plain_value,
)
from navkit.cli.main import build_parser
from navkit.plugin import components, hookspecs
from navkit.plugin.components import KINDS
from navkit.plugin.hookspecs import REGISTRATION_HOOKS
from navkit.plugin.markers import PROJECT_NAME

#: The rows of a component's parameter table: dicts with ``name``, ``type``, ``required``,
#: ``default``, ``unit`` and ``doc`` (the rows of ``navkit plugins --json``).
parameter_rows: Callable[[ComponentInfo], list[dict[str, Any]]] = describe_parameters

#: Width of the usage lines on the command-line page (the terminal's width would vary).
USAGE_WIDTH = 88


# --- docstrings -----------------------------------------------------------------------


_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj|ref):`(~?)([^`]+)`")
_FIELD = re.compile(r"^:(param|parameter|arg|return|returns|raises?|rtype)\b\s*([^:]*):\s*(.*)$")
_CODE_SPAN = re.compile(r"(`+)(.+?)\1")


def _inline(text: str) -> str:
    """reST inline markup as Markdown: roles and ``literals`` become code spans."""
    text = _ROLE.sub(lambda m: f"`{m.group(2).rsplit('.', 1)[-1] if m.group(1) else m.group(2)}`", text)
    return re.sub(r"``(.+?)``", r"`\1`", text)


def _escape_html(text: str) -> str:
    """``<`` and ``>`` outside code spans as entities (``<error>`` is text, not a tag)."""
    parts = []
    last = 0
    for m in _CODE_SPAN.finditer(text):
        parts.append(text[last : m.start()].replace("<", "&lt;").replace(">", "&gt;"))
        parts.append(m.group(0))
        last = m.end()
    parts.append(text[last:].replace("<", "&lt;").replace(">", "&gt;"))
    return "".join(parts)


def docstring_markdown(doc: str | None) -> str:
    """A docstring (reST as navkit writes it) as Markdown: roles and literals as code
    spans, ``::`` literal blocks fenced, and ``:param x:`` / ``:return:`` fields as a list."""
    if not doc:
        return ""
    lines = inspect.cleandoc(doc).splitlines()
    out: list[str] = []
    fields: list[tuple[str, str, str]] = []  # (field, name, text)
    i = 0
    while i < len(lines):
        line = lines[i]
        field = _FIELD.match(line.strip()) if not line.startswith(" ") else None
        if field:
            text = [field.group(3)]
            i += 1
            while i < len(lines) and lines[i].startswith(" ") and lines[i].strip():
                text.append(lines[i].strip())
                i += 1
            fields.append((field.group(1), field.group(2).strip(), " ".join(text)))
            continue
        if fields and line.strip():  # prose after the fields: write the fields out first
            if out and out[-1].strip():
                out.append("")
            out.extend(_fields_markdown(fields))
            out.append("")
            fields = []
        if fields and not line.strip():
            i += 1
            continue
        if line.rstrip().endswith("::"):
            # "text::" introduces the block as "text:"; a "::" on its own or after a space is dropped.
            head = line.rstrip()[:-2]
            head = head.rstrip() if not head or head.endswith(" ") else head + ":"
            if head.strip():
                out.append(_escape_html(_inline(head)))
            i += 1
            block: list[str] = []
            while i < len(lines) and (not lines[i].strip() or lines[i].startswith(" ")):
                block.append(lines[i])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            out.extend(["", "```text", textwrap.dedent("\n".join(block)).strip("\n"), "```", ""])
            continue
        out.append(_escape_html(_inline(line)))
        i += 1
    if fields:
        if out and out[-1].strip():
            out.append("")
        out.extend(_fields_markdown(fields))
    return "\n".join(out).strip()


def _fields_markdown(fields: list[tuple[str, str, str]]) -> list[str]:
    """``:param x:`` fields as a list under "Parameters:", then the others, one line each."""
    parameters = [
        f"- `{name}`: {_escape_html(_inline(text))}"
        for field, name, text in fields
        if field in ("param", "parameter", "arg")
    ]
    lines = ["Parameters:", "", *parameters, ""] if parameters else []
    for field, name, text in fields:
        text = _escape_html(_inline(text))
        if field in ("return", "returns"):
            lines += [f"Returns: {text}", ""]
        elif field.startswith("raise"):
            lines += [f"Raises `{name}`: {text}", ""]
        elif field == "rtype":
            lines += [f"Return type: {text}", ""]
    return lines[:-1]


def _cell(text: Any) -> str:
    """Text for one cell of a Markdown table: on one line, its pipes escaped (a code span's
    pipes need none: the table does not split inside one)."""
    text = _escape_html(_inline(" ".join(str(text).split())))
    parts, last = [], 0
    for m in _CODE_SPAN.finditer(text):
        parts += [text[last : m.start()].replace("|", "\\|"), m.group(0)]
        last = m.end()
    return "".join(parts) + text[last:].replace("|", "\\|")


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def _code(text: str) -> str:
    """``text`` as a code span, with a fence longer than any backtick run inside."""
    longest = max((len(run) for run in re.findall(r"`+", text)), default=0)
    fence = "`" * (longest + 1)
    return f"{fence} {text} {fence}" if longest else f"`{text}`"


# --- signatures -------------------------------------------------------------------------


class _Annotation:
    """An annotation written as its source text (``from __future__ import annotations``
    keeps them as strings; inspect would print them quoted)."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _annotation_text(annotation: Any) -> Any:
    if annotation is inspect.Parameter.empty:
        return annotation
    if isinstance(annotation, str):
        return _Annotation(annotation.strip("'\""))
    return _Annotation(inspect.formatannotation(annotation))


def signature(function: Callable[..., Any], name: str | None = None) -> str:
    """``name(parameters) -> return`` with the annotations as the source writes them."""
    sig = inspect.signature(function)
    sig = sig.replace(
        parameters=[p.replace(annotation=_annotation_text(p.annotation)) for p in sig.parameters.values()],
        return_annotation=_annotation_text(sig.return_annotation),
    )
    return f"{name or function.__name__}{sig}"


# --- the command line -----------------------------------------------------------------


def _subcommands(parser: argparse.ArgumentParser) -> Iterator[tuple[str, str, argparse.ArgumentParser]]:
    """(name, help, parser) of each subcommand of ``parser``, in the order they were added."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help or "" for choice in action._choices_actions}
            seen: set[int] = set()
            for name, sub in action.choices.items():
                if id(sub) in seen:  # an alias
                    continue
                seen.add(id(sub))
                yield name, helps.get(name, ""), sub


def _usage(parser: argparse.ArgumentParser) -> str:
    try:
        formatter = parser.formatter_class(prog=parser.prog, width=USAGE_WIDTH)
    except TypeError:  # a formatter class that takes no width
        formatter = parser.formatter_class(prog=parser.prog)
    formatter.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
    return formatter.format_help().strip()


def _help(action: argparse.Action, parser: argparse.ArgumentParser) -> str:
    text = action.help or ""
    if "%" in text:
        try:
            text = text % {**vars(action), "prog": parser.prog}
        except (KeyError, TypeError, ValueError):
            pass
    return text


def _argument(action: argparse.Action) -> str:
    if not action.option_strings:
        if isinstance(action.metavar, str):
            name = action.metavar
        elif action.choices:
            name = "{" + ",".join(str(c) for c in action.choices) + "}"
        else:
            name = action.dest
        return f"[{name}]" if action.nargs == "?" else f"{name} ..." if action.nargs in ("+", "*") else name
    if action.nargs == 0:
        return ", ".join(action.option_strings)
    metavar = (
        action.metavar
        if isinstance(action.metavar, str)
        else (action.dest.upper() if action.metavar is None else " ".join(action.metavar))
    )
    if action.nargs in ("+", "*"):
        metavar = f"{metavar} ..."
    elif action.nargs == "?":
        metavar = f"[{metavar}]"
    return ", ".join(f"{option} {metavar}" for option in action.option_strings)


def _default(action: argparse.Action) -> str:
    if action.nargs == 0 or action.default in (None, argparse.SUPPRESS) or action.required:
        return ""
    if isinstance(action.default, (list, tuple)):
        return " ".join(str(v) for v in action.default)
    return str(action.default)


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    rows = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) or action.help == argparse.SUPPRESS:
            continue
        text = _help(action, parser)
        if action.choices and not isinstance(action, argparse._SubParsersAction):
            text += f" (one of {', '.join(str(c) for c in action.choices)})"
        if action.required and action.option_strings:
            text += " (required)"
        default = _default(action)
        rows.append([_code(_argument(action)), text, _code(default) if default else ""])
    return _table(["argument", "what it does", "default"], rows) if rows else []


def _command_section(name: str, help_text: str, parser: argparse.ArgumentParser, level: int) -> list[str]:
    lines = [f"{'#' * level} `{parser.prog}`", ""]
    description = parser.description or help_text
    if description:
        lines += [_escape_html(_inline(description)), ""]
    lines += ["```text", _usage(parser), "```", ""]
    table = _arguments_table(parser)
    if table:
        lines += table + [""]
    subcommands = list(_subcommands(parser))
    if subcommands:
        lines += _table(
            ["subcommand", "what it does"], [[_code(f"{parser.prog} {n}"), h] for n, h, _ in subcommands]
        ) + [""]
        for sub_name, sub_help, sub in subcommands:
            lines += _command_section(sub_name, sub_help, sub, level + 1)
    return lines


def cli_page(parser: argparse.ArgumentParser | None = None) -> str:
    """The command-line reference: ``navkit``'s own options, then every subcommand (and
    theirs, nested) with its usage and a row per argument with its help and default."""
    if parser is None:
        parser = build_parser()
    lines = [
        "# Command line",
        "",
        f"Generated from `navkit.cli.main.build_parser()`: what `{parser.prog} COMMAND --help` prints, every",
        "argument with its help and default.",
        "",
    ]
    if parser.description:
        lines += [_escape_html(parser.description), ""]
    lines += ["```text", _usage(parser), "```", ""]
    table = _arguments_table(parser)
    if table:
        lines += table + [""]
    commands = list(_subcommands(parser))
    lines += _table(
        ["command", "what it does"],
        [[f"[`{parser.prog} {n}`](#{slug(f'{parser.prog} {n}')})", h] for n, h, _ in commands],
    )
    lines.append("")
    for name, help_text, sub in commands:
        lines += _command_section(name, help_text, sub, 2)
    return "\n".join(lines).rstrip() + "\n"


def command_names(parser: argparse.ArgumentParser | None = None) -> list[str]:
    """Every command ``parser`` accepts, nested ones as ``"show preset"``."""
    if parser is None:
        parser = build_parser()
    names = []
    for name, _, sub in _subcommands(parser):
        names.append(name)
        names += [f"{name} {inner}" for inner in command_names(sub)]
    return names


# --- hooks ----------------------------------------------------------------------------


_BANNER = re.compile(r"^# -{2,} (.+?) -*$")


def _banners(module: types.ModuleType) -> list[tuple[int, str]]:
    """(line, title) of each ``# --- title ---`` banner of ``module``'s source."""
    try:
        source = inspect.getsource(module).splitlines()
    except (OSError, TypeError):
        return []
    return [(n, m.group(1)) for n, line in enumerate(source, 1) if (m := _BANNER.match(line))]


def hook_specs(module: types.ModuleType | None = None) -> list[types.FunctionType]:
    """The hook specification functions of ``module`` (navkit.plugin.hookspecs), in source order."""
    if module is None:
        module = hookspecs

    marker = f"{PROJECT_NAME}_spec"
    specs = [f for f in vars(module).values() if isinstance(f, types.FunctionType) and hasattr(f, marker)]
    return sorted(specs, key=lambda f: f.__code__.co_firstlineno)


def _spec_options(function: Callable[..., Any]) -> str:
    """The pluggy options a spec sets (firstresult, historic, warnings), or ``""``."""

    opts = getattr(function, f"{PROJECT_NAME}_spec", {}) or {}
    used = [f"`{key}={value!r}`" for key, value in opts.items() if value]
    return ", ".join(used)


def hooks_page(module: types.ModuleType | None = None) -> str:
    """The hook reference: each spec's name, signature, pluggy options and docstring,
    grouped under the banners of ``navkit/plugin/hookspecs.py``."""
    if module is None:
        module = hookspecs

    kinds = getattr(module, "REGISTRATION_HOOKS", {})
    lines = [
        "# Hook specifications",
        "",
        "Generated from `navkit/plugin/hookspecs.py`: every hook's signature and docstring. How to write",
        "a plugin that implements them is in [Writing a plugin](../plugin-guide.md); the rules common",
        "to every hook are in [Hooks](../hooks.md).",
        "",
        docstring_markdown(module.__doc__),
        "",
    ]
    banners = _banners(module)
    current = None
    for function in hook_specs(module):
        first = function.__code__.co_firstlineno
        group = next((title for line, title in reversed(banners) if line < first), None)
        if group != current and group is not None:
            lines += [f"## {group[0].upper()}{group[1:]}", ""]
            current = group
        lines += [f"### `{function.__name__}`", "", "```python", signature(function), "```", ""]
        lines += [docstring_markdown(function.__doc__), ""]
        kind = kinds.get(function.__name__)
        if kind in KINDS:
            lines += [f"Fills the kind [`{kind}`](components.md#{slug(kind)}).", ""]
        elif kind:
            lines += [f"Fills the kind `{kind}`.", ""]
        options = _spec_options(function)
        if options:
            lines += [f"Spec options: {options}.", ""]
    return "\n".join(lines).rstrip() + "\n"


# --- component kinds -----------------------------------------------------------------------


def _attribute_comments(cls: type) -> dict[str, str]:
    """The ``#:`` comments written above the attributes of ``cls``'s class body."""
    try:
        source = textwrap.dedent(inspect.getsource(cls)).splitlines()
    except (OSError, TypeError):
        return {}
    comments: dict[str, str] = {}
    pending: list[str] = []
    for line in source[1:]:
        stripped = line.strip()
        if stripped.startswith("#:"):
            pending.append(stripped[2:].strip())
            continue
        m = re.match(r"^(\w+)\s*(?::[^=]*)?=", stripped) or re.match(r"^(\w+)\s*:", stripped)
        if m and pending:
            comments[m.group(1)] = " ".join(pending)
        pending = []
    return comments


_UNSET = object()


def _class_attributes(base: type) -> list[list[str]]:
    """(attribute, type, value, what it is) of each public class attribute of ``base`` and
    the bases it shares with every kind."""
    rows = []
    seen = set()
    for klass in reversed([k for k in base.__mro__ if k.__module__ == base.__module__]):
        annotations = klass.__dict__.get("__annotations__", {})
        comments = _attribute_comments(klass)
        names = list(annotations) + [n for n in vars(klass) if n not in annotations]
        for name in names:
            if name.startswith("_") or name in seen:
                continue
            value = vars(klass).get(name, _UNSET)
            if value is not _UNSET and (callable(value) or isinstance(value, (property, classmethod, staticmethod))):
                continue
            seen.add(name)
            annotation = str(annotations.get(name, "")).strip("'\"")
            value = getattr(base, name, _UNSET)
            shown = "set by each component" if value is _UNSET else _code(repr(value))
            rows.append([_code(name), _code(annotation) if annotation else "", shown, comments.get(name, "")])
    return rows


def _methods(base: type) -> tuple[list[tuple[str, Any]], list[tuple[str, Any]]]:
    """(abstract, with a default) public methods and properties of ``base``, in source order."""
    abstract, optional = [], []
    for name, value in vars(base).items():
        if name.startswith("_"):
            continue
        function = value.fget if isinstance(value, property) else value
        if not inspect.isfunction(function):
            continue
        (abstract if getattr(value, "__isabstractmethod__", False) else optional).append((name, value))
    return abstract, optional


def _method_section(name: str, value: Any) -> list[str]:
    if isinstance(value, property):
        text = f"@property\n{signature(value.fget, name)}"
        doc = value.fget.__doc__
    else:
        text = signature(value, name)
        doc = value.__doc__
    return ["```python", text, "```", "", docstring_markdown(doc), ""]


def _inline_toml(value: Any) -> Any:
    """Plain data with its tables and arrays made inline tomlkit items."""
    if isinstance(value, dict):
        table = tomlkit.inline_table()
        table.update({k: _inline_toml(v) for k, v in value.items()})
        return table
    if isinstance(value, list):
        array = tomlkit.array()
        array.extend(_inline_toml(v) for v in value)
        return array
    return value


def _toml_value(value: Any) -> str:
    """A default as a TOML file would write it, on one line (tomlkit)."""
    return tomlkit.item(_inline_toml(plain_value(value))).as_string()


def _default_cell(row: dict[str, Any]) -> str:
    if row.get("required"):
        return "required"
    if row.get("default") is None:
        return "not set"
    return _code(_toml_value(row["default"]))


def parameters_table(info: ComponentInfo) -> list[str]:
    """The parameter table of one registered component (empty if it has none)."""
    rows = [
        [
            _code(row["name"]),
            row["type"],
            _default_cell(row),
            _code(row["unit"]) if row.get("unit") else "",
            row.get("doc", ""),
        ]
        for row in parameter_rows(info)
    ]
    return _table(["parameter", "type", "default", "unit", "what it is"], rows) if rows else []


def _registration_hook(kind: str) -> str | None:

    return next((hook for hook, filled in REGISTRATION_HOOKS.items() if filled == kind), None)


def _builtin_registry() -> ComponentRegistry:
    """The components of navkit's own plugins (no external ones)."""

    return load_plugins(load_external=False).registry


def components_page(registry: ComponentRegistry | None = None) -> str:
    """The component reference: for each kind of :data:`navkit.plugin.components.KINDS`, its base
    class (docstring, class attributes, the methods to implement and those with a default),
    then each built-in component of the kind with its parameters; the shipped scenarios last."""

    registry = registry if registry is not None else _builtin_registry()
    lines = [
        "# Component kinds",
        "",
        "Generated from `navkit.plugin.components.KINDS` and the components navkit's own plugins",
        "register: each kind's base class, then the built-in components of the kind with their",
        "parameters (the keys of their tables in a composition or scenario file). How compositions",
        "use them: [Composition files](../configuration.md); writing your own: [Writing a plugin](../plugin-guide.md).",
        "",
        docstring_markdown(components.__doc__),
        "",
    ]
    overview = []
    for kind, base in KINDS.items():
        hook = _registration_hook(kind)
        names = ", ".join(f"[`{n}`](#{slug(f'{n} ({kind})')})" for n in registry.names(kind)) or "none"
        overview.append(
            [
                f"[`{kind}`](#{slug(kind)})",
                _code(f"{base.__module__}.{base.__name__}"),
                f"[`{hook}`](hooks.md#{slug(hook)})" if hook else "",
                names,
            ]
        )
    lines += _table(["kind", "base class", "registered through", "built-in"], overview) + [""]
    for kind, base in KINDS.items():
        lines += [
            f"## `{kind}`",
            "",
            f"Base class `{base.__module__}.{base.__name__}`.",
            "",
            docstring_markdown(base.__doc__),
            "",
        ]
        attributes = _class_attributes(base)
        # The attributes each component of the kind has a value of (name and kind are in its heading).
        shared = [row[0].strip("`") for row in attributes if row[0].strip("`") not in ("name", "kind")]
        if attributes:
            lines += ["Class attributes:", ""] + _table(["attribute", "type", "value", "what it is"], attributes) + [""]
        abstract, optional = _methods(base)
        if abstract:
            lines += ["Methods a component must implement:", ""]
            for name, value in abstract:
                lines += _method_section(name, value)
        if optional:
            lines += ["Methods with a default, which a component may override:", ""]
            for name, value in optional:
                lines += _method_section(name, value)
        infos = [registry.get(kind, n) for n in registry.names(kind)]
        lines += [f"### Built-in components of kind `{kind}`", ""]
        if not infos:
            lines += ["None.", ""]
        for info in infos:
            lines += [
                f"#### {info.name} ({kind})",
                "",
                f"`{info.module}.{info.target.__name__}`, from the plugin `{info.plugin}`.",
                "",
            ]
            lines += [docstring_markdown(inspect.getdoc(info.target)), ""]
            own = [f"`{name} = {getattr(info.target, name)!r}`" for name in shared if hasattr(info.target, name)]
            if own:
                lines += [f"Class attributes: {', '.join(own)}.", ""]
            table = parameters_table(info)
            lines += (table if table else ["No parameters."]) + [""]
    scenarios = [registry.get("scenario", n) for n in registry.names("scenario")]
    if scenarios:
        lines += [
            "## Shipped scenarios",
            "",
            "Scenario files the built-in plugins register through `register_scenarios`,",
            "reachable by name ([Scenario files](../scenarios.md)).",
            "",
        ]
        lines += _table(
            ["scenario", "description", "plugin"], [[_code(i.name), i.summary, _code(i.plugin)] for i in scenarios]
        ) + [""]
    return "\n".join(lines).rstrip() + "\n"


# --- the pages ------------------------------------------------------------------------


def slug(heading: str, separator: str = "-") -> str:
    """The anchor GitHub gives a Markdown heading (the site gives the same, so a link
    works on both): lower case, punctuation other than ``-`` and ``_`` dropped, each
    space a separator (``Reports: `--report DIR``` is ``reports---report-dir``)."""
    text = heading.strip().lower().replace("`", "")
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", separator)


#: Every generated page, by its path in the site.
PAGES: dict[str, Callable[[], str]] = {
    "reference/cli.md": cli_page,
    "reference/hooks.md": hooks_page,
    "reference/components.md": components_page,
}


def pages() -> dict[str, str]:
    """The text of every generated page, by its path in the site."""
    return {path: page() for path, page in PAGES.items()}
