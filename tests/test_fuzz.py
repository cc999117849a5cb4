"""Fuzzing: whole generated scenarios and compositions, each run as a short episode.

Hypothesis draws a scenario (arena, start and goal, robot limits with ``v_min`` possibly
negative or positive, static boxes, walls and triangles, 0-15 obstacles in groups with
every built-in motion model and its parameters, explicit starts or random ones in a spawn
region, a chain of the built-in sensors, the control period, a time limit of a few
seconds) and a composition (any built-in trajectory generator with few samples, any
built-in predictor, constraints, cost terms with weights and span floors, planner ``dwa``
or ``mppi``), all within the parameter ranges of docs/scenarios.md and
docs/configuration.md. Both are written as TOML files and loaded as a user's would be
(``load_scenario``, ``local_planner_for``). Then:

- loading may refuse the pair with a ``NavkitError`` (a ``ConfigError``: an explicit
  start overlapping the robot, a start inside a box, too many random starts for the
  spawn region, too many candidates); that is handled, not a failure. Anything else
  raised, any warning other than a ``NavkitWarning`` (numpy's RuntimeWarnings are turned
  into errors), or an episode that runs longer than ``NAVKIT_FUZZ_TIMEOUT_S`` seconds
  (default 120) is a failure;
- the episode must run without any exception; every command is finite, within the
  robot's limits, and (for a generator bounded by the acceleration limits) within one
  control period's acceleration of the previous command; no recorded metric is NaN;
- the same seed run again with the same planner gives the same metrics (ignoring any
  field ending in ``_ms``) and the same commands, to the bit.

CI runs ``NAVKIT_FUZZ_EXAMPLES`` examples, 200 by default (about 11 s on two cores,
when nothing fails). A longer campaign::

    NAVKIT_FUZZ_EXAMPLES=400 .venv/bin/python -m pytest -q tests/test_fuzz.py --hypothesis-show-statistics

A campaign shrinks a failure to a minimal example; CI does not (shrinking one failure can
take minutes), and prints the failing example as generated. ``NAVKIT_FUZZ_SHRINK=1`` (or
``0``) turns shrinking on (or off) either way. ``--hypothesis-seed N`` replays one run's
draws. A failing example is printed as the scenario and composition dicts and their TOML
text. ``NAVKIT_FUZZ_TIMEOUT_S`` (default 120) bounds one example's load and two episodes.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, currently_in_test_context, event, given, note, settings
from hypothesis import strategies as st

import navkit
from navkit.errors import ConfigError, NavkitError, NavkitWarning
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import OUTCOMES, run_episode
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario

FUZZ_EXAMPLES = int(os.environ.get("NAVKIT_FUZZ_EXAMPLES", "200"))
"""Examples per run: 200 in CI; set NAVKIT_FUZZ_EXAMPLES for a longer campaign."""

EPISODE_TIMEOUT_S = float(os.environ.get("NAVKIT_FUZZ_TIMEOUT_S", "120"))
"""An example whose load and two episodes take longer than this [s] counts as a hang."""

SHRINK = os.environ.get("NAVKIT_FUZZ_SHRINK", "1" if "NAVKIT_FUZZ_EXAMPLES" in os.environ else "0") == "1"
"""Shrink a failure to a minimal example: on in a campaign (NAVKIT_FUZZ_EXAMPLES set), off in
CI, where shrinking one failure can take minutes (NAVKIT_FUZZ_SHRINK=1 or 0 overrides)."""

CAMPAIGN = "NAVKIT_FUZZ_EXAMPLES" in os.environ
"""A campaign explores new draws on every run; CI (no NAVKIT_FUZZ_EXAMPLES) draws the same
examples every run, so that a CI result depends on the change, not on the luck of the draw."""

FUZZ_SETTINGS = settings(
    max_examples=FUZZ_EXAMPLES,
    derandomize=not CAMPAIGN,
    deadline=None,
    phases=tuple(Phase) if SHRINK else (Phase.explicit, Phase.reuse, Phase.generate, Phase.target),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
)

TOLERANCE = 1e-9  # the dynamic window's own containment tolerance (DynamicWindow.contains)


# --- TOML --------------------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML for {value!r}")


def toml_text(table: dict[str, Any]) -> str:
    """TOML for a scenario or composition dict: scalars and arrays first, then one
    ``[table]`` per dict and one ``[[table]]`` per entry of an array of dicts."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in table.items() if not _is_table(v) and not _is_table_array(v)]
    for k, v in table.items():
        if _is_table(v):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{k}]]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def _is_table(v: Any) -> bool:
    return isinstance(v, dict)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def test_the_toml_writer_round_trips_what_the_strategies_produce() -> None:
    import tomllib

    table = {
        "name": "x",
        "seed": 3,
        "time_limit_s": 1.5,
        "flag": False,
        "big": 1e-05,
        "arena": {"x": [0.0, 10.0], "y": [-1, 2.5]},
        "obstacles": [
            {"count": 2, "motion": {"name": "waypoints", "points": [[1.0, 2.0]], "loop": True}},
            {"positions": [[3.0, 4.0]], "motion": {"name": "constant_velocity"}},
        ],
        "cost_terms": [{"name": "clearance", "weight": 0.5, "look_ahead_s": math.inf}],
    }
    assert tomllib.loads(toml_text(table)) == table


