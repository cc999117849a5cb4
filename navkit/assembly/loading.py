"""Building a plugin manager and the component registry from installed plugins.

A fresh manager per run: nothing is registered at import time. Plugins, the built-ins
included, are found through the ``navkit`` entry-point group.
"""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import pluggy

from navkit.assembly.registry import ComponentRegistry
from navkit.errors import NavkitError, PluginError, did_you_mean, is_stop, raised_text
from navkit.plugin import hookspecs
from navkit.plugin.markers import PROJECT_NAME

if TYPE_CHECKING:
    from navkit.plugin.explanation import Decision
    from navkit.plugin.robot import RobotState

ENTRY_POINT_GROUP = "navkit"
#: Environment variable that, set to 1/true/yes, stops plugins of other distributions loading.
DISABLE_EXTERNAL_ENV = "NAVKIT_DISABLE_EXTERNAL_PLUGINS"
BUILTIN_DISTRIBUTION = "navkit"

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"", "0", "false", "no", "off"}


@dataclass(frozen=True)
class PluginSource:
    """Where a registered plugin came from: its name, module and distribution."""

    name: str
    module: str
    distribution: str | None


def external_plugins_disabled() -> bool:
    """Whether the environment asks for external plugins not to be loaded."""
    raw = os.environ.get(DISABLE_EXTERNAL_ENV, "")
    value = raw.strip().lower()
    if value in _TRUE:
        return True
    if value in _FALSE:
        return False
    raise NavkitError(
        f"environment variable {DISABLE_EXTERNAL_ENV}: expected one of 1, true, yes, on, 0, false, no, off; found "
        f"{raw!r}"
    )


def get_plugin_manager(
    *, load_external: bool | None = None, plugins: Iterable[object] = ()
) -> tuple[pluggy.PluginManager, dict[str, PluginSource]]:
    """A fresh pluggy manager with navkit's hook specs and every plugin loaded.

    Parameters
    ----------
    load_external: load plugins of distributions other than navkit itself; None reads
        :data:`DISABLE_EXTERNAL_ENV`.
    plugins: extra plugin objects (modules, instances) to register in-process, after
        the entry points; their name is their ``__name__`` or their class name.

    Returns the manager and, per plugin name, where it came from. Raises
    :class:`PluginError` naming the plugin if one fails to import, marks a function
    ``@navkit.hookimpl`` that is no hook (with the closest hook name), has hook functions
    none of which is marked (:func:`unmarked_hook_functions`) or leaves a function named
    exactly for a hook unmarked beside marked ones, or takes arguments its spec does not
    offer.
    """
    if load_external is None:
        load_external = not external_plugins_disabled()
    pm = pluggy.PluginManager(PROJECT_NAME)
    pm.add_hookspecs(hookspecs)
    sources: dict[str, PluginSource] = {}

    for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        dist = ep.dist
        dist_name = dist.metadata["Name"] if dist is not None else None
        builtin = dist_name is not None and dist_name.lower() == BUILTIN_DISTRIBUTION
        if not (builtin or load_external):
            continue
        label = f"{dist_name} {dist.version}" if dist is not None else None
        try:
            plugin = ep.load()
        except BaseException as exc:  # a plugin's own import error, whatever its type, sys.exit included
            if is_stop(exc):
                raise
            raise PluginError(
                f'Error importing plugin "{ep.name}" ({ep.value}, from distribution {label or "unknown"}): '
                f"{raised_text(exc)}"
            ) from (exc if isinstance(exc, Exception) else None)
        _register(pm, plugin, ep.name, sources, PluginSource(ep.name, ep.value, label))

    for plugin in plugins:
        name = getattr(plugin, "__name__", None) or type(plugin).__name__
        _register(pm, plugin, name, sources, PluginSource(name, getattr(plugin, "__module__", None) or name, None))

    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {pm.get_name(exc.plugin)!r}: {exc}") from exc
    return pm, sources


def _register(
    pm: pluggy.PluginManager, plugin: object, name: str, sources: dict[str, PluginSource], source: PluginSource
) -> None:
    if name in sources:
        raise PluginError(
            f"two plugins are named {name!r}: {sources[name].module} ({sources[name].distribution or 'in-process'})"
            f" and {source.module} ({source.distribution or 'in-process'})"
        )
    try:
        pm.register(plugin, name=name)
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {name!r} ({source.module}): {exc}") from exc
    except ValueError as exc:  # pluggy: the same object registered twice
        raise PluginError(f"plugin {name!r} ({source.module}): {exc}") from exc
    who = f"plugin {name!r} ({source.module})"
    hooks = hook_names(pm)
    callers = pm.get_hookcallers(plugin) or []
    for caller in callers:
        if not caller.has_spec():  # pluggy would refuse it later, at check_pending, naming no plugin
            raise PluginError(
                f"{who}: {caller.name} is marked @navkit.hookimpl but is not a navkit hook"
                f"{did_you_mean(caller.name, hooks) or ';'} navkit's hooks: {', '.join(hooks)}"
            )
    unmarked = unmarked_hook_functions(pm, plugin, hooks)
    # With other hooks marked, a register_* helper of the plugin's own may stay unmarked;
    # a function named exactly for a hook may not.
    forgotten = unmarked if not callers else [fn for fn in unmarked if fn in hooks]
    if forgotten:
        them = "it" if len(forgotten) == 1 else "them"
        misspelt = "".join(
            f" ({fn} is not a hook name either{did_you_mean(fn, hooks)})" for fn in forgotten if fn not in hooks
        )
        marked = (
            "no function is marked as a hook"
            if not callers
            else f"{', '.join(forgotten)} {'is' if len(forgotten) == 1 else 'are'} named for a hook but not marked"
        )
        raise PluginError(
            f"{who}: {marked}, so navkit never calls {', '.join(forgotten)}; "
            f"did you mean to mark {them} with @navkit.hookimpl?{misspelt}"
        )
    sources[name] = source


