"""Parameter sweeps: many episodes over axes of parameter values, on every core of one
machine or on a Dask cluster, streamed to a run folder and resumed after any interruption.

A sweep spec (TOML, docs/sweeps.md) names a scenario, one or more base compositions, the
trials and the axes::

    description = "Fig. 5 of Hahn 2025: each weight from 0.1 to 0.9 around enhanced"
    scenario = "case_ii"                 # a scenario's name or file
    planners = ["enhanced"]              # preset names, files, or tables (below)
    design = "one_at_a_time"             # or "grid"
    [trials]
    seed = 500                           # trial i has seed seed + i - 1
    count = 40
    [axes]
    "cost_terms.heading.weight" = [0.1, 0.2, 0.3]
    "obstacles[0].count" = [6, 12, 24]
    [axes.clearance_weights]             # a named axis setting several paths to one value
    paths = ["cost_terms.clearance.weight", "cost_terms.future_clearance.weight"]
    values = [0.5, 1.0, 2.0]

An axis path starts at a composition's top-level key (``trajectories``, ``predictor``,
``planner``, ``constraints``, ``cost_terms``) or a scenario's (``robot``, ``obstacles``,
``sensors``, ``time_limit_s``, ...). An array of tables is entered by index
(``obstacles[0]``) or by an item's label, its name when it has none (``cost_terms.heading``,
``sensors.gaussian``).

The unit of work is one episode: (point, trial, planner). Every episode of one point and
trial regenerates the same obstacle motion from the trial's seed, wherever it runs; each
row carries the motion's digest (``motion_sha256``), so pairing can be checked. Trials use
the same seeds at every point (common random numbers), so the motion differs between
points only where a scenario axis changes it.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import re
import sys
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navkit.composition import _LABEL
from navkit.config import check_keys, looks_like_path, parameters_of, read_toml
from navkit.errors import ConfigError, NavkitError, did_you_mean
from navkit.experiments import POOL_RESTARTS
from navkit.progress import worker_ticks
from navkit.scenario import seed_range_problem

#: What a task's digest covers: the proof each line of episodes.jsonl carries of its episode
#: (its number, point, trial, seed and planner, with the digest of the run's whole identity,
#: which holds the spec and the digests of every file and plugin it reads: :func:`episode_proofs`).
TASK_PROOF = ("episode", "point", "trial", "seed", "planner")
#: Files a sweep writes into its folder besides run.json and episodes.jsonl (glob patterns).
SWEEP_OUTPUTS = ("sweep.json", "timing.json", "episodes.parquet", "episodes.csv", "summary.json", "summary.md", "summary.png")
EPISODE_LOG = "episodes.jsonl"
DESIGNS = ("one_at_a_time", "grid")
_SPEC_KEYS = ("description", "scenario", "planners", "design", "include_base", "trials", "axes")
_PLANNER_KEYS = ("label", "base", "set")
#: The columns of a row before the axis columns (docs/formats.md, "Sweep folders").
ROW_META = ("episode", "point", "axis", "value", "planner", "trial", "seed")
#: Seconds between two rewrites of episodes.parquet and episodes.csv while a sweep runs (at
#: least; longer once a rewrite takes more than a twentieth of it).
TABLE_EVERY_S = 5.0

# The top-level keys of the two kinds of tables an axis may reach into.
_COMPOSITION_TOP = ("trajectories", "predictor", "planner", "constraints", "cost_terms")
_SCENARIO_TOP = (
    "seed", "control_period_s", "time_limit_s", "goal_tolerance_m", "stop_on_collision",
    "arena", "robot", "static", "obstacles", "sensors",
)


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


def _check_size(spec: "SweepSpec") -> None:
    """Refuse, before a point is expanded, a design of more than :data:`MAX_POINTS` points
    or :data:`MAX_EPISODES` episodes, counted from the axes' lengths."""
    lengths = [len(axis.values) for axis in spec.axes]
    points = math.prod(lengths) if spec.design == "grid" else sum(lengths) + int(spec.include_base)
    episodes = points * spec.trials * len(spec.planners)
    shape = " x ".join(map(str, lengths)) if spec.design == "grid" else " + ".join(map(str, lengths))
    if points > MAX_POINTS:
        raise ConfigError(spec.source, "axes", f"expected at most {MAX_POINTS} points (each is built and checked before "
                          f"any episode), found {points} ({spec.design}: {shape}); split the sweep, or sample fewer values")
    if episodes > MAX_EPISODES:
        raise ConfigError(spec.source, "axes", f"expected at most {MAX_EPISODES} episodes, found {episodes} ({points} points "
                          f"x {spec.trials} trials x {len(spec.planners)} planners); split the sweep over seeds or axes")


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
    Raises ValueError on anything else."""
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
    ("composition", ("planner",)): ("planner", ("name",)),
    ("composition", ("constraints", "[]")): ("constraint", ("name", "label")),
    ("composition", ("cost_terms", "[]")): ("cost_term", ("name", "label", "weight", "span_floor")),
    ("scenario", ("obstacles", "[]", "motion")): ("motion_model", ("name",)),
    ("scenario", ("sensors", "[]")): ("sensor", ("name", "label")),
}


def _schema(target: str, shape: tuple[str, ...], node: Mapping[str, Any], registry: Any) -> tuple[list[str], list[type]]:
    """What a table at ``shape`` (keys from the top, ``"[]"`` for an array's item) may hold
    besides what it writes: (keys with no declared default, the classes whose parameters
    it takes, in the order their defaults apply)."""
    from navkit.composition import RolloutSettings
    from navkit.scenario import ObstacleGroup, Range, RobotSpec, StaticObject

    if shape == ():
        return list(_COMPOSITION_TOP if target == "composition" else _SCENARIO_TOP), []
    classes: list[type] = []
    if target == "composition" and shape == ("trajectories",):
        classes.append(RolloutSettings)  # the time axis, horizon_s and step_s
    if target == "scenario":
        dataclass = {("robot",): RobotSpec, ("arena",): Range, ("obstacles", "[]", "spawn"): Range,
                     ("obstacles", "[]"): ObstacleGroup, ("static", "[]"): StaticObject}.get(shape)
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


def _valid_keys(target: str, shape: tuple[str, ...], node: Mapping[str, Any], registry: Any) -> list[str]:
    """The keys a table at ``shape`` may hold: those written plus those its schema declares."""
    keys, classes = _schema(target, shape, node, registry)
    return sorted(set(node) | set(keys) | {k for cls in classes for k in parameters_of(cls)})


def _item_label(item: Any) -> str | None:
    return item.get("label", item.get("name")) if isinstance(item, Mapping) else None


def _walk(table: dict[str, Any], path: str, registry: Any, where: str, create: bool) -> tuple[Any, str | int, Callable[[], Any]]:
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
                    raise ValueError(f"{path!r}: index {step} out of range at {at} in {where} (it has {len(node)} items)")
                index = step
            else:
                labels = [_item_label(item) for item in node]
                if step not in labels:
                    raise ValueError(
                        f"{path!r}: no item labelled {step!r} in {at} of {where}{did_you_mean(step, [l for l in labels if l])}; "
                        f"items: {', '.join(str(l) for l in labels) or '(none)'}, or an index such as {at}[0]"
                    )
                if labels.count(step) > 1:
                    raise ValueError(f"{path!r}: {labels.count(step)} items of {at} in {where} are labelled {step!r}; use an index")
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
                return node, step, lambda: _declared_default(target, shape, node, step, registry)
            if step in valid:
                raise ValueError(f"{path!r}: {at}.{step} is not written in {where}; an axis can only go into tables the file has")
            raise ValueError(
                f"{path!r}: unknown key {step!r} at {at} in {where}{did_you_mean(step, valid)}; valid keys there: {', '.join(valid)}"
            )
        done.append(step)
        shape = shape + (step,)
        if last:
            return node, step, lambda n=node, k=step: n[k]
        node = node[step]
    raise AssertionError("unreachable")


def _declared_default(target: str, shape: tuple[str, ...], node: Mapping[str, Any], key: str, registry: Any) -> Any:
    """The default of a key the table leaves out, or None where none is declared (the
    scenario's top-level keys, a cost term's weight and span_floor)."""
    from navkit.config import _MISSING

    for cls in _schema(target, shape, node, registry)[1]:
        parameter = parameters_of(cls).get(key)
        if parameter is not None and parameter.default is not _MISSING:
            default = parameter.default
            return list(default) if isinstance(default, tuple) else default
    return None


def get_path(table: dict[str, Any], path: str, registry: Any, where: str) -> Any:
    """The value ``path`` has in ``table`` (a declared default where the table leaves it out)."""
    parent, key, value = _walk(table, path, registry, where, create=True)
    return value()


def set_path(table: dict[str, Any], path: str, value: Any, registry: Any, where: str) -> dict[str, Any]:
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
class BasePlanner:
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
    planners: tuple[BasePlanner, ...]
    design: str
    include_base: bool
    seed: int
    trials: int
    axes: tuple[Axis, ...]
    table: Mapping[str, Any] = field(repr=False, default_factory=dict)
    #: Every point's tables, resolved and built once by :func:`sweep_spec_from_table`.
    resolved: tuple["ResolvedPoint", ...] = field(repr=False, default=(), compare=False)

    def points(self) -> list[Point]:
        """The design's points, in order."""
        points: list[Point] = []
        if self.design == "grid":
            for values in itertools.product(*(axis.values for axis in self.axes)):
                points.append(Point(len(points), "grid", None, {a.name: v for a, v in zip(self.axes, values)}))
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


def load_sweep_spec(path: str | Path, registry: Any, *, progress: Callable[[int, int], None] | None = None) -> SweepSpec:
    """Read and validate a sweep spec. Every path is checked against the base tables, and
    every point is built (scenario, compositions, local planners) before anything runs, so
    a value a component refuses is an error here. Raises ConfigError naming the file and key.
    progress: called with (points checked, points) while the points are built."""
    spec_path = Path(path)
    table = read_toml(spec_path)
    return sweep_spec_from_table(table, registry, source=str(spec_path), progress=progress)


def sweep_spec_from_table(
    table: Mapping[str, Any], registry: Any, *, source: str = "<dict>", progress: Callable[[int, int], None] | None = None,
) -> SweepSpec:
    """Validate a sweep spec given as a (TOML-shaped) mapping; see :func:`load_sweep_spec`."""
    spec_path = Path(source)
    check_keys(table, _SPEC_KEYS, source, what="key")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(source, "description", f"expected a string, found {description!r}")
    scenario = table.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        raise ConfigError(source, "scenario", f"expected a scenario's name or file, found {scenario!r}" if "scenario" in table else "missing; expected a scenario's name or file")
    scenario = _relative_to(spec_path, scenario)

    planners = _planners(table, source, spec_path)
    design = table.get("design", "one_at_a_time")
    if design not in DESIGNS:
        raise ConfigError(source, "design", f"expected one of {', '.join(DESIGNS)}, found {design!r}{did_you_mean(str(design), DESIGNS)}")
    include_base = table.get("include_base", True)
    if not isinstance(include_base, bool):
        raise ConfigError(source, "include_base", f"expected true or false, found {include_base!r}")
    if "include_base" in table and design == "grid":
        raise ConfigError(source, "include_base", "only a one_at_a_time design has a base point; a grid's points are its axes' products")

    trials = table.get("trials")
    if not isinstance(trials, Mapping):
        raise ConfigError(source, "trials", "missing; expected a table: [trials] seed = S, count = N" if trials is None else f"expected a table (seed, count), found {trials!r}")
    check_keys(trials, ("seed", "count"), source, "trials")
    for key, least in (("seed", 0), ("count", 1)):
        value = trials.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < least:
            raise ConfigError(source, f"trials.{key}", f"expected a whole number >= {least}, found {value!r}" if key in trials else f"missing; expected a whole number >= {least}")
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
            raise ConfigError(source, key, f"expected values whose numbers are finite and at most {MAX_AXIS_MAGNITUDE:g} in "
                              f"magnitude (every output, JSON and the summary figure, must hold them), found {unwritable!r}")
        if len({json.dumps(_same_number(v), sort_keys=True) for v in values}) != len(values):
            raise ConfigError(source, key, f"a value appears twice in {values!r} (1 and 1.0 are one value)")
        targets = []
        for p in paths:
            try:
                targets.append(path_target(p))
            except ValueError as exc:
                raise ConfigError(source, key, str(exc)) from None
            if parse_path(p) == ["seed"]:
                raise ConfigError(source, key, f"{p!r}: the scenario's seed is replaced by each trial's, so this axis would "
                                  "change nothing; seeds belong to [trials] (seed, count)")
        if any(a.name == name for a in axes):
            raise ConfigError(source, key, "this axis is written twice (a quoted path and the same path as dotted keys?)")
        axes.append(Axis(name, tuple(paths), tuple(targets), tuple(values)))
    spec = SweepSpec(
        source, description, scenario, planners, design, include_base, trials["seed"], trials["count"], tuple(axes),
        json.loads(json.dumps(table)),
    )
    _check_size(spec)
    return dataclasses.replace(spec, resolved=tuple(check_points(spec, registry, progress=progress)))


def _planners(table: Mapping[str, Any], source: str, spec_path: Path) -> tuple[BasePlanner, ...]:
    from navkit.experiments import planner_label

    value = table.get("planners")
    if not isinstance(value, list) or not value:
        raise ConfigError(source, "planners", "missing; expected an array of preset names, composition files or tables {label, base, set}" if value is None else f"expected a non-empty array, found {value!r}")
    planners = []
    for i, item in enumerate(value):
        key = f"planners[{i}]"
        if isinstance(item, str):
            planners.append(BasePlanner(planner_label(item), _relative_to(spec_path, item)))
            continue
        if not isinstance(item, Mapping):
            raise ConfigError(source, key, f"expected a preset name, a file or a table {{label, base, set}}, found {item!r}")
        check_keys(item, _PLANNER_KEYS, source, key)
        base = item.get("base")
        if not isinstance(base, str):
            raise ConfigError(source, f"{key}.base", f"expected the preset name or file it extends, found {base!r}" if "base" in item else "missing; expected the preset name or file it extends")
        label = item.get("label", planner_label(base))
        if not isinstance(label, str) or not _LABEL.match(label):
            raise ConfigError(source, f"{key}.label", f"expected letters, digits, '_' or '-', starting with a letter; found {label!r}")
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
        planners.append(BasePlanner(label, _relative_to(spec_path, base), tuple(flat)))
    labels = [p.label for p in planners]
    for i, label in enumerate(labels):
        if not _LABEL.match(label):
            raise ConfigError(
                source, f"planners[{i}]",
                f"its label {label!r} (from the file's name) is not letters, digits, '_' or '-' starting with a letter; "
                f"write {{ label = \"...\", base = {json.dumps(value[i] if isinstance(value[i], str) else value[i].get('base'))} }}",
            )
    for label in labels:
        if labels.count(label) > 1:
            raise ConfigError(source, "planners", f"two planners are labelled {label!r}; give one a distinct label ({{label = ..., base = ...}})")
    return tuple(planners)


# --- resolving points -----------------------------------------------------------------------


def _file_table(source: str, kind: str, registry: Any) -> tuple[Path, dict[str, Any]]:
    from navkit.composition import read_composition
    from navkit.scenario import resolve_scenario_source

    if kind == "scenario":
        path = resolve_scenario_source(source, registry)
        return path, read_toml(path)
    resolved = read_composition(source)  # an extension's chain applied: sweep axes edit the whole composition
    return resolved.path, resolved.table


@dataclass(frozen=True)
class ResolvedPoint:
    """A point's tables: the scenario's (with its file) and each planner's composition; and,
    once :func:`check_points` has built the point's scenario, its T* [s]
    (:func:`navkit.scenario.obstacle_free_time_s`; None before)."""

    point: Point
    scenario_path: str
    scenario_table: Mapping[str, Any]
    compositions: tuple[tuple[BasePlanner, str, Mapping[str, Any]], ...]
    axis_values: Mapping[str, Mapping[str, Any]]  # planner label -> axis name -> value in effect
    t_star_s: float | None = None
    #: The point's scenario and its compositions (one per planner, in order), as
    #: :func:`check_points` built them (shared between points with the same tables); None before.
    built: tuple[Any, tuple[Any, ...]] | None = field(default=None, compare=False, repr=False)


def resolve_points(spec: SweepSpec, registry: Any) -> list[ResolvedPoint]:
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
        for i, (p, value) in enumerate(planner.settings):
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
            for p, target in zip(axis.paths, axis.targets):
                if target == "scenario":
                    try:
                        if axis.name in point.settings:
                            scenario_table = set_path(scenario_table, p, point.settings[axis.name], registry, f"scenario {scenario_path}")
                        current = get_path(scenario_table, p, registry, f"scenario {scenario_path}")
                    except ValueError as exc:
                        raise ConfigError(spec.source, key, str(exc)) from None
                    for label in values:
                        values[label].setdefault(axis.name, current)
        for planner, path, table in bases:
            for axis in spec.axes:
                key = _axis_key(axis.name)
                for p, target in zip(axis.paths, axis.targets):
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


def check_points(spec: SweepSpec, registry: Any, *, progress: Callable[[int, int], None] | None = None) -> list[ResolvedPoint]:
    """Build every point's scenario, compositions and local planners, so that any value a
    component refuses is an error before an episode runs. Returns the resolved points, each
    with its scenario's T* (``t_star_s``: an axis may move the goal or change the robot's limits).
    progress: called with (points checked, points) after each point."""
    from navkit.composition import composition_from_table
    from navkit.local_planner import LocalPlanner
    from navkit.scenario import obstacle_free_time_s, scenario_from_table

    resolved = resolve_points(spec, registry)
    built_scenarios: dict[str, Any] = {}
    built_compositions: dict[str, Any] = {}
    built_planners: set[str] = set()
    checked = []
    for rp in resolved:
        point = rp.point
        key = _axis_key(point.axis) if point.axis not in ("base", "grid") else "axes"
        try:
            skey = _digest(rp.scenario_table)
            if skey not in built_scenarios:
                built_scenarios[skey] = scenario_from_table(rp.scenario_table, registry, source=rp.scenario_path, default_name=Path(rp.scenario_path).stem)
            scenario = built_scenarios[skey]
            compositions = []
            for planner, path, table in rp.compositions:
                ckey = _digest([path, planner.label, table])
                if ckey not in built_compositions:
                    built_compositions[ckey] = composition_from_table(table, registry, source=path, name=planner.label)
                compositions.append(built_compositions[ckey])
                pkey = skey + _digest(table)
                if pkey in built_planners:
                    continue
                LocalPlanner(compositions[-1], registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry)
                built_planners.add(pkey)
        except NavkitError as exc:
            raise ConfigError(spec.source, key, f"at {_describe_point(point)}: {exc}") from None
        checked.append(dataclasses.replace(rp, t_star_s=obstacle_free_time_s(scenario), built=(scenario, tuple(compositions))))
        if progress is not None:
            progress(len(checked), len(resolved))
    return checked


def _digest(table: Any) -> str:
    return hashlib.sha256(json.dumps(table, sort_keys=True).encode()).hexdigest()


# --- episodes ---------------------------------------------------------------------------------


def episode_keys(points: int, trials: int, seed: int, planners: Sequence[str]) -> list[dict[str, Any]]:
    """What numbers a sweep's episodes: point by point (0 to ``points`` - 1), trial by trial
    (1 to ``trials``, trial t with seed :func:`navkit.simulation.trial_seed` (seed, t)),
    planner by planner (their labels, in the spec's order): one dict of :data:`TASK_PROOF`
    per episode, in episode order."""
    from navkit.simulation import trial_seed

    combos = itertools.product(range(points), range(1, trials + 1), planners)
    return [{"episode": e, "point": p, "trial": t, "seed": trial_seed(seed, t), "planner": label} for e, (p, t, label) in enumerate(combos)]


def episode_proofs(keys: Sequence[Mapping[str, Any]], run: str) -> dict[int, str]:
    """{episode: the task digest its line of episodes.jsonl carries}: its
    :data:`TASK_PROOF` (:func:`episode_keys`) and ``run``, the digest of the run's whole
    identity (:func:`navkit.runstore.run_digest`)."""
    from navkit.runstore import task_digest

    return {k["episode"]: task_digest({**{name: k[name] for name in TASK_PROOF}, "run": run}) for k in keys}


def episode_tasks(spec: SweepSpec, resolved: Sequence[ResolvedPoint], load_external: bool | None) -> list[dict[str, Any]]:
    """One task per episode, numbered point by point, trial by trial, planner by planner
    (:func:`episode_keys`). A task holds everything a worker needs (the tables, not their
    files), so it runs the same in a local process and on a cluster's worker."""
    tasks = []
    labels = [p.label for p in spec.planners]
    keyed: dict[int, tuple[str, dict[str, tuple[str, str, Mapping[str, Any]]]]] = {}
    for key in episode_keys(len(resolved), spec.trials, spec.seed, labels):
        rp = resolved[key["point"]]
        if key["point"] not in keyed:
            scenario_key = _digest(rp.scenario_table)
            keyed[key["point"]] = scenario_key, {
                planner.label: (scenario_key + _digest(table), path, table) for planner, path, table in rp.compositions
            }
        scenario_key, by_label = keyed[key["point"]]
        planner_key, path, table = by_label[key["planner"]]
        tasks.append({
            **key, "composition_source": path, "composition": table,
            "scenario_source": rp.scenario_path, "scenario": rp.scenario_table, "load_external": load_external,
            "scenario_key": scenario_key, "planner_key": planner_key,  # what a worker caches them under
        })
    return tasks


_CACHE_SIZE = 32
_WORKER: dict[str, Any] = {"registry": None, "load_external": "unset", "scenarios": OrderedDict(), "planners": OrderedDict(), "motion": OrderedDict()}


def _cached(cache: OrderedDict, key: str, make: Callable[[], Any]) -> Any:
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = cache[key] = make()
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)
    return value


