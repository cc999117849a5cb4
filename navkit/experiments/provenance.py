"""What a run reads besides the scenario and composition files it names: the data files
its components read (a ``replay`` group's recording) and the code of the plugins that
provide its components. A run folder's identity (``run.json``, docs/formats.md "Run
folders") holds a digest of each, so that a resume after one of them changed is refused,
naming it, as a changed scenario file is.

The code of a distribution is every file (but ``__pycache__`` and ``*.pyc``) of its
top-level packages or modules: those its ``navkit`` entry points name and those that
define the components the run uses; navkit's own (``navkit`` and the built-in plugins,
``navkit_builtins``) is always part of a run. Other distributions the plugins import
(numpy, shapely, ...) are not covered: their versions are the environment's.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import os
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from navkit.assembly.loading import ENTRY_POINT_GROUP
from navkit.assembly.parameters import build
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError
from navkit.io.files import check_regular_file
from navkit.plugin.components import Component

#: The identity keys this module fills (run.json's ``identity``).
RECORDINGS = "recordings"
CODE = "code"
#: The distribution of navkit itself, and its top-level packages (the built-in plugins' included).
NAVKIT = "navkit"
_NAVKIT_TOPS = ("navkit", "navkit_builtins")
_IN_PROCESS = "(in-process)"

# Per file: (device, inode, size, mtime_ns) -> sha256, so that a digest of a package is a
# stat of each of its files after the first time in a process, and still sees an edit.
_FILE_DIGESTS: dict[str, tuple[tuple[int, int, int, int], str]] = {}


def file_sha256(path: Path) -> str:
    """sha256 of the bytes of the regular file ``path``, read in blocks (memory does not
    grow with the file). Raises OSError if it cannot be read."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _cached_sha256(path: Path) -> str:
    st = path.stat()
    key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
    hit = _FILE_DIGESTS.get(str(path))
    if hit is not None and hit[0] == key:
        return hit[1]
    digest = file_sha256(path)
    _FILE_DIGESTS[str(path)] = (key, digest)
    return digest


def scenario_specs(scenario: Any) -> list[Any]:
    """The components (their ``ComponentSpec``) a run of ``scenario`` (a
    :class:`navkit.sim.scenario.Scenario`) builds: each obstacle group's motion model and the sensors."""
    return [group.motion for group in scenario.obstacles] + list(scenario.sensors)


def composition_specs(composition: Any) -> list[Any]:
    """The components (their ``ComponentSpec``) of ``composition`` (a
    :class:`navkit.assembly.composition.PlannerComposition`): its trajectory generator, predictor,
    planner, constraints and cost terms."""
    return [
        composition.trajectories,
        composition.predictor,
        composition.selector,
        *composition.constraints,
        *composition.cost_terms,
    ]


def recording_digests(
    scenarios: Iterable[Any], compositions: Iterable[Any], registry: ComponentRegistry
) -> dict[str, str]:
    """{path: sha256 of its bytes} of every data file the components of the scenarios and
    compositions read (:meth:`navkit.plugin.components.Component.input_files`: a ``replay``
    group's recording), relative paths resolved against the folder of the file that
    names the component. Raises :class:`ConfigError` at the component's key for a file
    that is missing or is not a regular file (a FIFO or a device would block or never end),
    or that the component refuses when it reads it
    (:meth:`navkit.plugin.components.Component.check_input_files`)."""

    named = [(scenario.source, spec) for scenario in scenarios for spec in scenario_specs(scenario)]
    named += [(composition.source, spec) for composition in compositions for spec in composition_specs(composition)]
    found: dict[str, str] = {}
    for source, spec in named:
        target = registry.get(spec.kind, spec.name).target
        if target.input_files is Component.input_files:
            continue  # reads no file: not built again
        what = f"{spec.kind.replace('_', ' ')} {spec.name!r}"
        component = build(target, spec.params, source, spec.key_path, what)
        folder = str(Path(source).parent)
        for path in component.input_files(folder):
            found[str(path)] = _data_file_digest(Path(path), source, spec.key_path, what)
        try:
            component.check_input_files(folder)  # read as a run reads them: refused now, not in trial 1
        except ConfigError as exc:
            raise ConfigError(source, spec.key_path, f"{what} reads {exc}") from None
    return dict(sorted(found.items()))


def _data_file_digest(path: Path, source: str, key_path: str, what: str) -> str:

    try:
        check_regular_file(path, "data")
        return file_sha256(path)
    except ConfigError as exc:
        raise ConfigError(source, key_path, f"{what} reads {exc}") from None
    except OSError as exc:
        raise ConfigError(source, key_path, f"{what} reads {path}: cannot read it ({exc.strerror or exc})") from None