def hook_names(pm: pluggy.PluginManager) -> list[str]:
    """The names of navkit's hooks (registration and lifecycle), sorted."""
    return sorted(name for name in dir(hookspecs) if pm.parse_hookspec_opts(hookspecs, name) is not None)


def unmarked_hook_functions(pm: pluggy.PluginManager, plugin: object, hooks: list[str]) -> list[str]:
    """The names of ``plugin``'s functions that look like hooks (``register_*``, or one of
    ``hooks``, :func:`hook_names`) but carry no ``@navkit.hookimpl`` marker: pluggy passes
    over them in silence."""
    known = set(hooks)
    found = []
    for attribute in dir(plugin):
        if not (attribute.startswith("register_") or attribute in known):
            continue
        value = getattr(plugin, attribute, None)
        if callable(value) and not isinstance(value, type) and pm.parse_hookimpl_opts(plugin, attribute) is None:
            found.append(attribute)
    return found


def collect_components(pm: pluggy.PluginManager, sources: dict[str, PluginSource]) -> ComponentRegistry:
    """Call every registration hook implementation and gather a typed registry.

    Each implementation is called on its own so that what it returns (or raises) is
    attributed to its plugin by name.
    """
    registry = ComponentRegistry()
    for hook_name, kind in hookspecs.REGISTRATION_HOOKS.items():
        caller = getattr(pm.hook, hook_name)
        for impl in caller.get_hookimpls():
            source = sources[impl.plugin_name]
            try:
                returned = impl.function()
            except BaseException as exc:
                if is_stop(exc):
                    raise
                raise PluginError(f"plugin {impl.plugin_name!r} raised in {hook_name}: {raised_text(exc)}") from (
                    exc if isinstance(exc, Exception) else None
                )
            if returned is None:
                continue
            if isinstance(returned, (str, bytes)) or not isinstance(returned, Iterable):
                raise PluginError(f"plugin {impl.plugin_name!r}: {hook_name} must return a list, returned {returned!r}")
            for target in returned:
                registry.add(kind, target, impl.plugin_name, source.distribution)
    return registry


@dataclass
class Plugins:
    """The loaded plugins: the pluggy manager, the registry, and typed lifecycle calls.

    Build one with :func:`load_plugins`; host code calls the methods here rather than
    untyped ``pm.hook.x(...)``.
    """

    manager: pluggy.PluginManager
    registry: ComponentRegistry
    sources: dict[str, PluginSource] = field(default_factory=dict)

    def episode_start(self, *, scenario: str, planner: str, seed: int) -> None:
        """Tell observers an episode starts."""
        self._notify("episode_start", scenario=scenario, planner=planner, seed=seed)

    def tick(self, *, now_s: float, state: RobotState, decision: Decision) -> None:
        """Tell observers a tick was planned."""
        self._notify("tick", now_s=now_s, state=state, decision=decision)

    def episode_end(self, *, scenario: str, planner: str, seed: int, outcome: str) -> None:
        """Tell observers an episode ended."""
        self._notify("episode_end", scenario=scenario, planner=planner, seed=seed, outcome=outcome)

    def _notify(self, hook_name: str, **kwargs: Any) -> None:
        for impl in getattr(self.manager.hook, hook_name).get_hookimpls():
            accepted = {k: v for k, v in kwargs.items() if k in impl.argnames}
            try:
                impl.function(**accepted)
            except BaseException as exc:
                if is_stop(exc):
                    raise
                raise PluginError(f"plugin {impl.plugin_name!r} raised in {hook_name}: {raised_text(exc)}") from (
                    exc if isinstance(exc, Exception) else None
                )


def load_plugins(*, load_external: bool | None = None, plugins: Iterable[object] = ()) -> Plugins:
    """Build a fresh plugin manager, load every plugin and collect the registry.

    See :func:`get_plugin_manager` for the parameters.
    """
    pm, sources = get_plugin_manager(load_external=load_external, plugins=plugins)
    return Plugins(pm, collect_components(pm, sources), sources)