def _adopt_registry(registry: Any, load_external: bool | None) -> None:
    """Run this process's episodes against ``registry`` (loaded with ``load_external``);
    what was cached for another registry is dropped."""
    if _WORKER["registry"] is not registry or _WORKER["load_external"] != load_external:
        _WORKER["registry"], _WORKER["load_external"] = registry, load_external
        for name in ("scenarios", "planners", "motion"):
            _WORKER[name].clear()


def _worker_registry(load_external: bool | None) -> Any:
    """This process's registry, loaded once (or inherited through fork)."""
    from navkit.plugin_manager import load_plugins

    if _WORKER["registry"] is None or _WORKER["load_external"] != load_external:
        _adopt_registry(load_plugins(load_external=load_external).registry, load_external)
    return _WORKER["registry"]


def motion_digest(motion: Any) -> str:
    """sha256 of a trial's obstacle motion (ids, radii, instants, positions): equal digests,
    the same motion to the bit."""
    import numpy as np

    h = hashlib.sha256()
    for array in (motion.ids, motion.radii, motion.times_s, motion.positions):
        a = np.ascontiguousarray(array)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def run_episode_task(
    task: Mapping[str, Any], registry: Any = None, *, budget: Any = None, progress: Callable[[str, int, int], None] | None = None,
) -> tuple[int, list[dict[str, Any]]]:
    """Run one episode (a task of :func:`episode_tasks`) in this process. Returns (episode,
    [result]) where result holds the metrics, the motion's digest and ``error`` (""; or, if
    any part of the episode raised, the message, with every metric null). Wall-clock
    timings go under ``_timing``. registry: the one to use (default: this process's own,
    loaded once with the task's ``load_external``). budget: the episode's wall-clock
    budgets (:class:`navkit.budget.Budget`): one exceeded is no error row but raises
    :class:`navkit.budget.BudgetExceeded` naming the episode, which stops the sweep (how
    long an episode takes is the machine's, not the episode's). progress: called after
    every tick with (which episode, ticks run, the time limit's ticks)."""
    from navkit.budget import BudgetExceeded
    from navkit.composition import composition_from_table
    from navkit.local_planner import LocalPlanner
    from navkit.scenario import scenario_from_table
    from navkit.simulation import generate_obstacle_motion, run_episode

    result: dict[str, Any] = {"motion_sha256": "", "error": ""}
    try:
        if registry is not None:
            _adopt_registry(registry, task["load_external"])
        else:
            registry = _worker_registry(task["load_external"])
        source, skey = task["scenario_source"], task["scenario_key"]
        scenario = _cached(_WORKER["scenarios"], skey, lambda: scenario_from_table(task["scenario"], registry, source=source, default_name=Path(source).stem))

        def make_planner() -> Any:
            composition = composition_from_table(task["composition"], registry, source=task["composition_source"], name=task["planner"])
            return LocalPlanner(composition, registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry)

        planner = _cached(_WORKER["planners"], task["planner_key"], make_planner)

        def make_motion() -> tuple[Any, str]:
            motion = generate_obstacle_motion(scenario, registry, task["seed"])
            return motion, motion_digest(motion)

        motion, result["motion_sha256"] = _cached(_WORKER["motion"], f"{skey}:{task['seed']}", make_motion)
        what = f"episode {task['episode']} (point {task['point']}, trial {task['trial']}, seed {task['seed']}, {task['planner']})"
        poster = worker_ticks() if progress is None else None  # a pool's worker: its slot on the pool's tick board
        shown = progress or poster
        ticks = None if shown is None else (lambda done, total: shown(what, done, total))
        try:
            episode = run_episode(scenario, planner, registry, seed=task["seed"], motion=motion, planner_name=task["planner"],
                                  record=False, progress=ticks, budget=budget)
        except BudgetExceeded as exc:
            _WORKER["planners"].clear()  # a planner stopped mid-episode is not reused
            raise BudgetExceeded(f"episode {task['episode']} (point {task['point']}, trial {task['trial']}): {exc}") from None
        finally:
            if poster is not None:
                poster.clear()
        result.update(episode.metrics)
        result["_timing"] = episode.timing
    except BudgetExceeded:
        raise
    except Exception as exc:  # an episode that fails is a row saying why; the sweep goes on
        result["error"] = str(exc) if isinstance(exc, NavkitError) else f"{type(exc).__name__}: {exc}"
        _WORKER["planners"].clear()  # a planner that raised mid-episode is not reused
    return task["episode"], [result]


