"""The typed registry of every component the loaded plugins provide."""

from __future__ import annotations

import inspect
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from navkit.components import KINDS, Component
from navkit.config import check_readable
from navkit.errors import PluginError, UnknownComponentError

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
    summary: the first line of its docstring.
    """

    kind: str
    name: str
    target: type[Component] | Path
    plugin: str
    module: str
    distribution: str | None
    summary: str


class ComponentRegistry:
    """Components by kind and name. Built by :func:`navkit.plugin_manager.load_plugins`."""

    def __init__(self) -> None:
        self._components: dict[str, dict[str, ComponentInfo]] = {kind: {} for kind in ALL_KINDS}

    def add(self, kind: str, target: object, plugin: str, distribution: str | None) -> ComponentInfo:
        """Validate and register one component; raise :class:`PluginError` naming the plugin
        if it is not a valid component, or naming both plugins if the name is taken."""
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
        """The component ``name`` of ``kind``; :class:`UnknownComponentError` lists the valid names."""
        try:
            return self._components[kind][name]
        except KeyError:
            if kind not in self._components:
                raise UnknownComponentError("kind of component", kind, self._components) from None
            raise UnknownComponentError(kind, name, self._components[kind]) from None

    def names(self, kind: str) -> list[str]:
        """Sorted names of every component of ``kind``."""
        return sorted(self._components[kind])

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
        return ComponentInfo(kind, path.stem, path, plugin, str(path), distribution, f"scenario file {path.name}")
    base = KINDS[kind]
    if not (isinstance(target, type) and issubclass(target, base)):
        raise PluginError(f"{what}, but expected a subclass of navkit.components.{base.__name__}")
    if inspect.isabstract(target):
        missing = ", ".join(sorted(target.__abstractmethods__))
        raise PluginError(f"{what}, but it does not implement {missing}")
    try:
        check_readable(target)
    except TypeError as exc:
        raise PluginError(f"{what}, but {exc}") from exc
    name = getattr(target, "name", None)
    if not isinstance(name, str) or not _NAME.match(name):
        raise PluginError(f"{what}, but its 'name' is {name!r}; expected letters, digits, '_' or '-', starting with a letter")
    summary = (inspect.getdoc(target) or "").strip().splitlines()
    return ComponentInfo(kind, name, target, plugin, target.__module__, distribution, summary[0] if summary else "")