def code_digests(specs: Iterable[Any], registry: ComponentRegistry) -> dict[str, dict[str, Any]]:
    """{distribution name: {"version", "sha256"}} of the code of navkit and of every
    distribution that provides one of the components ``specs`` (see the module's docstring
    for which files). A component registered in-process (no distribution) is listed
    under ``"(in-process) <module>"`` with a null version. Sorted by name; each file's
    digest is cached in the process (keyed by its inode, size and modification time)."""
    tops: dict[str, set[str]] = {NAVKIT: set(_NAVKIT_TOPS)}
    versions: dict[str, str | None] = {NAVKIT: importlib.metadata.version(NAVKIT)}
    for spec in specs:
        info = registry.get(spec.kind, spec.name)
        top = info.module.split(".")[0]
        if info.distribution is None:
            name, version = f"{_IN_PROCESS} {info.module}", None
        else:
            name, version = info.distribution.rsplit(" ", 1)
        if name not in tops:
            tops[name] = set(_entry_point_tops(name)) if info.distribution is not None else set()
        tops[name].add(top)
        versions[name] = version
    return {name: {"version": versions[name], "sha256": _code_sha256(sorted(tops[name]))} for name in sorted(tops)}


def _entry_point_tops(distribution: str) -> list[str]:

    wanted = distribution.lower().replace("_", "-")
    return [
        ep.value.split(":")[0].split(".")[0]
        for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
        if ep.dist is not None and ep.dist.metadata["Name"].lower().replace("_", "-") == wanted
    ]


def _code_sha256(tops: Sequence[str]) -> str:
    """sha256 over every file of the top-level packages or modules ``tops``: one line
    ``<name> <sha256 of the file's bytes>`` per file, in sorted order, where a package's
    file is named ``<package>/<path inside it>`` and a module's file by its file name."""
    lines = []
    for top in tops:
        for label, path in _files_of(top):
            lines.append(f"{label} {_cached_sha256(path)}\n")
    return hashlib.sha256("".join(sorted(lines)).encode()).hexdigest()


def _files_of(top: str) -> list[tuple[str, Path]]:
    """(label, path) of every file of the top-level package or module ``top``; a module
    already imported without a spec (``__main__`` of a script run as ``python x.py``, a
    notebook's) by the file it was loaded from, if any."""
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):  # ValueError: the module's __spec__ is None
        spec = None
    if spec is None:
        origin = getattr(sys.modules.get(top), "__file__", None)
        return [(Path(origin).name, Path(origin))] if origin and Path(origin).is_file() else []
    if spec.submodule_search_locations:
        files = []
        for location in sorted(spec.submodule_search_locations):
            root = Path(location)
            for folder, dirs, names in os.walk(root):
                dirs[:] = sorted(d for d in dirs if d != "__pycache__")
                for name in sorted(names):
                    if not name.endswith(".pyc"):
                        path = Path(folder) / name
                        files.append((f"{top}/{path.relative_to(root).as_posix()}", path))
        return files
    return [(Path(spec.origin).name, Path(spec.origin))] if spec.origin and Path(spec.origin).is_file() else []


def run_inputs(scenarios: Iterable[Any], compositions: Iterable[Any], registry: ComponentRegistry) -> dict[str, Any]:
    """The identity keys of what a run reads besides its named files:
    ``{"recordings": {path: sha256}, "code": {distribution: {"version", "sha256"}}}``
    (:func:`recording_digests`, :func:`code_digests`) for runs of each of ``scenarios``
    with every one of ``compositions``."""
    scenarios, compositions = list(scenarios), list(compositions)
    specs = [spec for scenario in scenarios for spec in scenario_specs(scenario)]
    specs += [spec for composition in compositions for spec in composition_specs(composition)]
    return {RECORDINGS: recording_digests(scenarios, compositions, registry), CODE: code_digests(specs, registry)}


def input_changes(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """One short phrase per input that differs between two identities' ``recordings`` and
    ``code`` (``old``: the run folder's, ``new``: this run's), naming it without its
    digests (run.json keeps those): ``recording <path> changed``, ``recording <path> is read
    by this run only``, ``the code of <distribution> changed (version 0.3.0)``, ``<distribution>'s
    version differs: this run 0.4.0, the folder's 0.3.0``, ``<distribution> is used by the
    folder's run only``."""

    phrases = []
    was, now = old.get(RECORDINGS) or {}, new.get(RECORDINGS) or {}
    for path in sorted(set(was) | set(now)):
        if was.get(path) == now.get(path):
            continue
        if path not in was or path not in now:
            whose = "this" if path in now else "the folder's"
            phrases.append(f"recording {path} is read by {whose} run only")
        else:
            phrases.append(f"recording {path} changed")
    was, now = old.get(CODE) or {}, new.get(CODE) or {}
    for name in sorted(set(was) | set(now)):
        a, b = was.get(name), now.get(name)
        if a == b:
            continue
        if a is None or b is None:
            whose = "this" if b is not None else "the folder's"
            phrases.append(f"{name} is used by {whose} run only")
        elif a.get("version") != b.get("version"):
            phrases.append(f"{name}'s version differs: this run {b.get('version')}, the folder's {a.get('version')}")
        else:
            phrases.append(f"the code of {name} changed (version {b.get('version')})")
    return phrases