# --- strategies: scenarios ---------------------------------------------------------------------

finite = {"allow_nan": False, "allow_infinity": False}


def _between(draw: st.DrawFn, low: float, high: float) -> float:
    return draw(st.floats(low, high, **finite))


def _point_in(draw: st.DrawFn, x: tuple[float, float], y: tuple[float, float], margin: float = 0.0) -> list[float]:
    return [_between(draw, x[0] - margin, x[1] + margin), _between(draw, y[0] - margin, y[1] + margin)]


def _inner_point(draw: st.DrawFn, x: tuple[float, float], y: tuple[float, float]) -> list[float]:
    """A point strictly inside the arena (its edge is outside, refused at load for start and goal)."""
    fx, fy = _between(draw, 0.01, 0.99), _between(draw, 0.01, 0.99)
    return [x[0] + fx * (x[1] - x[0]), y[0] + fy * (y[1] - y[0])]


@st.composite
def motion_models(draw: st.DrawFn, arena_x, arena_y, period: float) -> dict[str, Any]:
    name = draw(st.sampled_from(["constant_velocity", "random_heading", "waypoints"]))
    motion: dict[str, Any] = {"name": name}
    if name == "constant_velocity":
        if draw(st.booleans()):
            motion["velocity_m_s"] = [_between(draw, -2.0, 2.0), _between(draw, -2.0, 2.0)]
    elif name == "random_heading":
        if draw(st.booleans()):
            motion["speed_m_s"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 2.5, **finite)))
        if draw(st.booleans()):
            motion["heading_period_s"] = draw(st.one_of(st.just(period), st.floats(0.01, 3.0, **finite)))
        if draw(st.booleans()):
            motion["max_turn_rad"] = draw(st.one_of(st.just(math.pi), st.floats(1e-3, math.pi, **finite)))
    else:
        if draw(st.booleans()):
            n = draw(st.integers(1, 4))
            motion["points"] = [_point_in(draw, arena_x, arena_y) for _ in range(n)]
        if draw(st.booleans()):
            motion["speed_m_s"] = _between(draw, 0.01, 2.5)
        if draw(st.booleans()):
            motion["loop"] = draw(st.booleans())
    return motion


@st.composite
def obstacle_groups(draw: st.DrawFn, arena_x, arena_y, period: float) -> list[dict[str, Any]]:
    """0-3 groups, 0-15 obstacles in all: random starts (count, spawn, gap) or explicit ones."""
    groups: list[dict[str, Any]] = []
    remaining = draw(st.integers(0, 15))
    for _ in range(draw(st.integers(0, 3))):
        if not remaining:
            break
        group: dict[str, Any] = {"motion": draw(motion_models(arena_x, arena_y, period))}
        if draw(st.booleans()):
            group["radius_m"] = _between(draw, 0.03, 0.6)
        if draw(st.integers(0, 3)) == 0:  # explicit starts, possibly outside the arena
            n = draw(st.integers(1, min(4, remaining)))
            group["positions"] = [_point_in(draw, arena_x, arena_y, margin=2.0) for _ in range(n)]
        else:
            # count = 0 is an empty group (no obstacle), now and then.
            n = 0 if draw(st.integers(0, 19)) == 0 else draw(st.integers(1, remaining))
            group["count"] = n
            if draw(st.booleans()):
                lx, ly = _between(draw, 0.0, 0.9), _between(draw, 0.0, 0.9)
                fx = [lx, min(1.0, lx + _between(draw, 0.05, 1.0))]
                fy = [ly, min(1.0, ly + _between(draw, 0.05, 1.0))]
                sx = [arena_x[0] + f * (arena_x[1] - arena_x[0]) for f in fx]
                sy = [arena_y[0] + f * (arena_y[1] - arena_y[0]) for f in fy]
                group["spawn"] = {"x": sx, "y": sy}  # low == high is refused at load
            if draw(st.booleans()):
                group["min_start_gap_m"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.5, **finite)))
        remaining -= n
        groups.append(group)
    return groups