def _prepare_for_fork(registry: Any, load_external: bool | None) -> None:
    """Before a local pool is forked: load the plugins (or take the caller's registry) and
    the kernel in this process, so that each forked worker inherits them rather than
    spending a second and a half loading them again. Workers started another way (spawn,
    forkserver) load their own."""
    from navkit import kernels

    if registry is None:
        _worker_registry(load_external)
    else:
        _adopt_registry(registry, load_external)
    kernels.warm_up()


def _sweep_worker_init(load_external: bool | None) -> None:
    from navkit.experiments import worker_process_setup

    worker_process_setup()
    _worker_registry(load_external)


# --- rows and tables --------------------------------------------------------------------------


def episode_row(task: Mapping[str, Any], point: Point, axis_values: Mapping[str, Any], result: Mapping[str, Any]) -> dict[str, Any]:
    """The row of one episode (docs/formats.md, "Sweep folders"): what it was, every axis's
    value in effect, the metrics (null where it failed) and ``error``."""
    from navkit.experiments import EPISODE_FIELDS

    row: dict[str, Any] = {
        "episode": task["episode"], "point": point.index, "axis": point.axis,
        "value": None if point.value is None else json.dumps(point.value), "planner": task["planner"],
        "trial": task["trial"], "seed": task["seed"],
    }
    row.update({f"axis:{name}": value for name, value in axis_values.items()})
    row["motion_sha256"] = result.get("motion_sha256", "")
    if result.get("error"):
        row.update({k: None for k in EPISODE_FIELDS})
        row["outcome"] = "error"
        row["contacts"] = []
    else:
        row.update({k: result[k] for k in EPISODE_FIELDS})
        row["contacts"] = result["contacts"]
    row["error"] = result.get("error", "")
    if "_timing" in result:
        row["_timing"] = result["_timing"]
    return row


