"""Planner compositions: which predictor, constraints, cost terms and selector, from TOML.

A composition is a preset shipped with navkit (``conventional``, ``enhanced``) or any
TOML file path. Its layout::

    description = "..."
    [trajectories]           # where the candidates come from: a trajectory generator
    name = "dwa_grid"        # (the default when the table is left out)
    horizon_s = 2.0          # the composition's time axis: horizon_s in steps of step_s
    step_s = 0.1
    linear_samples = 11      # plus the generator's own parameters
    angular_samples = 21
    [predictor]
    name = "linear"          # plus the predictor's own parameters
    [selector]
    name = "dwa"
    normalisation = "minmax"
    [[constraints]]
    name = "predicted_collision"
    [[cost_terms]]
    name = "heading"
    weight = 0.5             # plus the term's own parameters; optional label

Every component name is checked against the registry and every parameter against the
component's declared types as the file is loaded.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import json
import re
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navkit.assembly.parameters import (
    build,
    check_keys,
    convert,
    looks_like_path,
    parameters_of,
)
from navkit.assembly.registry import ComponentRegistry, plain_value
from navkit.errors import (
    ConfigError,
    NavkitWarning,
    UnknownComponentError,
    did_you_mean,
)
from navkit.io.digests import file_digest
from navkit.io.files import read_toml
from navkit.plugin.components import (
    KIND_ALIASES,
    MAX_CANDIDATES,  # noqa: F401  (the bound on candidates per tick, re-exported)
)
from navkit.plugin.rollout import rollout_time_axis

_PRESET_PACKAGE = "navkit.assembly.presets"
#: The trajectory generator of a composition without a [trajectories] table.
DEFAULT_TRAJECTORY_GENERATOR = "dwa_grid"
#: Keys of [trajectories] that belong to the composition (its time axis), not to the generator.
TIME_AXIS_KEYS = ("horizon_s", "step_s")


@dataclass(frozen=True)
class RolloutSettings:
    """The composition's time axis, from ``[trajectories]``: ``horizon_s`` [s] in steps of
    ``step_s`` [s]. Predictions, rollouts and every term share it."""

    horizon_s: float = 2.0
    step_s: float = 0.1

    def __post_init__(self) -> None:

        rollout_time_axis(self.horizon_s, self.step_s)  # raises ValueError if inconsistent


@dataclass(frozen=True)
class ComponentSpec:
    """One component as a composition names it.

    kind, name: what to look up in the registry. label: the name it goes by in this
    composition (defaults to ``name``). params: its parameters, already type-checked.
    weight: a cost term's weight (None for other kinds). span_floor: a cost term's
    normalisation floor if the composition sets one (None: the term's own default).
    key_path: where it was written.
    """

    kind: str
    name: str
    label: str
    params: Mapping[str, Any]
    key_path: str
    weight: float | None = None
    span_floor: float | None = None


@dataclass(frozen=True)
class PlannerComposition:
    """A validated composition, ready to build a :class:`navkit.local_planner.LocalPlanner`."""

    name: str
    source: str
    description: str
    trajectories: ComponentSpec
    rollout: RolloutSettings
    predictor: ComponentSpec
    selector: ComponentSpec
    constraints: tuple[ComponentSpec, ...]
    cost_terms: tuple[ComponentSpec, ...] = field(default_factory=tuple)


LABEL_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")
COMPOSITION_KEYS = ("description", "trajectories", "predictor", "selector", "constraints", "cost_terms")
#: Sections under an old name -> the name each now has, as the kinds they hold
#: (:data:`navkit.plugin.components.KIND_ALIASES`): ``[planner]`` is read as ``[selector]``.
OLD_SECTIONS = KIND_ALIASES


def preset_names() -> list[str]:
    """Names of the compositions shipped with navkit."""
    return sorted(
        p.name[: -len(".toml")]
        for p in importlib.resources.files(_PRESET_PACKAGE).iterdir()
        if p.name.endswith(".toml")
    )


def resolve_composition_source(name_or_path: str | Path) -> Path:
    """The file behind a preset name or a path; unknown names list the presets."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or looks_like_path(text):
        return Path(text)
    presets = preset_names()
    if text not in presets:
        raise ConfigError(
            text,
            "",
            f"unknown planner preset{did_you_mean(text, presets)}; presets: {', '.join(presets)}; or give the path of "
            "a .toml file",
        )
    return Path(str(importlib.resources.files(_PRESET_PACKAGE) / f"{text}.toml"))


def load_composition(name_or_path: str | Path, registry: ComponentRegistry) -> PlannerComposition:
    """Read and validate a composition (preset name or TOML path) against ``registry``,
    its ``extends`` chain resolved (:func:`read_composition`)."""
    return read_composition(name_or_path).build(registry)


@dataclass(frozen=True)
class Origin:
    """Where a component of a resolved composition was written: the file and the key path
    in it (``cost_terms.left_turn`` in an extension, ``cost_terms[2]`` in a plain file), and
    a hint for an unknown name (an extension's new item whose label is no base item's)."""

    source: str
    key_path: str
    hint: str = ""


@dataclass(frozen=True)
class ResolvedComposition:
    """A composition file with its ``extends`` chain applied.

    path: the file asked for. table: the composition as one plain table (no ``extends``).
    chain: the files read, the asked-for one first and the last base at the end.
    origins: the resolved key path of each component (``predictor``, ``cost_terms[3]``) ->
    where it was last written, for messages."""

    path: Path
    table: dict[str, Any]
    chain: tuple[Path, ...]
    origins: Mapping[str, Origin]

    def build(self, registry: ComponentRegistry) -> PlannerComposition:
        """The composition validated against ``registry``, named for its file, each message
        blaming the file and key where the offending value was written."""
        return composition_from_table(
            self.table, registry, source=str(self.path), name=self.path.stem, origins=self.origins
        )


#: The list sections an extension may edit by label.
LIST_SECTIONS = ("constraints", "cost_terms")
#: The component tables an extension edits key by key.
TABLE_SECTIONS = ("trajectories", "predictor", "selector")


#: The longest ``extends`` chain a composition may have, in files, the base included (a
#: longer one is refused at once, naming the file where it begins, not after a deep recursion).
MAX_EXTENDS_DEPTH = 32


def read_composition(name_or_path: str | Path) -> ResolvedComposition:
    """Read a composition file and apply its ``extends`` chain (docs/configuration.md,
    "Extending a composition"): a base named by preset or by a path relative to the file
    that names it, which may extend another in turn. A loop or an unknown base is a
    :class:`ConfigError`."""
    path = resolve_composition_source(name_or_path)
    return _resolve(path, ())


def composition_digest(name_or_path: str | Path) -> str | None:
    """sha256 of what a composition reads: its file's, or, for an extension, one over every
    file of its chain (so that an edited base makes a different run). None if the file is
    missing."""

    path = resolve_composition_source(name_or_path)
    if not path.is_file():
        return None
    chain = read_composition(path).chain
    if len(chain) == 1:
        return file_digest(path)
    return hashlib.sha256(" ".join(str(file_digest(p)) for p in chain).encode()).hexdigest()


def current_spelling(table: Mapping[str, Any], source: str) -> tuple[dict[str, Any], dict[str, str]]:
    """``table`` with each old section name (:data:`OLD_SECTIONS`) replaced by the one it
    now has, in place; and, for messages, each renamed section -> the name the file wrote.
    A file that writes both spellings of one section is refused."""
    written: dict[str, str] = {}
    out: dict[str, Any] = {}
    for key, value in table.items():
        new = OLD_SECTIONS.get(key)
        if new is None:
            out[key] = value
            continue
        if new in table:
            raise ConfigError(
                source, key, f"[{key}] is the old spelling of [{new}], and this file has both: keep [{new}] alone"
            )
        out[new] = value
        written[new] = key
    return out, written


def _resolve(path: Path, below: tuple[Path, ...]) -> ResolvedComposition:
    source = str(path)
    table, written = current_spelling(read_toml(path), source)
    if "extends" not in table:
        origins = {key: Origin(source, written.get(key, key)) for key in TABLE_SECTIONS if key in table}
        for key in LIST_SECTIONS:
            items = table.get(key)
            if isinstance(items, list):
                origins.update({f"{key}[{i}]": Origin(source, f"{key}[{i}]") for i in range(len(items))})
        return ResolvedComposition(path, dict(table), (path,), origins)
    check_keys(table, ("extends", *COMPOSITION_KEYS), source, what="section")
    reference = table["extends"]
    if not isinstance(reference, str) or not reference:
        raise ConfigError(
            source, "extends", f"expected a preset name or the path of a composition file, found {reference!r}"
        )
    if looks_like_path(reference):
        base_path = path.parent / reference
    else:
        try:
            base_path = resolve_composition_source(reference)
        except ConfigError as exc:
            raise ConfigError(source, "extends", exc.problem) from None
    if not base_path.is_file():
        raise ConfigError(
            source, "extends", f"no composition file {str(base_path)!r} ({reference!r}, relative to this file's folder)"
        )
    visited = (*below, path)
    if len(visited) >= MAX_EXTENDS_DEPTH:
        raise ConfigError(
            source,
            "extends",
            f"a chain of more than {MAX_EXTENDS_DEPTH} files (from {visited[0]}); "
            f"expected at most {MAX_EXTENDS_DEPTH}, each extending the next",
        )
    if any(base_path.resolve() == p.resolve() for p in visited):
        loop = " extends ".join(str(p) for p in (*visited, base_path))
        raise ConfigError(source, "extends", f"a loop of extensions: {loop}")
    base = _resolve(base_path, visited)
    edits = {k: v for k, v in table.items() if k != "extends"}
    merged, origins = _extend(base, edits, source, written)
    if "description" not in edits:  # the base's would describe the base, not this extension
        merged["description"] = _extension_description(reference, edits)
    return ResolvedComposition(path, merged, (path, *base.chain), origins)


def _extension_description(reference: str, edits: Mapping[str, Any]) -> str:
    """What an extension that writes no ``description`` is described as: the base it
    extends (``reference`` as written) and what it changes, such as ``Extends enhanced,
    changing predictor, cost_terms.smooth_turning``."""
    changed = []
    for key, value in edits.items():
        if key in LIST_SECTIONS and isinstance(value, Mapping):  # edits by label
            changed += [f"{key}.{label}" for label in value]
        else:
            changed.append(key)
    return f"Extends {reference}, changing {', '.join(changed) if changed else 'nothing'}"


def _extend(
    base: ResolvedComposition, edits: Mapping[str, Any], source: str, written: Mapping[str, str]
) -> tuple[dict[str, Any], dict[str, Origin]]:
    """The base's table with an extension's sections applied, and the origins after.
    written: a renamed section -> the name the extension wrote (:func:`current_spelling`)."""
    table = dict(base.table)
    origins = dict(base.origins)
    for key, value in edits.items():
        if key == "description":
            table[key] = value
        elif key in TABLE_SECTIONS:
            as_written = written.get(key, key)
            if not isinstance(value, Mapping):
                raise ConfigError(
                    source, as_written, f"expected a table ([{as_written}]) of keys to change, found {value!r}"
                )
            table[key] = _edit_component(
                table.get(key, {"name": DEFAULT_TRAJECTORY_GENERATOR} if key == "trajectories" else {}), value, key
            )
            origins[key] = Origin(source, as_written)
        elif isinstance(value, list):  # an array replaces the base's list
            table[key] = value
            origins = {k: o for k, o in origins.items() if not k.startswith(f"{key}[")}
            origins.update({f"{key}[{i}]": Origin(source, f"{key}[{i}]") for i in range(len(value))})
        elif isinstance(value, Mapping):
            table[key], origins = _edit_list(table.get(key, []), value, key, base, source, origins)
        else:
            raise ConfigError(
                source,
                key,
                f"expected [{key}.LABEL] tables (edit, add or remove items by label) or [[{key}]] (replace the list), "
                f"found {value!r}",
            )
    return table, origins


def _edit_component(old: Mapping[str, Any], edit: Mapping[str, Any], key: str) -> dict[str, Any]:
    """A component table with an edit applied: keys merged, or, when the edit names
    another component, the edit alone (the old one's parameters belong to the old one).
    [trajectories] keeps the composition's time axis either way."""
    if "name" in edit and edit["name"] != old.get("name"):
        kept = {k: old[k] for k in TIME_AXIS_KEYS if k in old} if key == "trajectories" else {}
        return {**kept, **edit}
    return {**old, **edit}


def _edit_list(
    items: Any, edits: Mapping[str, Any], key: str, base: ResolvedComposition, source: str, origins: dict[str, Origin]
) -> tuple[list[dict[str, Any]], dict[str, Origin]]:
    """A list section with ``[key.LABEL]`` edits applied, in the order written: an item of
    the base with that label is changed (``remove = true`` drops it); a new label is
    appended, as the component the table names (its label when it names none)."""
    if not isinstance(items, list):
        items = []
    entries = [
        (dict(item), origins.get(f"{key}[{i}]", Origin(str(base.path), f"{key}[{i}]"))) for i, item in enumerate(items)
    ]

    def label_of(item: Mapping[str, Any]) -> Any:
        return item.get("label", item.get("name"))

    for label, edit in edits.items():
        where = f"{key}.{label}"
        if not isinstance(edit, Mapping):
            raise ConfigError(source, where, f"expected a table of keys to change (or remove = true), found {edit!r}")
        if "label" in edit:
            raise ConfigError(
                source,
                f"{where}.label",
                "in an extension an item's label is its table's key; to rename one, remove it and add it under the new "
                "label",
            )
        labels = [label_of(item) for item, _ in entries]
        if "remove" in edit:
            if edit["remove"] is not True or len(edit) > 1:
                raise ConfigError(
                    source, where, f"remove = true drops the item and takes no other key; found {dict(edit)!r}"
                )
            if label not in labels:
                raise ConfigError(
                    source,
                    where,
                    f"no item labelled {label!r} to remove in {base.path.stem}{did_you_mean(label, labels)}; items: "
                    f"{', '.join(map(str, labels)) or 'none'}",
                )
            del entries[labels.index(label)]
        elif label in labels:
            index = labels.index(label)
            old = entries[index][0]
            new = _edit_component(old, edit, key)
            if label != new.get("name"):
                new["label"] = label
            entries[index] = (new, Origin(source, where))
        else:
            hint = (
                (
                    f" (no item of {base.path.stem} is labelled {label!r}{did_you_mean(label, labels)}; its items: "
                    f"{', '.join(map(str, labels)) or 'none'})"
                )
                if "name" not in edit
                else ""
            )
            new = {"name": label, **edit}
            if new["name"] != label:
                new["label"] = label
            entries.append((new, Origin(source, where, hint)))
    others = {k: o for k, o in origins.items() if not k.startswith(f"{key}[")}
    others.update({f"{key}[{i}]": origin for i, (_, origin) in enumerate(entries)})
    return [item for item, _ in entries], others


def composition_from_table(
    table: Mapping[str, Any],
    registry: ComponentRegistry,
    *,
    source: str = "<dict>",
    name: str = "custom",
    origins: Mapping[str, Origin] | None = None,
) -> PlannerComposition:
    """Validate a composition given as a (TOML-shaped) mapping, without ``extends`` (see
    :func:`read_composition`). origins: where each component was written, for messages
    (default: ``source`` at its key path)."""
    origins = origins or {}
    if "extends" in table:
        raise ConfigError(
            source, "extends", "a composition given as a table cannot extend another: resolve it with read_composition"
        )
    _refuse_old_layout(table, source)
    table, written = current_spelling(table, source)
    check_keys(table, COMPOSITION_KEYS, source, what="section")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(source, "description", f"expected a string, found {description!r}")
    trajectories_table = table.get("trajectories", {"name": DEFAULT_TRAJECTORY_GENERATOR})
    if not isinstance(trajectories_table, Mapping):
        raise ConfigError(
            source,
            "trajectories",
            f"expected a table ([trajectories]) with a generator's name, found {trajectories_table!r}",
        )
    rollout = build(
        RolloutSettings,
        {k: v for k, v in trajectories_table.items() if k in TIME_AXIS_KEYS},
        *_where(origins, "trajectories", source)[:2],
        "[trajectories]",
    )
    generator_table = {
        "name": DEFAULT_TRAJECTORY_GENERATOR,
        **{k: v for k, v in trajectories_table.items() if k not in TIME_AXIS_KEYS},
    }
    trajectories = component_spec_from_value(
        generator_table, "trajectory_generator", registry, *_where(origins, "trajectories", source)
    )
    for required in ("predictor", "selector"):
        if required not in table:
            raise ConfigError(source, required, f"missing; expected a [{required}] table with at least a name")
    predictor = component_spec_from_value(
        table["predictor"], "predictor", registry, *_where(origins, "predictor", source)
    )
    if "selector" in written and "selector" not in origins:
        origins = {**origins, "selector": Origin(source, written["selector"])}
    selector = component_spec_from_value(table["selector"], "selector", registry, *_where(origins, "selector", source))
    constraints = _component_list(table.get("constraints", []), "constraint", registry, source, "constraints", origins)
    cost_terms = _component_list(table.get("cost_terms", []), "cost_term", registry, source, "cost_terms", origins)
    if not cost_terms:
        raise ConfigError(
            source, "cost_terms", "expected at least one [[cost_terms]] table; a planner with no cost cannot choose"
        )
    if all(spec.weight == 0 for spec in cost_terms):
        warnings.warn(
            f"{source}: cost_terms: every weight is 0 ({', '.join(spec.label for spec in cost_terms)}): every "
            "candidate costs the same, so only the selector's tie rule chooses (for dwa: the fastest, then the one "
            "turning least)",
            NavkitWarning,
            stacklevel=2,
        )
    return PlannerComposition(
        name, source, description, trajectories, rollout, predictor, selector, constraints, cost_terms
    )


def _refuse_old_layout(table: Mapping[str, Any], source: str) -> None:
    """The [window] and [rollout] tables of navkit 0.1 are refused, with what to write instead."""
    old = [key for key in ("window", "rollout") if key in table]
    if not old:
        return
    tables = f"[{'] and ['.join(old)}] {'are' if len(old) > 1 else 'is'} no longer read"
    if "trajectories" in table:
        raise ConfigError(
            source,
            old[0],
            f"{tables}, and this file has a [trajectories] table too: write the time axis (horizon_s, step_s) and the "
            f"generator's own parameters in [trajectories] and remove [{'] and ['.join(old)}] "
            f'(docs/configuration.md, "[trajectories]")',
        )
    merged: dict[str, Any] = {"name": DEFAULT_TRAJECTORY_GENERATOR}
    for key in ("rollout", "window"):
        value = table.get(key, {})
        if isinstance(value, Mapping):
            merged.update(value)
    lines = "; ".join(f"{k} = {json.dumps(v)}" for k, v in merged.items())
    raise ConfigError(
        source,
        old[0],
        f"{tables}: the candidates come from a trajectory "
        f"generator, chosen in one [trajectories] table that also holds the time axis. Write instead: "
        f'[trajectories] {lines} (docs/configuration.md, "[trajectories]")',
    )


def parse_component_spec(text: str, kind: str, registry: ComponentRegistry, source: str) -> ComponentSpec:
    """A component written on the command line: ``name`` or ``name:key=value,key=value``,
    each value in TOML syntax (``sigma_m=0.05``, ``dynamics="constant_acceleration"``).
    Its label in tables is the text itself."""
    name, _, rest = text.partition(":")
    table: dict[str, Any] = {"name": name}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ConfigError(source, text, f"expected name:key=value,key=value; found {item!r}")
        try:
            table[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            try:  # a bare word is a string
                table[key.strip()] = tomllib.loads(f"v = {json.dumps(value.strip())}")["v"]
            except tomllib.TOMLDecodeError:
                raise ConfigError(source, text, f"value {value!r} of {key!r} is not a TOML value") from None
    spec = component_spec_from_value(table, kind, registry, source, text)
    return dataclasses.replace(spec, label=text)


def _where(origins: Mapping[str, Origin], key_path: str, source: str) -> tuple[str, str, str]:
    """(source, key path, hint) of a component for messages."""
    origin = origins.get(key_path)
    return (origin.source, origin.key_path, origin.hint) if origin else (source, key_path, "")


def _component_list(
    value: Any,
    kind: str,
    registry: ComponentRegistry,
    source: str,
    key: str,
    origins: Mapping[str, Origin] | None = None,
) -> tuple[ComponentSpec, ...]:
    if not isinstance(value, list):
        raise ConfigError(source, key, f"expected an array of tables ([[{key}]]), found {value!r}")
    where = [_where(origins or {}, f"{key}[{i}]", source) for i in range(len(value))]
    specs = tuple(component_spec_from_value(item, kind, registry, *w) for item, w in zip(value, where, strict=True))
    seen: dict[str, str] = {}
    for spec, (item_source, _, _) in zip(specs, where, strict=True):
        if spec.label in seen:
            raise ConfigError(
                item_source,
                f"{spec.key_path}.name",
                f"{spec.label!r} appears twice (also at {seen[spec.label]}); give one of them a distinct 'label'",
            )
        seen[spec.label] = spec.key_path
    return specs


def component_spec_from_value(
    value: Any, kind: str, registry: ComponentRegistry, source: str, key_path: str, hint: str = ""
) -> ComponentSpec:
    if not isinstance(value, Mapping):
        raise ConfigError(source, key_path, f"expected a table with a 'name', found {value!r}")
    if "name" not in value:
        raise ConfigError(
            source,
            f"{key_path}.name",
            f"missing; expected the name of a {kind.replace('_', ' ')}: {', '.join(registry.names(kind))}",
        )
    name = value["name"]
    if not isinstance(name, str):
        raise ConfigError(source, f"{key_path}.name", f"expected a string, found {name!r}")
    try:
        info = registry.get(kind, name)
    except UnknownComponentError as exc:
        raise ConfigError(source, f"{key_path}.name", f"{exc}{hint}") from None
    params = {k: v for k, v in value.items() if k not in ("name", "label", "weight", "span_floor")}
    label = value.get("label", name)
    if not isinstance(label, str) or not LABEL_PATTERN.match(label):
        raise ConfigError(
            source,
            f"{key_path}.label",
            f"expected letters, digits, '_' or '-', starting with a letter; found {label!r}",
        )
    weight = span_floor = None
    if kind == "cost_term":
        if "weight" not in value:
            raise ConfigError(source, f"{key_path}.weight", "missing; every cost term needs a weight (a number >= 0)")
        weight = value["weight"]
        if (
            isinstance(weight, bool)
            or not isinstance(weight, (int, float))
            or not weight >= 0
            or weight == float("inf")
        ):
            raise ConfigError(source, f"{key_path}.weight", f"expected a finite number >= 0, found {weight!r}")
        weight = float(weight)
        span_floor = value.get("span_floor")
        if span_floor is not None and (
            isinstance(span_floor, bool)
            or not isinstance(span_floor, (int, float))
            or not 0 <= span_floor < float("inf")
        ):
            raise ConfigError(source, f"{key_path}.span_floor", f"expected a finite number >= 0, found {span_floor!r}")
    elif "weight" in value or "span_floor" in value:
        key = "weight" if "weight" in value else "span_floor"
        raise ConfigError(
            source,
            f"{key_path}.{key}",
            f"a {kind.replace('_', ' ')} takes no {key}"
            + (" (a constraint is on or off: leave it out to turn it off)" if kind == "constraint" else ""),
        )
    # Build once now so every parameter error surfaces while loading, with its key path.
    component = build(info.target, params, source, key_path, f"{kind.replace('_', ' ')} {name!r}")
    del component
    return ComponentSpec(
        kind, name, label, dict(params), key_path, weight, None if span_floor is None else float(span_floor)
    )


def component_table(spec: ComponentSpec, registry: ComponentRegistry) -> dict[str, Any]:
    """A component as a composition or scenario file writes it, every parameter spelled out
    (defaults included; a parameter whose default is None is left out, as TOML has no null):
    ``name``, ``label`` if it differs, ``weight`` and ``span_floor`` of a cost term, then the
    parameters in field order."""

    table: dict[str, Any] = {"name": spec.name}
    if spec.label != spec.name:
        table["label"] = spec.label
    if spec.weight is not None:
        table["weight"] = spec.weight
    if spec.span_floor is not None:
        table["span_floor"] = spec.span_floor
    for name, parameter in parameters_of(registry.get(spec.kind, spec.name).target).items():
        value = spec.params[name] if name in spec.params else (None if parameter.required else parameter.default)
        if isinstance(value, Mapping) and dataclasses.is_dataclass(parameter.annotation):
            value = convert(
                value, parameter.annotation, "", name
            )  # a table of a dataclass: its defaults written out too
        if value is not None:
            table[name] = plain_value(value)
    return table


def composition_table(composition: PlannerComposition, registry: ComponentRegistry) -> dict[str, Any]:
    """The composition as one plain table, every default written out: what ``navkit show
    preset`` prints as TOML, and loads back to the same planner."""
    generator = component_table(composition.trajectories, registry)
    trajectories = {
        "name": generator.pop("name"),
        "horizon_s": composition.rollout.horizon_s,
        "step_s": composition.rollout.step_s,
        **generator,
    }
    return {
        "description": composition.description,
        "trajectories": trajectories,
        "predictor": component_table(composition.predictor, registry),
        "selector": component_table(composition.selector, registry),
        "constraints": [component_table(spec, registry) for spec in composition.constraints],
        "cost_terms": [component_table(spec, registry) for spec in composition.cost_terms],
    }