def _replay_group(draw: st.DrawFn, arena_x, arena_y, files: dict[str, str]) -> dict[str, Any]:
    """A ``replay`` group and its obsmat recording (added to ``files``, written beside the scenario)."""
    rate = draw(st.sampled_from([2.5, 10.0, 15.0, 25.0]))
    rows = []
    ids = draw(st.lists(st.integers(0, 50), min_size=1, max_size=4, unique=True))
    for pid in ids:
        frame = draw(st.integers(0, 40))
        for _ in range(draw(st.integers(1, 6))):
            x, y = _point_in(draw, arena_x, arena_y)
            rows.append(f"{frame:.7e} {pid:.7e} {x:.7e} 0.0000000e+00 {y:.7e} 0 0 0")
            frame += draw(st.integers(1, 12))
    name = "recording.txt"
    files[name] = "\n".join(rows) + "\n"
    motion: dict[str, Any] = {"name": "replay", "file": name, "frame_rate_hz": rate}
    if draw(st.booleans()):
        motion["pedestrians"] = draw(st.lists(st.sampled_from(ids), max_size=len(ids), unique=True))
    if draw(st.booleans()):
        motion["start_s"] = _between(draw, -1.0, 3.0)
    if draw(st.booleans()):
        motion["offset_m"] = [_between(draw, -1.0, 1.0), _between(draw, -1.0, 1.0)]
    group: dict[str, Any] = {"motion": motion}
    if draw(st.booleans()):
        group["radius_m"] = _between(draw, 0.05, 0.5)
    return group


@st.composite
def static_objects(draw: st.DrawFn, arena_x, arena_y, robot: dict[str, Any]) -> list[dict[str, Any]]:
    """0-2 boxes, walls or triangles, anchored anywhere in the arena or on the straight
    line from start to goal (where the planner meets them)."""
    objects = []
    start, goal = np.array(robot["start"]), np.array(robot["goal"])
    for _ in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(["box", "wall", "polygon"]))
        if draw(st.booleans()):
            a = _point_in(draw, arena_x, arena_y)
        else:
            a = [float(c) for c in start + _between(draw, 0.0, 1.0) * (goal - start)]
        if kind == "box":
            objects.append({"box": [a[0], a[1], a[0] + _between(draw, 0.05, 2.0), a[1] + _between(draw, 0.05, 2.0)]})
        elif kind == "wall":
            points = [a] + [
                [a[0] + _between(draw, -3.0, 3.0), a[1] + _between(draw, -3.0, 3.0)]
                for _ in range(draw(st.integers(1, 2)))
            ]
            wall: dict[str, Any] = {"wall": points}
            if draw(st.booleans()):
                wall["thickness_m"] = _between(draw, 0.02, 0.5)
            objects.append(wall)
        else:  # a triangle: always simple unless degenerate (refused at load)
            objects.append(
                {
                    "polygon": [a]
                    + [[a[0] + _between(draw, -2.0, 2.0), a[1] + _between(draw, -2.0, 2.0)] for _ in range(2)]
                }
            )
    return objects


@st.composite
def sensor_chains(draw: st.DrawFn) -> list[dict[str, Any]]:
    chain = []
    for _ in range(draw(st.integers(0, 3))):
        name = draw(st.sampled_from(["perfect", "gaussian", "dropout", "latency"]))
        sensor: dict[str, Any] = {"name": name}
        if name == "gaussian" and draw(st.booleans()):
            sensor["sigma_m"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 0.5, **finite)))
        elif name == "dropout" and draw(st.booleans()):
            sensor["probability"] = draw(st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1.0, **finite)))
        elif name == "latency" and draw(st.booleans()):
            sensor["ticks"] = draw(st.integers(0, 6))
        chain.append(sensor)
    return chain


@st.composite
def robots(draw: st.DrawFn, arena_x, arena_y) -> dict[str, Any]:
    v_max = _between(draw, 0.05, 3.0)
    robot: dict[str, Any] = {
        "start": _inner_point(draw, arena_x, arena_y),
        "goal": _inner_point(draw, arena_x, arena_y),
        "v_max": v_max,
    }
    if draw(st.booleans()):
        robot["heading_rad"] = draw(st.one_of(st.floats(-7.0, 7.0, **finite), st.floats(-1e6, 1e6, **finite)))
    if draw(st.booleans()):
        robot["radius_m"] = _between(draw, 0.02, 0.6)
    choice = draw(st.integers(0, 3))  # v_min: default 0, negative (reversing), positive, or v_max itself
    if choice == 1:
        robot["v_min"] = _between(draw, -v_max, 0.0)
    elif choice == 2:
        robot["v_min"] = _between(draw, 0.0, v_max)
    elif choice == 3:
        robot["v_min"] = draw(st.sampled_from([-v_max, v_max]))
    for key, low, high in (
        ("omega_max", 0.05, 4.0),
        ("linear_acceleration", 0.05, 6.0),
        ("angular_acceleration", 0.05, 12.0),
    ):
        if draw(st.booleans()):
            robot[key] = _between(draw, low, high)
    if draw(st.booleans()):
        robot["safety_distance_m"] = _between(draw, 0.01, 1.5)
    return robot


