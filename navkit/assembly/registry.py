"""The typed registry of every component the loaded plugins provide."""

from __future__ import annotations

import dataclasses
import inspect
import re
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navkit.assembly.parameters import (
    ParameterDoc,
    check_readable,
    describe_type,
    parameter_docs,
    parameters_of,
)
from navkit.errors import PluginError, UnknownComponentError
from navkit.plugin.components import KIND_ALIASES, KINDS, Component

#: Every kind of component, in the order ``navkit plugins`` lists them.
ALL_KINDS: tuple[str, ...] = (*KINDS, "scenario")

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")


@dataclass(frozen=True)
class ComponentInfo:
    """One registered component and where it came from.

    kind: one of :data:`ALL_KINDS`.
    name: its name within the kind (what a composition or scenario file says).
    target: the component class, or for a scenario the path of its file.
    plugin: the name of the plugin that registered it.
    module: the module that defines it (for a scenario, the path of its file).
    distribution: ``"name version"`` of the installed distribution that provides the
        plugin, or None for a plugin registered in-process.
    summary: the first sentence of its own docstring, or for a class without one that
        extends another component, ``Extends ...`` naming that base (:func:`component_summary`).
    """

    kind: str
    name: str
    target: type[Component] | Path
    plugin: str
    module: str
    distribution: str | None
    summary: str


class ComponentRegistry:
    """Components by kind and name. Built by :func:`navkit.assembly.loading.load_plugins`."""

    def __init__(self) -> None:
        self._components: dict[str, dict[str, ComponentInfo]] = {kind: {} for kind in ALL_KINDS}

    def add(self, kind: str, target: object, plugin: str, distribution: str | None) -> ComponentInfo:
        """Validate and register one component; raise :class:`PluginError` naming the plugin
        if it is not a valid component, or naming both plugins if the name is taken. An old
        kind name (:data:`~navkit.plugin.components.KIND_ALIASES`) is read as the kind it now is."""
        kind = KIND_ALIASES.get(kind, kind)
        info = _describe(kind, target, plugin, distribution)
        existing = self._components[kind].get(info.name)
        if existing is not None:
            raise PluginError(
                f"{kind.replace('_', ' ')} {info.name!r} is registered twice: by plugin {existing.plugin!r}"
                f" ({existing.module}, {existing.distribution or 'in-process'}) and by plugin {plugin!r}"
                f" ({info.module}, {distribution or 'in-process'}); one of them must choose another name"
            )
        self._components[kind][info.name] = info
        return info

    def get(self, kind: str, name: str) -> ComponentInfo:
        """The component ``name`` of ``kind`` (an old kind name read as the kind it now is);
        :class:`UnknownComponentError` lists the valid names."""
        kind = KIND_ALIASES.get(kind, kind)
        try:
            return self._components[kind][name]
        except KeyError:
            if kind not in self._components:
                raise UnknownComponentError("kind of component", kind, self._components) from None
            raise UnknownComponentError(kind, name, self._components[kind]) from None

    def names(self, kind: str) -> list[str]:
        """Sorted names of every component of ``kind`` (an old kind name read as the kind it now is)."""
        return sorted(self._components[KIND_ALIASES.get(kind, kind)])

    def __iter__(self) -> Iterator[ComponentInfo]:
        for kind in ALL_KINDS:
            for name in sorted(self._components[kind]):
                yield self._components[kind][name]

    def __len__(self) -> int:
        return sum(len(v) for v in self._components.values())


def _describe(kind: str, target: object, plugin: str, distribution: str | None) -> ComponentInfo:
    what = f"plugin {plugin!r} registered {target!r} as a {kind.replace('_', ' ')}"
    if kind == "scenario":
        path = Path(str(target))
        if path.suffix != ".toml" or not path.is_file():
            raise PluginError(f"{what}, but expected the path of an existing .toml file")
        return ComponentInfo(kind, path.stem, path, plugin, str(path), distribution, _scenario_summary(path))
    base = KINDS[kind]
    if not (isinstance(target, type) and issubclass(target, base)):
        raise PluginError(f"{what}, but expected a subclass of navkit.plugin.components.{base.__name__}")
    if inspect.isabstract(target):
        missing = ", ".join(sorted(target.__abstractmethods__))
        raise PluginError(f"{what}, but it does not implement {missing}")
    try:
        check_readable(target)
    except TypeError as exc:
        raise PluginError(f"{what}, but {exc}") from exc
    name = getattr(target, "name", None)
    if not isinstance(name, str) or not _NAME.match(name):
        raise PluginError(
            f"{what}, but its 'name' is {name!r}; expected letters, digits, '_' or '-', starting with a letter"
        )
    return ComponentInfo(kind, name, target, plugin, target.__module__, distribution, component_summary(target, kind))