def table_columns(axis_names: Sequence[str]) -> list[str]:
    """The columns of episodes.parquet and episodes.csv, in order."""
    from navkit.experiments import EPISODE_FIELDS, contact_csv_columns

    return [*ROW_META, *axis_names, "motion_sha256", *EPISODE_FIELDS, "contacts", *contact_csv_columns(), "error"]


def flat_row(row: Mapping[str, Any], axis_names: Sequence[str]) -> dict[str, Any]:
    """A row as a table holds it: axis columns under their names, the contact count and
    the first contact's fields in place of the contact list."""
    from navkit.experiments import EPISODE_FIELDS, first_contact_columns

    flat = {k: row[k] for k in ROW_META}
    flat.update({name: row.get(f"axis:{name}") for name in axis_names})
    flat["motion_sha256"] = row["motion_sha256"]
    flat.update({k: row[k] for k in EPISODE_FIELDS})
    contacts = row["contacts"] or []
    flat["contacts"] = len(contacts)
    flat.update(first_contact_columns(contacts))  # as trials.csv has them
    flat["error"] = row["error"]
    return flat


def parquet_available() -> bool:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def write_tables(out: Path, rows: Sequence[Mapping[str, Any]], axis_names: Sequence[str]) -> list[Path]:
    """episodes.csv and (with pyarrow, ``navkit[parquet]``) episodes.parquet, rows in episode
    order, each written atomically. Returns the paths written."""
    from navkit.runstore import atomic_write

    ordered = sorted(rows, key=lambda r: r["episode"])
    flat = [flat_row(r, axis_names) for r in ordered]
    columns = table_columns(axis_names)

    def write_csv(path: Path) -> None:
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            for r in flat:
                writer.writerow(["" if r[c] is None else r[c] for c in columns])

    written = [atomic_write(out / "episodes.csv", write_csv)]
    if parquet_available():
        written.append(atomic_write(out / "episodes.parquet", lambda p: _write_parquet(p, flat, columns)))
    else:  # a Parquet file of an earlier run with pyarrow would be out of date
        (out / "episodes.parquet").unlink(missing_ok=True)
    return written