@st.composite
def scenarios(draw: st.DrawFn, files: dict[str, str]) -> dict[str, Any]:
    far = draw(st.sampled_from([0.0, 0.0, 0.0, 1e3, -1e5]))  # sometimes far from the origin
    x0, y0 = far + _between(draw, -20.0, 20.0), far + _between(draw, -20.0, 20.0)
    arena_x = [x0, x0 + _between(draw, 1.0, 25.0)]
    arena_y = [y0, y0 + _between(draw, 1.0, 25.0)]
    period = draw(st.one_of(st.sampled_from([0.05, 0.1, 0.2]), st.floats(0.02, 0.3, **finite)))
    scenario: dict[str, Any] = {
        "name": "fuzz",
        "seed": draw(st.integers(0, 2**32)),
        "control_period_s": period,
        "time_limit_s": draw(st.floats(period, max(period, 3.0), **finite)),
        "arena": {"x": arena_x, "y": arena_y},
        "robot": draw(robots(arena_x, arena_y)),
    }
    if draw(st.booleans()):
        scenario["goal_tolerance_m"] = _between(draw, 0.01, 1.0)
    if draw(st.booleans()):
        scenario["stop_on_collision"] = draw(st.booleans())
    static = draw(static_objects(arena_x, arena_y, scenario["robot"])) if draw(st.booleans()) else []
    if static:
        scenario["static"] = static
    groups = draw(obstacle_groups(arena_x, arena_y, period))
    if draw(st.integers(0, 5)) == 0:
        groups.append(_replay_group(draw, arena_x, arena_y, files))
    if groups:
        scenario["obstacles"] = groups
    sensors = draw(sensor_chains())
    if sensors:
        scenario["sensors"] = sensors
    return scenario


# --- strategies: compositions ------------------------------------------------------------------


@st.composite
def trajectories(draw: st.DrawFn, robot: dict[str, Any]) -> dict[str, Any]:
    step = draw(st.sampled_from([0.05, 0.1, 0.2, 0.25, 0.5]))
    steps = draw(st.integers(1, max(1, int(round(3.0 / step)))))
    table: dict[str, Any] = {"name": draw(st.sampled_from(["dwa_grid", "dwa_resolution", "mppi_sampler"]))}
    if draw(st.integers(0, 3)):
        table["horizon_s"], table["step_s"] = round(step * steps, 10), step
    name = table["name"]
    if name == "dwa_grid":
        table["linear_samples"] = draw(st.integers(1, 7))
        table["angular_samples"] = draw(st.integers(1, 9))
    elif name == "dwa_resolution":
        # A resolution of a fraction of the limits, so candidates stay few.
        v_span = robot["v_max"] - robot.get("v_min", 0.0)
        table["linear_resolution"] = max(v_span, 0.05) / draw(st.integers(1, 8)) * _between(draw, 0.5, 1.5)
        table["angular_resolution"] = (
            2 * robot.get("omega_max", 1.0) / draw(st.integers(1, 10)) * _between(draw, 0.5, 1.5)
        )
        if draw(st.booleans()):
            table["endpoint"] = draw(st.booleans())
    else:
        table["samples"] = draw(st.integers(1, 48))
        if draw(st.booleans()):
            table["sigma_v"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.5, **finite)))
        if draw(st.booleans()):
            table["sigma_omega"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 1.5, **finite)))
        if draw(st.booleans()):
            table["keep_previous"] = draw(st.booleans())
        if draw(st.booleans()):
            table["seed"] = draw(st.integers(0, 2**31))
    if name != "mppi_sampler" and draw(st.booleans()):
        table["bounds"] = draw(st.sampled_from(["acceleration", "limits"]))
    if draw(st.booleans()):
        table["integration"] = draw(st.sampled_from(["move_then_turn", "turn_then_move"]))
    return table


@st.composite
def predictors(draw: st.DrawFn) -> dict[str, Any]:
    name = draw(st.sampled_from(["static", "linear", "kalman", "kalman_batched", "oracle"]))
    table: dict[str, Any] = {"name": name}
    if name != "oracle" and draw(st.booleans()):
        table["forget_after_s"] = _between(draw, 0.01, 3.0)
    if name.startswith("kalman"):
        if draw(st.booleans()):
            table["dynamics"] = draw(st.sampled_from(["constant_velocity", "constant_acceleration"]))
        for key, low, high in (
            ("acceleration_std", 0.01, 5.0),
            ("measurement_std", 0.001, 1.0),
            ("initial_velocity_std", 0.01, 5.0),
        ):
            if draw(st.booleans()):
                table[key] = _between(draw, low, high)
    return table