def own_docstring(cls: type) -> str:
    """The docstring ``cls`` itself writes, cleaned (:func:`inspect.cleandoc`); "" when it
    writes none, whatever its bases write, and when the one it has is the signature a
    dataclass writes for a class without one (``MyTerm(weight: float = 1.0)``)."""
    doc = cls.__dict__.get("__doc__")
    if not isinstance(doc, str) or doc.startswith(cls.__name__ + "("):
        return ""
    return inspect.cleandoc(doc)


def component_summary(target: type[Component], kind: str) -> str:
    """The first sentence of ``target``'s own docstring (:func:`first_sentence`). A class
    without one that extends a component is summarised as ``Extends cost term 'clearance':
    ...`` with the first sentence of the nearest base that has one, so that it never passes
    for its base; one without either has no summary ("")."""
    own = own_docstring(target)
    if own:
        return first_sentence(own)
    kind_class = KINDS[kind]
    for base in target.__mro__[1:]:
        if base is kind_class or not issubclass(base, kind_class):
            continue
        doc = own_docstring(base)
        if doc:
            base_name = getattr(base, "name", None) or base.__name__
            return f"Extends {kind.replace('_', ' ')} {base_name!r}: {first_sentence(doc)}"
    return ""


_SENTENCE_END = re.compile(r"[.!?](?=\s+\S)")
#: Words ending in a full stop that do not end a sentence.
_ABBREVIATIONS = ("e.g.", "i.e.", "al.", "Eq.", "Eqs.", "Fig.", "Sec.", "cf.", "vs.", "approx.")


def first_sentence(doc: str) -> str:
    """The first sentence of a docstring's first paragraph, on one line: a whole sentence,
    never cut mid-word (the whole paragraph if it has no sentence end)."""
    paragraph = " ".join(doc.strip().split("\n\n", 1)[0].split())
    for end in _SENTENCE_END.finditer(paragraph):
        words = paragraph[: end.end()].rsplit(" ", 1)
        if not words[-1].endswith(_ABBREVIATIONS) and not re.fullmatch(r"[A-Z]\.", words[-1]):
            return paragraph[: end.end()]
    return paragraph


def _scenario_summary(path: Path) -> str:
    """A scenario's ``description``; the file's name when it has none or does not parse
    (loading the scenario reports why)."""
    try:
        description = tomllib.loads(path.read_text(encoding="utf-8")).get("description")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        description = None
    return (
        " ".join(description.split())
        if isinstance(description, str) and description.strip()
        else f"scenario file {path.name}"
    )


def describe_parameters(info: ComponentInfo) -> list[dict[str, Any]]:
    """Every parameter of a registered component, in field order, as plain data (the rows of
    ``navkit plugins --json``): ``name``; ``type``, a phrase (``a number``, ``one of 'a',
    'b'``); ``required``; ``default``, as a TOML file would write it (None if required);
    ``unit`` (``""`` if none) and ``doc``, from the field's attribute docstring. A scenario
    has none."""
    if info.kind == "scenario":
        return []
    docs = parameter_docs(info.target)
    rows = []
    for name, parameter in parameters_of(info.target).items():
        doc = docs.get(name, ParameterDoc("", ""))
        rows.append(
            {
                "name": name,
                "type": describe_type(parameter.annotation),
                "required": parameter.required,
                "default": None if parameter.required else plain_value(parameter.default),
                "unit": doc.unit,
                "doc": doc.text,
            }
        )
    return rows


def plain_value(value: Any) -> Any:
    """``value`` as TOML and JSON hold it: tuples as lists, dataclasses as tables, paths as
    strings, None as None (a key left out; a dataclass's field left at None is left out of its table)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: plain_value(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.init and getattr(value, f.name) is not None
        }
    if isinstance(value, Mapping):
        return {str(k): plain_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_value(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value
