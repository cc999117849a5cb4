"""Planner compositions: which predictor, constraints, cost terms and planner, from TOML.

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
    [planner]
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
import importlib.resources
import json
import re
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navkit.components import MAX_CANDIDATES  # noqa: F401  (the bound on candidates per tick, re-exported)
from navkit.config import build, check_keys, looks_like_path, read_toml
from navkit.errors import ConfigError, NavkitWarning, UnknownComponentError, did_you_mean
from navkit.registry import ComponentRegistry

_PRESET_PACKAGE = "navkit.presets"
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
        from navkit.rollout import rollout_time_axis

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
    planner: ComponentSpec
    constraints: tuple[ComponentSpec, ...]
    cost_terms: tuple[ComponentSpec, ...] = field(default_factory=tuple)


_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")
_TOP_KEYS = ("description", "trajectories", "predictor", "planner", "constraints", "cost_terms")


def preset_names() -> list[str]:
    """Names of the compositions shipped with navkit."""
    return sorted(p.name[: -len(".toml")] for p in importlib.resources.files(_PRESET_PACKAGE).iterdir() if p.name.endswith(".toml"))


def resolve_composition_source(name_or_path: str | Path) -> Path:
    """The file behind a preset name or a path; unknown names list the presets."""
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or looks_like_path(text):
        return Path(text)
    presets = preset_names()
    if text not in presets:
        raise ConfigError(
            text, "", f"unknown planner preset{did_you_mean(text, presets)}; presets: {', '.join(presets)}; or give the path of a .toml file"
        )
    return Path(str(importlib.resources.files(_PRESET_PACKAGE) / f"{text}.toml"))


def load_composition(name_or_path: str | Path, registry: ComponentRegistry) -> PlannerComposition:
    """Read and validate a composition (preset name or TOML path) against ``registry``."""
    path = resolve_composition_source(name_or_path)
    table = read_toml(path)
    name = path.stem
    return composition_from_table(table, registry, source=str(path), name=name)


def composition_from_table(
    table: Mapping[str, Any], registry: ComponentRegistry, *, source: str = "<dict>", name: str = "custom"
) -> PlannerComposition:
    """Validate a composition given as a (TOML-shaped) mapping."""
    _refuse_old_layout(table, source)
    check_keys(table, _TOP_KEYS, source, what="section")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(source, "description", f"expected a string, found {description!r}")
    trajectories_table = table.get("trajectories", {"name": DEFAULT_TRAJECTORY_GENERATOR})
    if not isinstance(trajectories_table, Mapping):
        raise ConfigError(source, "trajectories", f"expected a table ([trajectories]) with a generator's name, found {trajectories_table!r}")
    rollout = build(
        RolloutSettings, {k: v for k, v in trajectories_table.items() if k in TIME_AXIS_KEYS}, source, "trajectories", "[trajectories]"
    )
    generator_table = {"name": DEFAULT_TRAJECTORY_GENERATOR, **{k: v for k, v in trajectories_table.items() if k not in TIME_AXIS_KEYS}}
    trajectories = _component(generator_table, "trajectory_generator", registry, source, "trajectories")
    for required in ("predictor", "planner"):
        if required not in table:
            raise ConfigError(source, required, f"missing; expected a [{required}] table with at least a name")
    predictor = _component(table["predictor"], "predictor", registry, source, "predictor")
    planner = _component(table["planner"], "planner", registry, source, "planner")
    constraints = _component_list(table.get("constraints", []), "constraint", registry, source, "constraints")
    cost_terms = _component_list(table.get("cost_terms", []), "cost_term", registry, source, "cost_terms")
    if not cost_terms:
        raise ConfigError(source, "cost_terms", "expected at least one [[cost_terms]] table; a planner with no cost cannot choose")
    if all(spec.weight == 0 for spec in cost_terms):
        warnings.warn(
            f"{source}: cost_terms: every weight is 0 ({', '.join(spec.label for spec in cost_terms)}): every candidate "
            "costs the same, so only the planner's tie rule chooses (for dwa: the fastest, then the one turning least)",
            NavkitWarning, stacklevel=2,
        )
    return PlannerComposition(name, source, description, trajectories, rollout, predictor, planner, constraints, cost_terms)


def _refuse_old_layout(table: Mapping[str, Any], source: str) -> None:
    """The [window] and [rollout] tables of navkit 0.1 are refused, with what to write instead."""
    old = [key for key in ("window", "rollout") if key in table]
    if not old:
        return
    tables = f"[{'] and ['.join(old)}] {'are' if len(old) > 1 else 'is'} no longer read"
    if "trajectories" in table:
        raise ConfigError(
            source, old[0],
            f"{tables}, and this file has a [trajectories] table too: write the time axis (horizon_s, step_s) and the "
            f"generator's own parameters in [trajectories] and remove [{'] and ['.join(old)}] "
            f"(docs/configuration.md, \"[trajectories]\")",
        )
    merged: dict[str, Any] = {"name": DEFAULT_TRAJECTORY_GENERATOR}
    for key in ("rollout", "window"):
        value = table.get(key, {})
        if isinstance(value, Mapping):
            merged.update(value)
    lines = "; ".join(f"{k} = {json.dumps(v)}" for k, v in merged.items())
    raise ConfigError(
        source, old[0],
        f"{tables}: the candidates come from a trajectory "
        f"generator, chosen in one [trajectories] table that also holds the time axis. Write instead: "
        f"[trajectories] {lines} (docs/configuration.md, \"[trajectories]\")",
    )


def parse_component_spec(text: str, kind: str, registry: ComponentRegistry, source: str) -> ComponentSpec:
    """A component written on the command line: ``name`` or ``name:key=value,key=value``,
    each value in TOML syntax (``sigma_m=0.05``, ``dynamics="constant_acceleration"``).
    Its label in tables is the text itself."""
    name, _, rest = text.partition(":")
    table: dict[str, Any] = {"name": name}
    for i, item in enumerate(filter(None, rest.split(","))):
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
    spec = _component(table, kind, registry, source, text)
    return dataclasses.replace(spec, label=text)


def _component_list(value: Any, kind: str, registry: ComponentRegistry, source: str, key: str) -> tuple[ComponentSpec, ...]:
    if not isinstance(value, list):
        raise ConfigError(source, key, f"expected an array of tables ([[{key}]]), found {value!r}")
    specs = tuple(_component(item, kind, registry, source, f"{key}[{i}]") for i, item in enumerate(value))
    seen: dict[str, str] = {}
    for spec in specs:
        if spec.label in seen:
            raise ConfigError(
                source, f"{spec.key_path}.name",
                f"{spec.label!r} appears twice (also at {seen[spec.label]}); give one of them a distinct 'label'",
            )
        seen[spec.label] = spec.key_path
    return specs


def _component(value: Any, kind: str, registry: ComponentRegistry, source: str, key_path: str) -> ComponentSpec:
    if not isinstance(value, Mapping):
        raise ConfigError(source, key_path, f"expected a table with a 'name', found {value!r}")
    if "name" not in value:
        raise ConfigError(source, f"{key_path}.name", f"missing; expected the name of a {kind.replace('_', ' ')}: {', '.join(registry.names(kind))}")
    name = value["name"]
    if not isinstance(name, str):
        raise ConfigError(source, f"{key_path}.name", f"expected a string, found {name!r}")
    try:
        info = registry.get(kind, name)
    except UnknownComponentError as exc:
        raise ConfigError(source, f"{key_path}.name", str(exc)) from None
    params = {k: v for k, v in value.items() if k not in ("name", "label", "weight", "span_floor")}
    label = value.get("label", name)
    if not isinstance(label, str) or not _LABEL.match(label):
        raise ConfigError(source, f"{key_path}.label", f"expected letters, digits, '_' or '-', starting with a letter; found {label!r}")
    weight = span_floor = None
    if kind == "cost_term":
        if "weight" not in value:
            raise ConfigError(source, f"{key_path}.weight", "missing; every cost term needs a weight (a number >= 0)")
        weight = value["weight"]
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not weight >= 0 or weight == float("inf"):
            raise ConfigError(source, f"{key_path}.weight", f"expected a finite number >= 0, found {weight!r}")
        weight = float(weight)
        span_floor = value.get("span_floor")
        if span_floor is not None and (isinstance(span_floor, bool) or not isinstance(span_floor, (int, float)) or not 0 <= span_floor < float("inf")):
            raise ConfigError(source, f"{key_path}.span_floor", f"expected a finite number >= 0, found {span_floor!r}")
    elif "weight" in value or "span_floor" in value:
        key = "weight" if "weight" in value else "span_floor"
        raise ConfigError(
            source, f"{key_path}.{key}",
            f"a {kind.replace('_', ' ')} takes no {key}" + (" (a constraint is on or off: leave it out to turn it off)" if kind == "constraint" else ""),
        )
    # Build once now so every parameter error surfaces while loading, with its key path.
    component = build(info.target, params, source, key_path, f"{kind.replace('_', ' ')} {name!r}")
    del component
    return ComponentSpec(kind, name, label, dict(params), key_path, weight, None if span_floor is None else float(span_floor))