@st.composite
def selectors(draw: st.DrawFn) -> dict[str, Any]:
    name = draw(st.sampled_from(["dwa", "mppi"]))
    table: dict[str, Any] = {"name": name}
    if draw(st.booleans()):
        table["normalisation"] = draw(st.sampled_from(["minmax", "none"]))
    if draw(st.booleans()):
        table["fallback"] = draw(st.sampled_from(["escape", "brake"]))
    if name == "mppi":
        if draw(st.booleans()):
            table["temperature"] = draw(st.floats(1e-4, 5.0, **finite))
        if draw(st.booleans()):
            table["effort_weight"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 2.0, **finite)))
        if draw(st.booleans()):
            table["violation_cost"] = draw(st.floats(1e-3, 1e5, **finite))
    return table


@st.composite
def constraints(draw: st.DrawFn) -> list[dict[str, Any]]:
    out = []
    for name in draw(
        st.lists(st.sampled_from(["collision", "predicted_collision", "static_collision"]), unique=True, max_size=3)
    ):
        table: dict[str, Any] = {"name": name}
        if draw(st.booleans()):
            table["margin_m"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 0.6, **finite)))
        if name != "static_collision" and draw(st.booleans()):
            table["between_steps"] = draw(st.booleans())
        if name == "predicted_collision":
            for key, high in (("inflation_sigmas", 3.0), ("growth", 2.5), ("growth_max_m", 2.0)):
                if draw(st.booleans()):
                    table[key] = draw(st.floats(0.0, high, **finite))
        out.append(table)
    return out


_COST_TERMS = [
    "heading",
    "velocity",
    "goal_distance",
    "clearance",
    "future_clearance",
    "risk",
    "count",
    "static_clearance",
]


@st.composite
def risk_rules(draw: st.DrawFn) -> list[dict[str, Any]]:
    rules = []
    for _ in range(draw(st.integers(1, 4))):
        rule: dict[str, Any] = {
            "max_bearing_rad": draw(st.floats(0.0, math.pi, **finite)),
            "beta": draw(st.floats(0.0, 3.0, **finite)),
        }
        high = math.inf
        if draw(st.booleans()):
            high = rule["max_distance_dsafe"] = draw(st.floats(0.1, 6.0, **finite))
        if draw(st.booleans()):
            rule["min_distance_dsafe"] = draw(st.floats(-1.0, min(high, 6.0) - 0.05, **finite))
        rules.append(rule)
    return rules


@st.composite
def cost_terms(draw: st.DrawFn) -> list[dict[str, Any]]:
    names = draw(st.lists(st.sampled_from(_COST_TERMS), unique=True, min_size=1, max_size=len(_COST_TERMS)))
    out = []
    for name in names:
        table: dict[str, Any] = {"name": name, "weight": draw(st.one_of(st.just(0.0), st.floats(0.0, 3.0, **finite)))}
        if draw(st.integers(0, 3)) == 0:
            table["span_floor"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 3.0, **finite)))
        if name == "heading" and draw(st.booleans()):
            table["arrival_radius_m"] = draw(st.floats(0.0, 1.0, **finite))
        elif name == "goal_distance" and draw(st.booleans()):
            table["measure"] = draw(st.sampled_from(["closest", "final"]))
        elif name in ("clearance", "future_clearance", "static_clearance"):
            if draw(st.booleans()):
                table["gain"] = draw(st.floats(0.01, 50.0, **finite))
            if name != "static_clearance":
                if draw(st.booleans()):
                    table["distance"] = draw(st.sampled_from(["surface", "centre"]))
                if draw(st.booleans()):
                    table["steps"] = draw(st.sampled_from(["all", "final"]))
            if name == "clearance" and draw(st.booleans()):
                table["look_ahead_s"] = draw(st.one_of(st.just(math.inf), st.floats(0.01, 3.0, **finite)))
            if name == "future_clearance":
                for key, high in (("inflation_sigmas", 3.0), ("growth", 2.5), ("growth_max_m", 2.0)):
                    if draw(st.booleans()):
                        table[key] = draw(st.floats(0.0, high, **finite))
        elif name == "risk":
            kind = draw(st.sampled_from(["default", "paper_literal", "custom"]))
            table["table"] = kind
            if kind == "custom":
                table["rules"] = draw(risk_rules())
            elif draw(st.booleans()):
                table["betas"] = [draw(st.floats(0.0, 3.0, **finite)) for _ in range(5)]
        elif name == "count":
            if draw(st.booleans()):
                table["cone_rad"] = draw(st.one_of(st.just(math.pi), st.floats(1e-3, math.pi, **finite)))
            if draw(st.booleans()):
                table["max_distance_m"] = draw(st.floats(0.05, 10.0, **finite))
        out.append(table)
    if draw(st.integers(0, 4)) == 0:  # the same component twice, under its own label
        out.append(
            {
                "name": "clearance",
                "label": "clearance_near",
                "weight": draw(st.floats(0.0, 3.0, **finite)),
                "look_ahead_s": draw(st.floats(0.01, 1.0, **finite)),
            }
        )
    return out