def _write_parquet(path: Path, flat: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = []
    for c in columns:
        values = [r[c] for r in flat]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # an axis mixing kinds of values: as JSON text
            arrays.append(pa.array([None if v is None else json.dumps(v) for v in values], type=pa.string()))
    pq.write_table(pa.Table.from_arrays(arrays, names=list(columns)), path)


def read_parquet_rows(path: Path) -> list[dict[str, Any]]:
    """episodes.parquet as a list of dicts (needs ``navkit[parquet]``)."""
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise SweepError(f"{path}: reading Parquet needs pyarrow: pip install 'navkit[parquet]'") from None
    return pq.read_table(path).to_pylist()


# --- running ----------------------------------------------------------------------------------


def sweep_identity(spec: SweepSpec, resolved: Sequence[ResolvedPoint], external_plugins: bool) -> dict[str, Any]:
    """What makes two sweeps the same run: the spec as parsed (all but its description), and
    the content of the scenario and composition files it names. The executor is not part of it: a sweep begun
    on one machine may be resumed on a cluster."""
    import navkit
    from navkit.composition import composition_digest
    from navkit.runstore import file_digest

    first = resolved[0]
    return {
        "command": "sweep", "navkit": navkit.__version__,
        # Part by part, so that a refusal names what changed; as parsed, so that a default
        # written out is the same sweep; the axes in order, which numbers the episodes.
        # The description changes no episode and is left out.
        "spec.scenario": spec.table.get("scenario"),
        "spec.planners": [{"label": p.label, "base": p.source, "set": [list(kv) for kv in p.settings]} for p in spec.planners],
        "spec.design": spec.design, "spec.include_base": spec.include_base if spec.design == "one_at_a_time" else None,
        "spec.trials": {"seed": spec.seed, "count": spec.trials},
        "spec.axes": [{"name": a.name, "paths": list(a.paths), "values": list(a.values)} for a in spec.axes],
        "scenario_sha256": file_digest(first.scenario_path),
        "planners_sha256": {planner.label: composition_digest(path) for planner, path, _ in first.compositions},
        "external_plugins": external_plugins,
    }


def sweep_inputs(resolved: Sequence[ResolvedPoint], registry: Any) -> dict[str, Any]:
    """The identity keys of what the sweep reads besides its named files: the recordings of
    every point's scenario and the code of every plugin any point uses
    (:func:`navkit.provenance.run_inputs`), from the scenarios and compositions
    :func:`check_points` built (each distinct one once)."""
    from navkit.provenance import run_inputs

    scenarios = {id(rp.built[0]): rp.built[0] for rp in resolved}
    compositions = {id(c): c for rp in resolved for c in rp.built[1]}
    return run_inputs(scenarios.values(), compositions.values(), registry)


def sweep_document(spec: SweepSpec, resolved: Sequence[ResolvedPoint]) -> dict[str, Any]:
    """sweep.json: what the folder's rows mean, for reports made from the folder alone."""
    return {
        "source": spec.source, "description": spec.description, "scenario": spec.scenario,
        "planners": [{"label": p.label, "source": p.source, "set": dict(p.settings)} for p in spec.planners],
        "design": spec.design, "include_base": spec.include_base if spec.design == "one_at_a_time" else None,
        "seed": spec.seed, "trials": spec.trials,
        "axes": [{"name": a.name, "paths": list(a.paths), "values": list(a.values)} for a in spec.axes],
        "base_values": resolved[0].axis_values if spec.design == "one_at_a_time" and spec.include_base else None,
        "points": len(resolved), "episodes": len(resolved) * spec.trials * len(spec.planners),
        # Each point's own (a scenario axis may change it), for aggregate(); null for a point not built.
        "t_star_s": [None if rp.t_star_s is None else round(rp.t_star_s, 9) for rp in resolved],
    }


def _execute(
    tasks: Sequence[Mapping[str, Any]], finished: Callable[[int, list], None], *, jobs: int, scheduler: str | None,
    load_external: bool | None, identity_key: str, say: Callable[[str], None], registry: Any = None, restarts: int = POOL_RESTARTS,
    budget: Any = None, episode_progress: Callable[[str, int, int], None] | None = None,
) -> None:
    """Run every task on the chosen executor, handing each result to ``finished``. budget:
    each episode's (:func:`run_episode_task`); episode_progress: the ticks of the episode
    running in this process, or of the one running longest in a local pool's workers (not
    on Dask, whose ticks do not reach this process)."""
    import functools

    run = run_episode_task if budget is None else functools.partial(run_episode_task, budget=budget)
    if scheduler is not None:
        _run_on_dask(tasks, finished, scheduler=scheduler, jobs=jobs, identity_key=identity_key, run=run)
        return
    if jobs == 1 or len(tasks) <= 1:
        for task in tasks:
            finished(*run_episode_task(task, registry, budget=budget, progress=episode_progress))
        return
    from navkit.experiments import run_in_workers

    _prepare_for_fork(registry, load_external)
    run_in_workers(tasks, jobs, (load_external,), finished, key=lambda task: task["episode"], say=say, unit="episodes",
                   initializer=_sweep_worker_init, run=run, restarts=restarts, on_ticks=episode_progress)


def _require_dask() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise SweepError("--scheduler needs Dask: pip install 'navkit[dask]'") from None


def check_scheduler_address(scheduler: str) -> None:
    """Refuse, before any work, a ``--scheduler`` that is neither ``"local"`` nor an
    address Dask can connect to (``tcp://host:port``, ``host:port``, ``tls://host:port``);
    raises :class:`SweepError` with Dask's reason."""
    if scheduler == "local":
        return
    from distributed.comm.addressing import get_address_host_port

    try:
        get_address_host_port(scheduler)
    except ValueError as exc:
        raise SweepError(
            f"--scheduler {scheduler}: not a Dask scheduler address ({exc}); expected 'local' or host:port, "
            "for example tcp://127.0.0.1:8786"
        ) from None


def _run_on_dask(
    tasks: Sequence[Mapping[str, Any]], finished: Callable[[int, list], None], *, scheduler: str, jobs: int, identity_key: str,
    run: Callable[..., tuple[int, list]] = run_episode_task,
) -> None:
    """Run the tasks on Dask: a LocalCluster of ``jobs`` single-threaded worker processes
    on loopback for ``"local"``, else the scheduler at ``scheduler``. A lost worker's
    episodes are run again elsewhere by Dask's scheduler."""
    _require_dask()
    from distributed import Client, LocalCluster, as_completed

    from navkit.budget import BudgetExceeded
    import logging

    import warnings

    import dask

    cluster = None
    try:
        if scheduler == "local":
            # A Dask worker runs its tasks in a thread, and glibc gives each thread its own
            # malloc arena, which made episodes about 20 % slower than in a main thread; one
            # arena removes most of that. Dask's own MALLOC_TRIM_THRESHOLD_ (64 KiB: memory
            # handed back to the system at once) cost another 7 % on episodes, which
            # allocate and free many small arrays every tick (docs/sensitivity.md,
            # "Scaling"). Set for the workers this cluster starts and those its nannies restart.
            dask.config.set({
                "distributed.nanny.pre-spawn-environ.MALLOC_ARENA_MAX": 1,
                "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
            })
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "Port 8787 is already in use": another cluster's
                cluster = LocalCluster(
                    n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="20s")
            except OSError as exc:
                raise SweepError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there: {exc}") from None
    except BaseException:
        if cluster is not None:
            cluster.close()
        raise
    futures: list[Any] = []
    try:
        keys = [f"navkit-episode-{identity_key}-{t['episode']}" for t in tasks]
        futures = client.map(run, list(tasks), key=keys, pure=False)
        for future in as_completed(futures):
            try:
                result = future.result()
            except BudgetExceeded:  # the episode's, not the cluster's: it stops the sweep as it would locally
                raise
            except Exception as exc:  # the task catches an episode's errors: this is the cluster's
                episode = keys.index(future.key) if future.key in keys else "?"
                raise SweepError(
                    f"the Dask cluster could not run episode {episode}: {type(exc).__name__}: {exc} (do its workers have "
                    "navkit and the same plugins installed?); the episodes that finished are saved: run the same "
                    "command again to resume"
                ) from None
            finished(*result)
    finally:
        try:
            client.cancel(futures)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: episodes in all, already saved before it started, run now,
    failed (error rows), the wall time [s] and the files written."""

    episodes: int
    resumed: int
    ran: int
    errors: int
    wall_time_s: float
    written: list[Path]


def run_sweep(
    spec: SweepSpec, out: Path, registry: Any, *, jobs: int = 1, scheduler: str | None = None, load_external: bool | None = None,
    overwrite: bool = False, progress: Callable[[int, int], None] | None = None, say: Callable[[str], None] | None = None,
    announce: str | None = None, budget: Any = None, episode_progress: Callable[[str, int, int], None] | None = None,
) -> SweepRun:
    """Run the sweep into the run folder ``out`` (resuming what it holds of the same sweep),
    then write the tables and the report. See the module docstring. progress: called with
    (saved, total) as episodes finish. say: where notes go (default: stderr); announce: a
    note said once the folder has been accepted. budget: each episode's wall-clock budgets
    (:class:`navkit.budget.Budget`; not part of the run's identity, since it changes no
    result): one exceeded stops the sweep with :class:`navkit.budget.BudgetExceeded`, the
    episodes finished so far saved. episode_progress: called after every tick of the
    episode running in this process with (which episode, ticks run, the time limit's
    ticks), locally: in this process or a pool's workers, not on Dask
    (:meth:`navkit.progress.Progress.episode`)."""
    from navkit.runstore import RunStore, run_digest, took_over_text

    say = say or (lambda text: print(text, file=sys.stderr))
    if scheduler is not None:
        _require_dask()  # before the run folder is made
        check_scheduler_address(scheduler)
    resolved = list(spec.resolved) or check_points(spec, registry)  # built when the spec was loaded
    identity = {**sweep_identity(spec, resolved, load_external is not False), **sweep_inputs(resolved, registry)}
    tasks = episode_tasks(spec, resolved, load_external)
    proofs = episode_proofs(tasks, run_digest(identity))
    store = RunStore(out, identity, SWEEP_OUTPUTS, overwrite=overwrite, log=EPISODE_LOG, unit="episode", tasks=proofs.get)
    with store:  # the folder's lock, for as long as the sweep runs
        if store.took_over is not None:
            say(took_over_text(out, store.took_over))
        if store.rebuilt is not None:
            say(store.rebuilt)
        return _sweep_into(spec, out, registry, store, resolved, identity, tasks, jobs=jobs, scheduler=scheduler,
                           load_external=load_external, progress=progress, say=say, announce=announce, budget=budget,
                           episode_progress=episode_progress)


def _sweep_into(
    spec: SweepSpec, out: Path, registry: Any, store: Any, resolved: list, identity: dict, tasks: list, *, jobs: int,
    scheduler: str | None,
    load_external: bool | None, progress: Callable[[int, int], None] | None, say: Callable[[str], None], announce: str | None,
    budget: Any = None, episode_progress: Callable[[str, int, int], None] | None = None,
) -> SweepRun:
    """:func:`run_sweep` once its folder is locked and accepted (``store``)."""
    from navkit.runstore import atomic_write_text

    if announce is not None:
        say(announce)
    atomic_write_text(out / "sweep.json", json.dumps(sweep_document(spec, resolved), indent=2) + "\n")
    points = {rp.point.index: rp for rp in resolved}
    axis_names = [a.name for a in spec.axes]
    saved = {k for k in store.finished if 0 <= k < len(tasks)}
    todo = [t for t in tasks if t["episode"] not in saved]
    if saved:
        say(f"resuming in {out}: {len(saved)} of {len(tasks)} episodes already saved")
    started = time.perf_counter()
    next_tables = [time.monotonic() + TABLE_EVERY_S]

    def finished(key: int, results: list) -> None:
        task = tasks[key]
        rp = points[task["point"]]
        row = episode_row(task, rp.point, rp.axis_values[task["planner"]], results[0])
        store.record(key, [row])
        if progress:
            progress(len(store.finished), len(tasks))
        if time.monotonic() >= next_tables[0]:
            began = time.monotonic()
            write_tables(out, [r[0] for r in store.finished.values()], axis_names)
            # Every TABLE_EVERY_S, or less often once the tables take long to write (at
            # most 5 % of the time on them however large the sweep grows).
            took = time.monotonic() - began
            next_tables[0] = time.monotonic() + max(TABLE_EVERY_S, 20 * took)

    if progress:
        progress(len(saved), len(tasks))
    if todo:
        _execute(
            todo, finished, jobs=jobs, scheduler=scheduler, load_external=load_external, identity_key=_digest(identity)[:12], say=say,
            registry=registry, budget=budget, episode_progress=episode_progress,
        )
    wall = time.perf_counter() - started
    rows = [store.finished[k][0] for k in range(len(tasks))]
    written = write_tables(out, rows, axis_names)
    if todo or not (out / "timing.json").is_file():  # a rerun with nothing left keeps the timing of the run that worked
        timing = {
            "wall_time_s": wall, "episodes_run": len(todo), "episodes_per_s": len(todo) / wall if wall > 0 and todo else None,
            # The local workers; an existing cluster's are its own.
            "jobs": jobs if scheduler in (None, "local") else None, "scheduler": scheduler,
        }
        written.append(atomic_write_text(out / "timing.json", json.dumps(timing, indent=2) + "\n"))
    written.extend(write_report(out, state="complete"))  # what run.json says next, once every output is there
    store.complete()
    return SweepRun(len(tasks), len(saved), len(todo), sum(bool(r["error"]) for r in rows), wall, written)


# --- reports ----------------------------------------------------------------------------------


def read_sweep_folder(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]], str]:
    """(sweep.json, the rows saved in episodes.jsonl in episode order, the run's state).
    Every line of the log must prove itself one of this run's episodes, as on a resume
    (:func:`navkit.runstore.check_log_lines`, the digests recomputed from sweep.json and
    run.json's identity: :func:`episode_proofs`): a foreign, repeated or out-of-range line
    is refused by name, and so is a folder whose run.json is damaged or was written by an
    earlier navkit (no proof to check against)."""
    from navkit.runstore import EARLIER_NAVKIT, INPUT_KEYS, check_log_lines, read_log, read_manifest, run_digest

    folder = Path(folder)
    document_path = folder / "sweep.json"
    if not document_path.is_file():
        raise SweepError(f"--report {folder}: no sweep.json there; expected the --out folder of a navkit sweep")
    try:
        document = json.loads(document_path.read_text())
    except (OSError, ValueError) as exc:
        raise SweepError(f"--report {folder}: cannot read the run's files: {exc}") from None
    manifest, damage = read_manifest(folder)
    if manifest is None:
        raise SweepError(
            f"--report {folder}: run.json is {'missing' if damage is None else f'damaged ({damage})'}, so the saved episodes "
            "cannot be proved this sweep's; run the sweep's command again (it writes run.json anew when every saved "
            "episode proves itself its own), or --overwrite"
        )
    identity = manifest["identity"]
    if not all(k in identity for k in INPUT_KEYS):
        raise SweepError(f"--report {folder}: {EARLIER_NAVKIT}; run the sweep's command again with --overwrite")
    try:
        labels = [p["label"] for p in document["planners"]]
        keys = episode_keys(int(document["points"]), int(document["trials"]), int(document["seed"]), labels)
    except (KeyError, TypeError, ValueError) as exc:
        raise SweepError(f"--report {folder}: sweep.json is not a sweep's document ({type(exc).__name__}: {exc})") from None
    saved, lines = read_log(folder / EPISODE_LOG, "episode")
    check_log_lines(folder, EPISODE_LOG, "episode", lines, episode_proofs(keys, run_digest(identity)).get, option="--report",
                    remedy="run the sweep's command again with --overwrite to start clean")
    return document, [saved[k][0] for k in sorted(saved) if saved[k]], manifest["state"]


def aggregate(document: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per planner and point: episodes, errors, the outcome rates with the collision rate's
    exact and Wilson 95% intervals, the trials with a contact at fault and at rest with their
    rates' Wilson intervals, the mean arrival time over successes with its 95% interval, and
    the point's T* with the mean arrival time over T* (:func:`navkit.experiments.summarise`;
    T* from sweep.json's ``t_star_s``, null in a folder written without it; a contact saved
    without its ``fault`` is classed from its recorded speeds by the same rule). Error rows are
    counted, not scored."""
    from navkit.experiments import summarise

    groups: dict[tuple[str, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["planner"], row["point"]), []).append(row)
    axis_names = [a["name"] for a in document["axes"]]
    t_star_by_point = document.get("t_star_s") or []
    summary = []
    for (planner, point), members in sorted(groups.items(), key=lambda kv: ([p["label"] for p in document["planners"]].index(kv[0][0]), kv[0][1])):
        scored = [r for r in members if not r["error"]]
        first = members[0]
        entry: dict[str, Any] = {
            "planner": planner, "point": point, "axis": first["axis"],
            "value": None if first["value"] is None else json.loads(first["value"]),
            "axis_values": {name: first.get(f"axis:{name}") for name in axis_names},
            "episodes": len(members), "errors": len(members) - len(scored),
        }
        if scored:
            s = summarise(scored, t_star_s=t_star_by_point[point] if point < len(t_star_by_point) else None)
            entry.update({k: s[k] for k in (
                "success_rate", "collision_rate", "ci95_collision_rate", "ci95_collision_rate_wilson", "at_fault_rate",
                "ci95_at_fault_rate_wilson", "at_rest_rate", "ci95_at_rest_rate_wilson", "timeout_rate", "collisions",
                "collisions_at_fault", "collisions_at_rest", "successes", "mean_arrival_time_s", "ci95_arrival_time_s",
                "t_star_s", "mean_arrival_over_t_star", "ci95_arrival_over_t_star", "mean_min_clearance_m",
            )})
        base = groups.get((planner, 0)) if document["design"] == "one_at_a_time" and document.get("include_base") else None
        if base is not None and point != 0:
            entry["paired_with_base"] = _paired_with_base(base, members)
        summary.append(entry)
    return summary


def _paired_with_base(base: Sequence[Mapping[str, Any]], members: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The point against the base on the same trials (the same obstacle motion wherever
    only the composition changes): :func:`navkit.experiments.pair` of (base, point) over
    the trials neither ended in an error. ``arrival_time_ratio`` is point / base."""
    from navkit.experiments import pair

    by_trial = {r["trial"]: r for r in base if not r["error"]}
    both = [(by_trial[r["trial"]], r) for r in members if not r["error"] and r["trial"] in by_trial]
    p = pair([b for b, _ in both], [m for _, m in both])
    return {
        "trials": len(both), "both_succeeded": p["both_succeeded"], "arrival_time_ratio": p["arrival_time_ratio"],
        "ci95_arrival_time_ratio": p["ci95_arrival_time_ratio"], "only_point_collided": p["only_second_collided"],
        "only_base_collided": p["only_first_collided"],
    }


def _cell_value(value: Any) -> str:
    return "-" if value is None else (f"{value:g}" if isinstance(value, float) else json.dumps(value) if not isinstance(value, str) else value)


def summary_markdown(document: Mapping[str, Any], summary: Sequence[Mapping[str, Any]], state: str, saved: int) -> str:
    """The summary as a Markdown table: one row per planner and point."""
    lines = [
        f"Sweep {document['source']}: scenario {document['scenario']}, {document['design']}, trials {document['trials']} "
        f"(seeds {document['seed']}-{document['seed'] + document['trials'] - 1}); {saved} of {document['episodes']} episodes"
        + ("" if state == "complete" else f" (run {state})"),
        "",
        "| planner | axis | value | episodes | errors | collisions | at fault | at rest | collision rate (95% CI) | successes "
        "| mean arrival [s] (95% CI) | arrival / T* (95% CI) | against the base: time ratio (95% CI); collided only here / only there |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in summary:
        if e["axis"] == "grid":
            axis, value = "grid", ", ".join(f"{k} = {_cell_value(v)}" for k, v in e["axis_values"].items())
        else:
            axis, value = e["axis"], _cell_value(e["value"])
        if "collision_rate" not in e:
            lines.append(f"| {e['planner']} | {axis} | {value} | {e['episodes']} | {e['errors']} |" + " - |" * 8)
            continue
        ci = e["ci95_collision_rate"]
        arrival = "-" if e["mean_arrival_time_s"] is None else f"{e['mean_arrival_time_s']:.2f}"
        if e["ci95_arrival_time_s"]:
            arrival += f" ({e['ci95_arrival_time_s'][0]:.2f}-{e['ci95_arrival_time_s'][1]:.2f})"
        over_t_star = "-" if e["mean_arrival_over_t_star"] is None else f"{e['mean_arrival_over_t_star']:.3f}"
        if e["ci95_arrival_over_t_star"]:
            over_t_star += f" ({e['ci95_arrival_over_t_star'][0]:.3f}-{e['ci95_arrival_over_t_star'][1]:.3f})"
        scored = e["episodes"] - e["errors"]
        paired = "-"
        if "paired_with_base" in e:
            p = e["paired_with_base"]
            ratio = "-" if p["arrival_time_ratio"] is None else f"{p['arrival_time_ratio']:.3f}"
            if p["ci95_arrival_time_ratio"]:
                ratio += f" ({p['ci95_arrival_time_ratio'][0]:.3f}-{p['ci95_arrival_time_ratio'][1]:.3f})"
            paired = f"{ratio}; {p['only_point_collided']} / {p['only_base_collided']}"
        lines.append(
            f"| {e['planner']} | {axis} | {value} | {e['episodes']} | {e['errors']} | {e['collisions']}/{scored} | "
            f"{e['collisions_at_fault']}/{scored} | {e['collisions_at_rest']}/{scored} | "
            f"{100 * e['collision_rate']:.1f} % ({100 * ci[0]:.1f}-{100 * ci[1]:.1f}) | {e['successes']}/{scored} | {arrival} | "
            f"{over_t_star} | {paired} |"
        )
    return "\n".join(lines) + "\n"


def write_report(folder: Path, state: str | None = None) -> list[Path]:
    """summary.json, summary.md and, for a one-at-a-time design, summary.png (the layout of
    the paper's Fig. 5) into the run folder. state: the run's state to report (default:
    what run.json says). Returns the paths written."""
    from navkit.runstore import atomic_write, atomic_write_text

    folder = Path(folder)
    document, rows, stored_state = read_sweep_folder(folder)
    state = stored_state if state is None else state
    summary = aggregate(document, rows)
    written = [
        atomic_write_text(folder / "summary.json", json.dumps({"state": state, "episodes_saved": len(rows), "groups": summary}, indent=2) + "\n"),
        atomic_write_text(folder / "summary.md", summary_markdown(document, summary, state, len(rows))),
    ]
    if document["design"] == "one_at_a_time" and summary:
        from navkit.figures import save_sensitivity

        written.append(atomic_write(folder / "summary.png", lambda p: save_sensitivity(p, document, summary)))
    return written
