"""The sweep spec: the axis-path language (``constraints.predicted_collision.margin_m``),
the spec's file format (docs/sweeps.md), and its resolution into checked points.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navkit.assembly.composition import (
    COMPOSITION_KEYS,
    LABEL_PATTERN,
    OLD_SECTIONS,
    RolloutSettings,
    composition_from_table,
    read_composition,
)
from navkit.assembly.parameters import (
    NO_DEFAULT,
    check_keys,
    looks_like_path,
    parameters_of,
)
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError, NavkitError, did_you_mean
from navkit.experiments.compare import planner_label
from navkit.io.files import read_toml
from navkit.local_planner import LocalPlanner
from navkit.sim.scenario import (
    SCENARIO_KEYS,
    ObstacleGroup,
    Range,
    RobotSpec,
    StaticObject,
    obstacle_free_time_s,
    resolve_scenario_source,
    scenario_from_table,
    seed_range_problem,
)

DESIGNS = ("one_at_a_time", "grid")
SPEC_KEYS = ("description", "scenario", "planners", "design", "include_base", "trials", "axes")
PLANNER_KEYS = ("label", "base", "set")

# The top-level keys of the two kinds of tables an axis may reach into: a composition's
# and a scenario's sections, less their names and descriptions.
_COMPOSITION_TOP = tuple(key for key in COMPOSITION_KEYS if key != "description")
_SCENARIO_TOP = tuple(key for key in SCENARIO_KEYS if key not in ("name", "description"))


def _same_number(value: Any) -> Any:
    """``value`` with every number as a float (True and False kept as they are), so that
    1 and 1.0 compare as the one value they set."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, list):
        return [_same_number(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _same_number(v) for k, v in value.items()}
    return value


#: The largest magnitude of a number in an axis value: past 1e15 a float no longer holds
#: every whole number (2**53 is about 9.0e15), and the summary figure cannot lay out an
#: axis that spans 1e308. No parameter navkit takes comes near it.
MAX_AXIS_MAGNITUDE = 1e15
#: The most points a sweep may have (each is built and checked before any episode, about
#: 2 ms a point) and the most episodes (every row is read back for the report).
MAX_POINTS = 10_000
MAX_EPISODES = 1_000_000


def _writable(value: Any) -> bool:
    """Whether every number in an axis value (a number, or an array or table of them) is
    finite and at most :data:`MAX_AXIS_MAGNITUDE` in magnitude."""
    if isinstance(value, bool) or isinstance(value, str):
        return True
    if isinstance(value, (int, float)):
        return math.isfinite(value) and abs(value) <= MAX_AXIS_MAGNITUDE
    if isinstance(value, Mapping):
        return all(_writable(v) for v in value.values())
    if isinstance(value, list):
        return all(_writable(v) for v in value)
    return True


def _check_size(spec: SweepSpec) -> None:
    """Refuse, before a point is expanded, a design of more than :data:`MAX_POINTS` points
    or :data:`MAX_EPISODES` episodes, counted from the axes' lengths."""
    lengths = [len(axis.values) for axis in spec.axes]
    points = math.prod(lengths) if spec.design == "grid" else sum(lengths) + int(spec.include_base)
    episodes = points * spec.trials * len(spec.planners)
    shape = " x ".join(map(str, lengths)) if spec.design == "grid" else " + ".join(map(str, lengths))
    if points > MAX_POINTS:
        raise ConfigError(
            spec.source,
            "axes",
            f"expected at most {MAX_POINTS} points (each is built and checked before "
            f"any episode), found {points} ({spec.design}: {shape}); split the sweep, or sample fewer values",
        )
    if episodes > MAX_EPISODES:
        raise ConfigError(
            spec.source,
            "axes",
            f"expected at most {MAX_EPISODES} episodes, found {episodes} ({points} points "
            f"x {spec.trials} trials x {len(spec.planners)} planners); split the sweep over seeds or axes",
        )


def _axis_key(name: str) -> str:
    """How an error names an axis: ``axes.a_h``, or ``axes."cost_terms.heading.weight"``
    (a path as TOML quotes it)."""
    return f"axes.{json.dumps(name) if '.' in name or '[' in name else name}"


class SweepError(NavkitError):
    """A sweep that cannot run as written, or a run folder that cannot be reported."""


# --- axis paths --------------------------------------------------------------------------------

_STEP = re.compile(r"^([A-Za-z_][A-Za-z0-9_\-]*)(?:\[(\d+)\])?$")


def parse_path(path: str) -> list[str | int]:
    """``"obstacles[0].motion.speed_m_s"`` -> ``["obstacles", 0, "motion", "speed_m_s"]``.
    A first key in an old spelling (``planner``, :data:`OLD_SECTIONS`) is read as the
    section it now names (``selector``). Raises ValueError on anything else."""
    if not isinstance(path, str) or not path:
        raise ValueError(f"expected a dotted path such as cost_terms.heading.weight, found {path!r}")
    steps: list[str | int] = []
    for piece in path.split("."):
        m = _STEP.match(piece)
        if not m:
            raise ValueError(f"{path!r}: {piece!r} is not a key, key[index] or label")
        steps.append(m.group(1))
        if m.group(2) is not None:
            steps.append(int(m.group(2)))
    if steps[0] in OLD_SECTIONS:
        steps[0] = OLD_SECTIONS[str(steps[0])]
    return steps


def path_target(path: str) -> str:
    """``"composition"`` or ``"scenario"``: which table the path's first key belongs to."""
    first = parse_path(path)[0]
    if first in _COMPOSITION_TOP:
        return "composition"
    if first in _SCENARIO_TOP:
        return "scenario"
    raise ValueError(
        f"{path!r}: {first!r} is neither a composition's key ({', '.join(_COMPOSITION_TOP)}) "
        f"nor a scenario's ({', '.join(_SCENARIO_TOP)}){did_you_mean(str(first), _COMPOSITION_TOP + _SCENARIO_TOP)}"
    )


#: Tables that name a component: (target, shape) -> (component kind, the keys a
#: composition or scenario adds to the component's own parameters).
_COMPONENT_TABLES = {
    ("composition", ("trajectories",)): ("trajectory_generator", ("name",)),
    ("composition", ("predictor",)): ("predictor", ("name",)),
    ("composition", ("selector",)): ("selector", ("name",)),
    ("composition", ("constraints", "[]")): ("constraint", ("name", "label")),
    ("composition", ("cost_terms", "[]")): ("cost_term", ("name", "label", "weight", "span_floor")),
    ("scenario", ("obstacles", "[]", "motion")): ("motion_model", ("name",)),
    ("scenario", ("sensors", "[]")): ("sensor", ("name", "label")),
}


def _schema(
    target: str, shape: tuple[str, ...], node: Mapping[str, Any], registry: ComponentRegistry
) -> tuple[list[str], list[type]]:
    """What a table at ``shape`` (keys from the top, ``"[]"`` for an array's item) may hold
    besides what it writes: (keys with no declared default, the classes whose parameters
    it takes, in the order their defaults apply)."""

    if shape == ():
        return list(_COMPOSITION_TOP if target == "composition" else _SCENARIO_TOP), []
    classes: list[type] = []
    if target == "composition" and shape == ("trajectories",):
        classes.append(RolloutSettings)  # the time axis, horizon_s and step_s
    if target == "scenario":
        dataclass = {
            ("robot",): RobotSpec,
            ("arena",): Range,
            ("obstacles", "[]", "spawn"): Range,
            ("obstacles", "[]"): ObstacleGroup,
            ("static", "[]"): StaticObject,
        }.get(shape)
        if dataclass is not None:
            return [], [dataclass]
    kind, keys = _COMPONENT_TABLES.get((target, shape), (None, ()))
    if kind is not None:
        name = node.get("name", "dwa_grid" if kind == "trajectory_generator" else None)
        try:
            classes.append(registry.get(kind, name).target)
        except Exception:  # an unknown name is reported when the table is validated
            pass
    return list(keys), classes


def _valid_keys(target: str, shape: tuple[str, ...], node: Mapping[str, Any], registry: ComponentRegistry) -> list[str]:
    """The keys a table at ``shape`` may hold: those written plus those its schema declares."""
    keys, classes = _schema(target, shape, node, registry)
    return sorted(set(node) | set(keys) | {k for cls in classes for k in parameters_of(cls)})


def _item_label(item: Any) -> str | None:
    return item.get("label", item.get("name")) if isinstance(item, Mapping) else None


def _walk(
    table: dict[str, Any], path: str, registry: ComponentRegistry, where: str, create: bool
) -> tuple[Any, str | int, Callable[[], Any]]:
    """Find the parent of ``path``'s last step in ``table``: (parent, last key, a function
    giving the value in effect there). ``create``: the last key may be one the schema
    declares but the table leaves out. Raises ValueError naming the path, the step and the
    valid keys (or labels, or the index range) at that level."""
    target = path_target(path)
    steps = parse_path(path)
    node: Any = table
    shape: tuple[str, ...] = ()
    done: list[str] = []
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        at = ".".join(done) or "the top level"
        if isinstance(node, list):
            if isinstance(step, int):
                if not 0 <= step < len(node):
                    raise ValueError(
                        f"{path!r}: index {step} out of range at {at} in {where} (it has {len(node)} items)"
                    )
                index = step
            else:
                labels = [_item_label(item) for item in node]
                if step not in labels:
                    raise ValueError(
                        f"{path!r}: no item labelled {step!r} in {at} of "
                        f"{where}{did_you_mean(step, [name for name in labels if name])}; "
                        f"items: {', '.join(str(name) for name in labels) or '(none)'}, or an index such as {at}[0]"
                    )
                if labels.count(step) > 1:
                    raise ValueError(
                        f"{path!r}: {labels.count(step)} items of {at} in {where} are labelled {step!r}; use an index"
                    )
                index = labels.index(step)
            done[-1] = f"{done[-1]}[{index}]" if isinstance(step, int) else done[-1]
            if not isinstance(step, int):
                done.append(step)
            shape = shape + ("[]",)
            if last:
                return node, index, lambda n=node, k=index: n[k]
            node = node[index]
            continue
        if not isinstance(node, Mapping):
            raise ValueError(f"{path!r}: {at} in {where} is a value ({node!r}), not a table; it has no key {step!r}")
        if isinstance(step, int):
            raise ValueError(f"{path!r}: {at} in {where} is a table, not an array; it takes no index")
        valid = _valid_keys(target, shape, node, registry)
        if step not in node:
            if step in valid and last and create:
                return (
                    node,
                    step,
                    lambda shape=shape, node=node, step=step: _declared_default(target, shape, node, step, registry),
                )
            if step in valid:
                raise ValueError(
                    f"{path!r}: {at}.{step} is not written in {where}; an axis can only go into tables the file has"
                )
            raise ValueError(
                f"{path!r}: unknown key {step!r} at {at} in {where}{did_you_mean(step, valid)}; valid keys there: "
                f"{', '.join(valid)}"
            )
        done.append(step)
        shape = shape + (step,)
        if last:
            return node, step, lambda n=node, k=step: n[k]
        node = node[step]
    raise AssertionError("unreachable")


def _declared_default(
    target: str, shape: tuple[str, ...], node: Mapping[str, Any], key: str, registry: ComponentRegistry
) -> Any:
    """The default of a key the table leaves out, or None where none is declared (the
    scenario's top-level keys, a cost term's weight and span_floor)."""

    for cls in _schema(target, shape, node, registry)[1]:
        parameter = parameters_of(cls).get(key)
        if parameter is not None and parameter.default is not NO_DEFAULT:
            default = parameter.default
            return list(default) if isinstance(default, tuple) else default
    return None


def get_path(table: dict[str, Any], path: str, registry: ComponentRegistry, where: str) -> Any:
    """The value ``path`` has in ``table`` (a declared default where the table leaves it out)."""
    parent, key, value = _walk(table, path, registry, where, create=True)
    return value()


def set_path(table: dict[str, Any], path: str, value: Any, registry: ComponentRegistry, where: str) -> dict[str, Any]:
    """A deep copy of ``table`` with ``path`` set to ``value``."""
    result = copy.deepcopy(table)
    parent, key, _ = _walk(result, path, registry, where, create=True)
    parent[key] = copy.deepcopy(value)
    return result


# --- the spec ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Axis:
    """One axis: its name (the path, or the name of a named axis), the paths it sets (each
    to the same value), their targets ("composition" or "scenario") and its values."""

    name: str
    paths: tuple[str, ...]
    targets: tuple[str, ...]
    values: tuple[Any, ...]


@dataclass(frozen=True)
class CompositionVariant:
    """A base composition: its label in rows, the file it comes from, and the settings
    (path -> value) the spec applies to it before any axis."""

    label: str
    source: str
    settings: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class Point:
    """One point of the design: its index, the axis varied (``"base"`` for the base itself,
    ``"grid"`` in a grid) with the value (None for the base and a grid), and the value of
    every axis changed there."""

    index: int
    axis: str
    value: Any
    settings: Mapping[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec (see the module docstring)."""

    source: str
    description: str
    scenario: str
    planners: tuple[CompositionVariant, ...]
    design: str
    include_base: bool
    seed: int
    trials: int
    axes: tuple[Axis, ...]
    table: Mapping[str, Any] = field(repr=False, default_factory=dict)
    #: Every point's tables, resolved and built once by :func:`sweep_spec_from_table`.
    resolved: tuple[ResolvedPoint, ...] = field(repr=False, default=(), compare=False)

    def points(self) -> list[Point]:
        """The design's points, in order."""
        points: list[Point] = []
        if self.design == "grid":
            for values in itertools.product(*(axis.values for axis in self.axes)):
                points.append(
                    Point(len(points), "grid", None, {a.name: v for a, v in zip(self.axes, values, strict=True)})
                )
            return points
        if self.include_base:
            points.append(Point(0, "base", None, {}))
        for axis in self.axes:
            for value in axis.values:
                points.append(Point(len(points), axis.name, value, {axis.name: value}))
        return points

    def episode_count(self) -> int:
        return len(self.points()) * self.trials * len(self.planners)


def _relative_to(spec_path: Path, text: str) -> str:
    """A file named in the spec, relative to the spec's folder; names (no ``/``, no
    ``.toml``) are left as they are."""
    if looks_like_path(text):
        path = Path(text)
        return str(path if path.is_absolute() else spec_path.parent / path)
    return text


def _flatten(table: Mapping[str, Any], is_leaf: Callable[[Any], bool], prefix: str = "") -> list[tuple[str, Any]]:
    """A table as (dotted path, value) pairs: dotted keys written unquoted make nested tables
    in TOML, which are joined back into paths, down to the values ``is_leaf`` accepts."""
    found: list[tuple[str, Any]] = []
    for key, value in table.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping) and not is_leaf(value):
            found.extend(_flatten(value, is_leaf, name))
        else:
            found.append((name, value))
    return found


def _is_named_axis(value: Any) -> bool:
    """A table {paths, values} (or {values}) is one axis, not a level of a path."""
    return isinstance(value, Mapping) and set(value) <= {"paths", "values"} and "values" in value


def load_sweep_spec(
    path: str | Path, registry: ComponentRegistry, *, progress: Callable[[int, int], None] | None = None
) -> SweepSpec:
    """Read and validate a sweep spec. Every path is checked against the base tables, and
    every point is built (scenario, compositions, local planners) before anything runs, so
    a value a component refuses is an error here. Raises ConfigError naming the file and key.
    progress: called with (points checked, points) while the points are built."""
    spec_path = Path(path)
    table = read_toml(spec_path)
    return sweep_spec_from_table(table, registry, source=str(spec_path), progress=progress)


def sweep_spec_from_table(
    table: Mapping[str, Any],
    registry: ComponentRegistry,
    *,
    source: str = "<dict>",
    progress: Callable[[int, int], None] | None = None,
) -> SweepSpec:
    """Validate a sweep spec given as a (TOML-shaped) mapping; see :func:`load_sweep_spec`."""
    spec_path = Path(source)
    check_keys(table, SPEC_KEYS, source, what="key")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(source, "description", f"expected a string, found {description!r}")
    scenario = table.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise ConfigError(
            source,
            "scenario",
            f"expected a scenario's name or file, found {scenario!r}"
            if "scenario" in table
            else "missing; expected a scenario's name or file",
        )
    scenario = _relative_to(spec_path, scenario)

    planners = _planners(table, source, spec_path)
    design = table.get("design", "one_at_a_time")
    if design not in DESIGNS:
        raise ConfigError(
            source,
            "design",
            f"expected one of {', '.join(DESIGNS)}, found {design!r}{did_you_mean(str(design), DESIGNS)}",
        )
    include_base = table.get("include_base", True)
    if not isinstance(include_base, bool):
        raise ConfigError(source, "include_base", f"expected true or false, found {include_base!r}")
    if "include_base" in table and design == "grid":
        raise ConfigError(
            source,
            "include_base",
            "only a one_at_a_time design has a base point; a grid's points are its axes' products",
        )

    trials = table.get("trials")
    if not isinstance(trials, Mapping):
        raise ConfigError(
            source,
            "trials",
            "missing; expected a table: [trials] seed = S, count = N"
            if trials is None
            else f"expected a table (seed, count), found {trials!r}",
        )
    check_keys(trials, ("seed", "count"), source, "trials")
    for key, least in (("seed", 0), ("count", 1)):
        value = trials.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ConfigError(
                source,
                f"trials.{key}",
                f"expected a whole number >= {least}, found {value!r}"
                if key in trials
                else f"missing; expected a whole number >= {least}",
            )
    problem = seed_range_problem(trials["seed"], trials["count"])
    if problem is not None:
        raise ConfigError(source, "trials.seed", problem)

    axes_table = table.get("axes")
    if "axes" not in table:
        raise ConfigError(source, "axes", "missing; expected a table of axes, each a path = [values]")
    if not isinstance(axes_table, Mapping):
        raise ConfigError(source, "axes", f"expected a table of axes, each a path = [values], found {axes_table!r}")
    if not axes_table:
        raise ConfigError(source, "axes", "empty; expected at least one axis, a path = [values]")
    axes = []
    for name, definition in _flatten(axes_table, _is_named_axis):
        key = _axis_key(name)
        if isinstance(definition, Mapping):
            paths, values = definition.get("paths", [name]), definition["values"]
            if not isinstance(paths, list) or not paths or not all(isinstance(p, str) for p in paths):
                raise ConfigError(source, f"{key}.paths", f"expected a non-empty array of paths, found {paths!r}")
        else:
            paths, values = [name], definition
        if not isinstance(values, list) or not values:
            raise ConfigError(source, key, f"expected a non-empty array of values, found {values!r}")
        unwritable = next((v for v in values if not _writable(v)), None)
        if unwritable is not None:
            raise ConfigError(
                source,
                key,
                f"expected values whose numbers are finite and at most {MAX_AXIS_MAGNITUDE:g} in "
                f"magnitude (every output, JSON and the summary figure, must hold them), found {unwritable!r}",
            )
        if len({json.dumps(_same_number(v), sort_keys=True) for v in values}) != len(values):
            raise ConfigError(source, key, f"a value appears twice in {values!r} (1 and 1.0 are one value)")
        targets = []
        for p in paths:
            try:
                targets.append(path_target(p))
            except ValueError as exc:
                raise ConfigError(source, key, str(exc)) from None
            if parse_path(p) == ["seed"]:
                raise ConfigError(
                    source,
                    key,
                    f"{p!r}: the scenario's seed is replaced by each trial's, so this axis would "
                    "change nothing; seeds belong to [trials] (seed, count)",
                )
        if any(a.name == name for a in axes):
            raise ConfigError(
                source, key, "this axis is written twice (a quoted path and the same path as dotted keys?)"
            )
        axes.append(Axis(name, tuple(paths), tuple(targets), tuple(values)))
    spec = SweepSpec(
        source,
        description,
        scenario,
        planners,
        design,
        include_base,
        trials["seed"],
        trials["count"],
        tuple(axes),
        json.loads(json.dumps(table)),
    )
    _check_size(spec)
    return dataclasses.replace(spec, resolved=tuple(check_points(spec, registry, progress=progress)))


def _planners(table: Mapping[str, Any], source: str, spec_path: Path) -> tuple[CompositionVariant, ...]:

    value = table.get("planners")
    if not isinstance(value, list) or not value:
        raise ConfigError(
            source,
            "planners",
            "missing; expected an array of preset names, composition files or tables {label, base, set}"
            if value is None
            else f"expected a non-empty array, found {value!r}",
        )
    planners = []
    for i, item in enumerate(value):
        key = f"planners[{i}]"
        if isinstance(item, str):
            planners.append(CompositionVariant(planner_label(item), _relative_to(spec_path, item)))
            continue
        if not isinstance(item, Mapping):
            raise ConfigError(
                source, key, f"expected a preset name, a file or a table {{label, base, set}}, found {item!r}"
            )
        check_keys(item, PLANNER_KEYS, source, key)
        base = item.get("base")
        if not isinstance(base, str):
            raise ConfigError(
                source,
                f"{key}.base",
                f"expected the preset name or file it extends, found {base!r}"
                if "base" in item
                else "missing; expected the preset name or file it extends",
            )
        label = item.get("label", planner_label(base))
        if not isinstance(label, str) or not LABEL_PATTERN.match(label):
            raise ConfigError(
                source, f"{key}.label", f"expected letters, digits, '_' or '-', starting with a letter; found {label!r}"
            )
        settings = item.get("set", {})
        if not isinstance(settings, Mapping):
            raise ConfigError(source, f"{key}.set", f"expected a table of path = value, found {settings!r}")
        flat = _flatten(settings, lambda value: False)
        for p, _ in flat:
            try:
                if path_target(p) != "composition":
                    raise ValueError(f"{p!r} is a scenario's key; a planner's settings go into its composition")
            except ValueError as exc:
                raise ConfigError(source, f"{key}.set", str(exc)) from None
        planners.append(CompositionVariant(label, _relative_to(spec_path, base), tuple(flat)))
    labels = [p.label for p in planners]
    for i, label in enumerate(labels):
        if not LABEL_PATTERN.match(label):
            base = json.dumps(value[i] if isinstance(value[i], str) else value[i].get("base"))
            raise ConfigError(
                source,
                f"planners[{i}]",
                f"its label {label!r} (from the file's name) is not letters, digits, '_' or '-' starting with a "
                f'letter; write {{ label = "...", base = {base} }}',
            )
    for label in labels:
        if labels.count(label) > 1:
            raise ConfigError(
                source,
                "planners",
                f"two planners are labelled {label!r}; give one a distinct label ({{label = ..., base = ...}})",
            )
    return tuple(planners)


# --- resolving points -----------------------------------------------------------------------


def _file_table(source: str, kind: str, registry: ComponentRegistry) -> tuple[Path, dict[str, Any]]:

    if kind == "scenario":
        path = resolve_scenario_source(source, registry)
        return path, read_toml(path)
    resolved = read_composition(source)  # an extension's chain applied: sweep axes edit the whole composition
    return resolved.path, resolved.table


@dataclass(frozen=True)
class ResolvedPoint:
    """A point's tables: the scenario's (with its file) and each planner's composition; and,
    once :func:`check_points` has built the point's scenario, its T* [s]
    (:func:`navkit.sim.scenario.obstacle_free_time_s`; None before)."""

    point: Point
    scenario_path: str
    scenario_table: Mapping[str, Any]
    compositions: tuple[tuple[CompositionVariant, str, Mapping[str, Any]], ...]
    axis_values: Mapping[str, Mapping[str, Any]]  # planner label -> axis name -> value in effect
    t_star_s: float | None = None
    #: The point's scenario and its compositions (one per planner, in order), as
    #: :func:`check_points` built them (shared between points with the same tables); None before.
    built: tuple[Any, tuple[Any, ...]] | None = field(default=None, compare=False, repr=False)


def resolve_points(spec: SweepSpec, registry: ComponentRegistry) -> list[ResolvedPoint]:
    """Every point's tables, the spec's settings and the point's axis values applied.
    Raises ConfigError naming the spec, the axis (or planner setting) and what is wrong."""
    try:
        scenario_path, scenario_base = _file_table(spec.scenario, "scenario", registry)
    except ConfigError as exc:  # the spec named it: its key leads the message
        raise ConfigError(spec.source, "scenario", str(exc)) from None
    bases = []
    for i, planner in enumerate(spec.planners):
        try:
            path, table = _file_table(planner.source, "composition", registry)
        except ConfigError as exc:
            raise ConfigError(spec.source, f"planners[{i}]", str(exc)) from None
        for p, value in planner.settings:
            try:
                table = set_path(table, p, value, registry, f"planner {planner.label!r} ({path})")
            except ValueError as exc:
                raise ConfigError(spec.source, f"planners[{spec.planners.index(planner)}].set", str(exc)) from None
        bases.append((planner, str(path), table))
    resolved = []
    for point in spec.points():
        scenario_table = scenario_base
        compositions = []
        values: dict[str, dict[str, Any]] = {p.label: {} for p in spec.planners}
        for axis in spec.axes:
            key = _axis_key(axis.name)
            for p, target in zip(axis.paths, axis.targets, strict=True):
                if target == "scenario":
                    try:
                        if axis.name in point.settings:
                            scenario_table = set_path(
                                scenario_table, p, point.settings[axis.name], registry, f"scenario {scenario_path}"
                            )
                        current = get_path(scenario_table, p, registry, f"scenario {scenario_path}")
                    except ValueError as exc:
                        raise ConfigError(spec.source, key, str(exc)) from None
                    for label in values:
                        values[label].setdefault(axis.name, current)
        for planner, path, table in bases:
            for axis in spec.axes:
                key = _axis_key(axis.name)
                for p, target in zip(axis.paths, axis.targets, strict=True):
                    if target != "composition":
                        continue
                    where = f"planner {planner.label!r} ({path})"
                    try:
                        if axis.name in point.settings:
                            table = set_path(table, p, point.settings[axis.name], registry, where)
                        current = get_path(table, p, registry, where)
                    except ValueError as exc:
                        raise ConfigError(spec.source, key, str(exc)) from None
                    values[planner.label].setdefault(axis.name, current)
            compositions.append((planner, path, table))
        resolved.append(ResolvedPoint(point, str(scenario_path), scenario_table, tuple(compositions), values))
    return resolved


def _describe_point(point: Point) -> str:
    if point.axis == "base":
        return "the base point"
    return ", ".join(f"{name} = {json.dumps(value)}" for name, value in point.settings.items())


def check_points(
    spec: SweepSpec, registry: ComponentRegistry, *, progress: Callable[[int, int], None] | None = None
) -> list[ResolvedPoint]:
    """Build every point's scenario, compositions and local planners, so that any value a
    component refuses is an error before an episode runs. Returns the resolved points, each
    with its scenario's T* (``t_star_s``: an axis may move the goal or change the robot's limits).
    progress: called with (points checked, points) after each point."""

    resolved = resolve_points(spec, registry)
    built_scenarios: dict[str, Any] = {}
    built_compositions: dict[str, Any] = {}
    built_planners: set[str] = set()
    checked = []
    for rp in resolved:
        point = rp.point
        key = _axis_key(point.axis) if point.axis not in ("base", "grid") else "axes"
        try:
            skey = table_digest(rp.scenario_table)
            if skey not in built_scenarios:
                built_scenarios[skey] = scenario_from_table(
                    rp.scenario_table, registry, source=rp.scenario_path, default_name=Path(rp.scenario_path).stem
                )
            scenario = built_scenarios[skey]
            compositions = []
            for planner, path, table in rp.compositions:
                ckey = table_digest([path, planner.label, table])
                if ckey not in built_compositions:
                    built_compositions[ckey] = composition_from_table(table, registry, source=path, name=planner.label)
                compositions.append(built_compositions[ckey])
                pkey = skey + table_digest(table)
                if pkey in built_planners:
                    continue
                LocalPlanner(
                    compositions[-1],
                    registry,
                    scenario.robot.limits,
                    scenario.control_period_s,
                    scenario.static_geometry,
                )
                built_planners.add(pkey)
        except NavkitError as exc:
            raise ConfigError(spec.source, key, f"at {_describe_point(point)}: {exc}") from None
        checked.append(
            dataclasses.replace(rp, t_star_s=obstacle_free_time_s(scenario), built=(scenario, tuple(compositions)))
        )
        if progress is not None:
            progress(len(checked), len(resolved))
    return checked


def table_digest(table: Any) -> str:
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()