@st.composite
def compositions(draw: st.DrawFn, robot: dict[str, Any]) -> dict[str, Any]:
    table: dict[str, Any] = {"description": "fuzz"}
    if draw(st.integers(0, 4)):
        table["trajectories"] = draw(trajectories(robot))
    table["predictor"] = draw(predictors())
    table["selector"] = draw(selectors())
    found = draw(constraints())
    if found:
        table["constraints"] = found
    table["cost_terms"] = draw(cost_terms())
    return table


# --- the episode checks ------------------------------------------------------------------------


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise TimeoutError in the main thread after ``seconds`` (a hang is a failure)."""

    def expire(signum, frame):  # noqa: ARG001
        raise TimeoutError(f"the example ran for more than {seconds} s (NAVKIT_FUZZ_TIMEOUT_S)")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _nan_fields(value: Any, path: str = "metrics") -> list[str]:
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _nan_fields(v, f"{path}.{k}")]
    if isinstance(value, (list, tuple)):
        return [p for i, v in enumerate(value) for p in _nan_fields(v, f"{path}[{i}]")]
    if isinstance(value, (float, np.floating)) and math.isnan(value):
        return [path]
    return []


def _comparable(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in metrics.items() if not k.endswith("_ms")}


def check_episode(scenario, composition: dict[str, Any], result) -> np.ndarray:
    """Every property of one episode; returns its commands."""
    limits = scenario.robot.limits
    dt = scenario.control_period_s
    metrics = result.metrics
    assert metrics["outcome"] in OUTCOMES
    assert not _nan_fields(metrics), f"NaN in {_nan_fields(metrics)}"
    assert 1 <= metrics["ticks"] <= scenario.n_ticks
    if metrics["outcome"] == "timeout":
        assert metrics["ticks"] == scenario.n_ticks
    trace = result.trace.arrays()
    commands = np.array(trace["command"], dtype=float)
    robot = np.array(trace["robot"], dtype=float)
    assert commands.shape == (metrics["ticks"], 2)
    assert np.isfinite(commands).all(), (
        f"non-finite command at ticks {np.flatnonzero(~np.isfinite(commands).all(axis=1)).tolist()}"
    )
    assert np.isfinite(robot).all() and np.isfinite(trace["final_robot"]).all()
    v, omega = commands[:, 0], commands[:, 1]
    below, above = v < limits.v_min - TOLERANCE, v > limits.v_max + TOLERANCE
    assert not below.any() and not above.any(), (
        f"v outside [{limits.v_min}, {limits.v_max}] at ticks {np.flatnonzero(below | above).tolist()}: "
        f"{v[below | above].tolist()}"
    )
    turning = np.abs(omega) > limits.omega_max + TOLERANCE
    assert not turning.any(), (
        f"|omega| > {limits.omega_max} at ticks {np.flatnonzero(turning).tolist()}: {omega[turning].tolist()}"
    )
    # The robot follows the command: the next tick starts at the commanded velocity.
    np.testing.assert_array_equal(robot[1:, 3:5], commands[:-1])
    np.testing.assert_array_equal(robot[0, 3:5], [0.0, 0.0])
    # Commands come from the dynamic window, so the acceleration limits hold from the
    # previous command (the robot starts at rest), unless the generator samples the whole
    # box of the limits, or the previous velocity lay outside the limits (at rest with
    # v_min > 0), where the window collapses onto the nearest bound.
    bounds = composition.get("trajectories", {}).get("bounds", "acceleration")
    if bounds == "acceleration":
        previous = np.vstack([[0.0, 0.0], commands[:-1]])
        inside = (previous[:, 0] >= limits.v_min) & (previous[:, 0] <= limits.v_max)
        dv = np.abs(commands[:, 0] - previous[:, 0])
        dw = np.abs(commands[:, 1] - previous[:, 1])
        jump_v = inside & (dv > limits.linear_acceleration * dt * (1 + 1e-9) + TOLERANCE)
        jump_w = dw > limits.angular_acceleration * dt * (1 + 1e-9) + TOLERANCE
        assert not jump_v.any(), (
            f"|dv| above {limits.linear_acceleration * dt} at ticks {np.flatnonzero(jump_v).tolist()}: "
            f"{dv[jump_v].tolist()}"
        )
        assert not jump_w.any(), (
            f"|d omega| above {limits.angular_acceleration * dt} at ticks {np.flatnonzero(jump_w).tolist()}: "
            f"{dw[jump_w].tolist()}"
        )
    return commands


@st.composite
def cases(draw: st.DrawFn) -> tuple[dict[str, Any], dict[str, Any], dict[str, str]]:
    """(scenario, composition, files): files are the recordings the scenario reads, by name."""
    files: dict[str, str] = {}
    scenario = draw(scenarios(files))
    composition = draw(compositions(scenario["robot"]))
    return scenario, composition, files


@pytest.fixture(scope="module")
def fuzz_registry() -> navkit.ComponentRegistry:
    return navkit.load_plugins(load_external=False).registry


def _note(text: str) -> None:
    if currently_in_test_context():
        note(text)


def _event(text: str) -> None:
    if currently_in_test_context():
        event(text)


def run_case(
    registry: navkit.ComponentRegistry,
    scenario_table: dict[str, Any],
    composition_table: dict[str, Any],
    directory: Path,
    files: dict[str, str] | None = None,
) -> None:
    for name, text in (files or {}).items():
        (directory / name).write_text(text)
        _note(f"{name}:\n{text}")
    scenario_path = directory / "scenario.toml"
    composition_path = directory / "composition.toml"
    scenario_path.write_text(toml_text(scenario_table))
    composition_path.write_text(toml_text(composition_table))
    _note(f"scenario.toml:\n{scenario_path.read_text()}\ncomposition.toml:\n{composition_path.read_text()}")
    with warnings.catch_warnings(), time_limit(EPISODE_TIMEOUT_S):
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", NavkitWarning)  # every weight 0: accepted with a warning
        try:
            scenario = load_scenario(scenario_path, registry)
            planner = local_planner_for(str(composition_path), scenario, registry)
            # Random starts are placed (and a recording read) when the trial's motion is
            # generated: a placement that fails is a ConfigError then, as documented.
            generate_obstacle_motion(scenario, registry, scenario.seed)
        except NavkitError as exc:
            where = re.sub(r"\[\d+\]", "[]", getattr(exc, "key_path", "") or "")
            _event(f"refused at load: {type(exc).__name__} {where}")
            _note(f"refused: {exc}")
            return
        _event(f"ran: {composition_table['selector']['name']}")
        first = run_episode(scenario, planner, registry, seed=scenario.seed)
        commands = check_episode(scenario, composition_table, first)
        _event(f"outcome: {first.metrics['outcome']}")
        again = run_episode(scenario, planner, registry, seed=scenario.seed)
        assert _comparable(again.metrics) == _comparable(first.metrics)
        np.testing.assert_array_equal(np.array(again.trace.arrays()["command"], dtype=float), commands)


@FUZZ_SETTINGS
@given(case=cases())
@pytest.mark.slow
def test_a_generated_scenario_and_composition_run_an_episode_within_the_limits_and_replay_exactly(
    fuzz_registry: navkit.ComponentRegistry, case
) -> None:
    scenario_table, composition_table, files = case
    with tempfile.TemporaryDirectory(prefix="navkit-fuzz-") as directory:
        run_case(fuzz_registry, scenario_table, composition_table, Path(directory), files)


# --- the checks themselves can fail ------------------------------------------------------------


class _Edited:
    """An episode result whose trace arrays and metrics are edited copies of a real one's."""

    def __init__(self, result, metrics=None, **arrays):
        self.metrics = metrics if metrics is not None else result.metrics
        self._arrays = {**{k: np.array(v) for k, v in result.trace.arrays().items()}, **arrays}
        self.trace = self

    def arrays(self):
        return self._arrays


def test_the_episode_checks_catch_commands_outside_the_limits_jumps_and_nan_metrics(
    fuzz_registry, tmp_path: Path
) -> None:
    scenario_table = {
        "name": "fuzz",
        "seed": 1,
        "control_period_s": 0.1,
        "time_limit_s": 1.0,
        "arena": {"x": [0.0, 10.0], "y": [0.0, 10.0]},
        "robot": {"start": [1.0, 5.0], "goal": [9.0, 5.0]},
    }
    composition_table = {
        "predictor": {"name": "linear"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": "heading", "weight": 1.0}],
    }
    (tmp_path / "s.toml").write_text(toml_text(scenario_table))
    (tmp_path / "c.toml").write_text(toml_text(composition_table))
    scenario = load_scenario(tmp_path / "s.toml", fuzz_registry)
    result = run_episode(
        scenario, local_planner_for(str(tmp_path / "c.toml"), scenario, fuzz_registry), fuzz_registry, seed=1
    )
    check_episode(scenario, composition_table, result)  # the real episode passes
    command = np.array(result.trace.arrays()["command"])
    robot = np.array(result.trace.arrays()["robot"])
    too_fast = command.copy()
    too_fast[-1, 0] = scenario.robot.limits.v_max + 1e-6
    turning = command.copy()
    turning[-1, 1] = -scenario.robot.limits.omega_max - 1e-6
    jump = command.copy()
    jump[0, 0] = scenario.robot.limits.linear_acceleration * 0.1 * 1.01  # from rest, more than one period allows
    jumped_robot = robot.copy()
    jumped_robot[1, 3] = jump[0, 0]
    not_finite = command.copy()
    not_finite[3, 1] = np.nan
    for edited in (
        _Edited(result, command=too_fast),
        _Edited(result, command=turning),
        _Edited(result, command=not_finite),
        _Edited(result, command=jump, robot=jumped_robot),
        _Edited(result, metrics={**result.metrics, "min_clearance_m": math.nan}),
        _Edited(result, metrics={**result.metrics, "contacts": [{"time_s": math.nan}]}),
    ):
        with pytest.raises(AssertionError):
            check_episode(scenario, composition_table, edited)


# --- failures found by the fuzzer --------------------------------------------------------------
# Each is the minimal example hypothesis shrank a failure to, run through the same checks.
# Both were navkit bugs in plugins/static_map.py, fixed since: these tests now run them as
# ordinary episodes, with every check of the fuzz test.

STATIC_SCENARIO_STILL = {
    "name": "fuzz",
    "seed": 0,
    "control_period_s": 0.05,
    "time_limit_s": 1.0,
    "arena": {"x": [0.0, 1.0], "y": [0.0, 1.0]},
    "robot": {"start": [0.25, 0.5], "goal": [0.5, 0.5], "v_max": 1.0},
    "static": [{"box": [0.0, 0.0, 1.0, 0.25]}],
}
MPPI_SAMPLER_STATIC_CLEARANCE = {
    "description": "fuzz",
    "trajectories": {"name": "mppi_sampler", "samples": 2},
    "predictor": {"name": "static"},
    "selector": {"name": "dwa"},
    "cost_terms": [
        {"name": "heading", "weight": 0.0, "span_floor": 0.0},
        {"name": "velocity", "weight": 0.0, "span_floor": 0.0},
        {"name": "static_clearance", "weight": 0.0, "span_floor": 0.0},
    ],
}


def test_found_by_fuzzing_static_map_with_two_distinct_still_points(fuzz_registry, tmp_path: Path) -> None:
    run_case(fuzz_registry, STATIC_SCENARIO_STILL, MPPI_SAMPLER_STATIC_CLEARANCE, tmp_path)


SLIVER_SCENARIO = {
    "name": "fuzz",
    "seed": 0,
    "control_period_s": 0.05,
    "time_limit_s": 1.0,
    "arena": {"x": [0.0, 1.0], "y": [-1.0, 0.0]},
    "robot": {"start": [0.5, -0.5], "goal": [0.5, -0.75], "v_max": 1.0},
    "static": [{"polygon": [[0.0, 0.0], [0.0, 4.146050511445084e-130], [1.0, 1.0]]}],
}
STATIC_COLLISION = {
    "description": "fuzz",
    "predictor": {"name": "static"},
    "selector": {"name": "dwa"},
    "constraints": [{"name": "collision"}, {"name": "predicted_collision"}, {"name": "static_collision"}],
    "cost_terms": [
        {"name": "heading", "weight": 0.0, "span_floor": 0.0},
        {"name": "clearance", "label": "clearance_near", "weight": 0.0, "look_ahead_s": 1.0},
    ],
}


def test_found_by_fuzzing_a_sliver_polygon_in_the_static_map(fuzz_registry, tmp_path: Path) -> None:
    """First handled in the static map (a part GEOS cannot clip keeps its own bounding
    box); a sliver of 2e-130 m^2 is now refused where it enters, as the next one is."""
    (tmp_path / "scenario.toml").write_text(toml_text(SLIVER_SCENARIO))
    with pytest.raises(
        ConfigError, match=r"static\[0\]: .*expected a shape of at least 1e-06 m\^2, found a sliver of 2.07e-130 m\^2"
    ):
        load_scenario(tmp_path / "scenario.toml", fuzz_registry)


# GEOS's distance from the robot's start to this sliver (1e-181 m^2) raised a floating-point
# division by zero (the distance itself was right), a RuntimeWarning at load.
SLIVER_NEAR_THE_ROBOT = {
    "name": "fuzz",
    "seed": 0,
    "control_period_s": 0.05,
    "time_limit_s": 1.8,
    "arena": {"x": [-2.225073858507e-311, 1.9], "y": [-0.7283267401512425, 7.54613679259549]},
    "robot": {"start": [0.5394146732535455, 1.6730436667848907], "goal": [0.055044158684251485, 1.443732686126856]},
    "static": [
        {
            "polygon": [
                [1.4488122654815685, -2.225073858507203e-309],
                [1.4488122654815685, 1.9935719578040867e-181],
                [2.466820171992989, 4.244729980181926e-170],
            ]
        }
    ],
}


def test_found_by_fuzzing_a_sliver_polygon_near_the_robot(fuzz_registry, tmp_path: Path) -> None:
    (tmp_path / "scenario.toml").write_text(toml_text(SLIVER_NEAR_THE_ROBOT))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError, match=r"static\[0\]: .*found a sliver of 1.01e-181 m\^2"):
            load_scenario(tmp_path / "scenario.toml", fuzz_registry)
