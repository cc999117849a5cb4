"""Fuzzing the sweep spec: generated specs, part sound and part nonsense, are validated as
``navkit sweep`` validates them (issue 21).

Hypothesis draws a spec table: a scenario (a small file, a preset, or something that is
neither), planners (presets, a planner table with settings, or values of the wrong type),
the design, ``include_base``, ``[trials]`` (seeds from 0 to past 2**63, counts from 0 to
past the episode bound) and up to three axes. An axis is a path from a pool of real ones
(scenario and composition keys, list items by index and label) and broken ones (empty
parts, a bad index, ``seed``), or a named axis with several paths, with values that are
numbers of every size (NaN, infinities, 1e308, negatives), booleans, strings, arrays,
tables, duplicates (1 and 1.0) or no values at all. Then:

- ``sweep_spec_from_table`` either refuses the spec with a ``ConfigError`` naming the spec
  and a key, or returns one; anything else raised, and any warning other than a
  ``NavkitWarning`` (numpy's RuntimeWarnings are errors here), is a failure;
- an accepted spec keeps every bound: at most ``MAX_POINTS`` points and ``MAX_EPISODES``
  episodes, seeds within ``MAX_SEED``, axis values finite and at most
  ``MAX_AXIS_MAGNITUDE`` in magnitude, no value twice in an axis; its ``sweep.json``
  document is strict JSON (no NaN or infinity) and its points are distinct.

``NAVKIT_FUZZ_EXAMPLES`` sets the number of examples (default 150 here, a few seconds).
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

import navkit
from conftest import SHORT_ROOM
from navkit.errors import ConfigError, NavkitWarning
from navkit.experiments.sweep.run import sweep_document
from navkit.experiments.sweep.spec import (
    MAX_AXIS_MAGNITUDE,
    MAX_EPISODES,
    MAX_POINTS,
    resolve_points,
    sweep_spec_from_table,
)
from navkit.sim.scenario import MAX_SEED

EXAMPLES = int(os.environ.get("NAVKIT_FUZZ_EXAMPLES", "150"))


#: Paths a sweep takes, each with values its component accepts.
SOUND_AXES = {
    "cost_terms.heading.weight": st.floats(0.0, 5.0),
    "cost_terms.goal_distance.weight": st.floats(0.0, 5.0),
    "time_limit_s": st.floats(3.0, 8.0),
    "robot.v_max": st.floats(0.3, 1.5),
    "obstacles[0].count": st.integers(1, 4),
    "obstacles[0].radius_m": st.floats(0.05, 0.3),
    "obstacles[0].motion.speed_m_s": st.floats(0.1, 1.0),
    "predictor.name": st.sampled_from(["linear", "kalman", "static"]),
}
#: Paths a sweep must refuse.
BROKEN_PATHS = [
    "seed",
    "",
    "cost_terms..weight",
    "obstacles[x].count",
    "a b",
    "no_such_key",
    "cost_terms.nothing.weight",
    "obstacles[7].count",
    "robot",
    "arena.x",
]
#: Values no output can hold, or that are no value at all.
NONSENSE = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1.7976931348623157e308, -1e300, 1e15 * (1 + 2**-52)]),
    st.sampled_from(
        [1e308, -1e308, 1e16, -5.0, 0.0, True, "", "nope", [], {}, [1.0, float("nan")], {"x": float("inf")}]
    ),
    st.integers(-(2**70), 2**70),
)


@st.composite
def sound_spec(draw: Any) -> dict[str, Any]:
    """A spec that ``navkit sweep`` accepts: a small scenario, one or two presets, a few
    trials, one to three axes of distinct sound values."""
    names = draw(st.lists(st.sampled_from(sorted(SOUND_AXES)), min_size=1, max_size=3, unique=True))
    axes = {}
    for name in names:
        axes[name] = draw(st.lists(SOUND_AXES[name], min_size=1, max_size=3, unique_by=lambda v: json.dumps(v)))
    table: dict[str, Any] = {
        "scenario": "small.toml",
        "planners": draw(st.sampled_from([["enhanced"], ["conventional", "enhanced"]])),
        "trials": {"seed": draw(st.integers(0, 999)), "count": draw(st.integers(1, 3))},
        "axes": axes,
    }
    if draw(st.booleans()):
        table["design"] = "grid"
    return table


def _mutations(draw: Any, table: dict[str, Any]) -> None:
    """Break ``table`` in up to three places, each a way a user gets a spec wrong."""
    for _ in range(draw(st.integers(0, 3))):
        what = draw(
            st.sampled_from(
                [
                    "value",
                    "duplicate",
                    "empty",
                    "bare",
                    "path",
                    "named",
                    "seed",
                    "count",
                    "scenario",
                    "planners",
                    "design",
                    "include_base",
                    "axes",
                ]
            )
        )
        axes = table["axes"] if isinstance(table.get("axes"), dict) else None
        name = draw(st.sampled_from(sorted(axes))) if axes else None
        if what == "value" and name and isinstance(axes[name], list) and axes[name]:
            axes[name][draw(st.integers(0, len(axes[name]) - 1))] = draw(NONSENSE)
        elif what == "duplicate" and name and isinstance(axes[name], list) and axes[name]:
            first = axes[name][0]
            axes[name].append(float(first) if isinstance(first, int) and not isinstance(first, bool) else first)
        elif what == "empty" and name:
            axes[name] = []
        elif what == "bare" and name:
            axes[name] = draw(NONSENSE)
        elif what == "path" and axes is not None:
            axes[draw(st.sampled_from(BROKEN_PATHS))] = [1.0, 2.0]
        elif what == "named" and axes is not None:
            axes["both"] = {
                "paths": draw(st.lists(st.sampled_from([*SOUND_AXES, *BROKEN_PATHS]), max_size=3)),
                "values": draw(st.lists(st.floats(0.0, 2.0), max_size=3)),
            }
        elif what == "seed":
            table["trials"]["seed"] = draw(st.sampled_from([-1, MAX_SEED, MAX_SEED - 1, 2**63 - 1, 2**64, 1.5, "1"]))
        elif what == "count":
            table["trials"]["count"] = draw(st.sampled_from([0, -1, 10**6, 10**7, 2.0, True]))
        elif what == "scenario":
            table["scenario"] = draw(st.sampled_from(["nope.toml", "", "case_i1", 3]))
        elif what == "planners":
            table["planners"] = draw(
                st.sampled_from(
                    [
                        [],
                        ["nope"],
                        "enhanced",
                        [3],
                        [{"base": "enhanced", "label": ""}],
                        [{"base": "enhanced", "set": {"cost_terms.heading.weight": 1e308}}],
                        [{"base": "nope"}],
                    ]
                )
            )
        elif what == "design":
            table["design"] = draw(st.sampled_from(["latin", "", 1]))
        elif what == "include_base":
            table["include_base"] = draw(st.sampled_from([True, False, 1]))
        elif what == "axes":
            table["axes"] = draw(st.sampled_from([{}, [], "x"]))


@st.composite
def specs(draw: Any) -> dict[str, Any]:
    table = draw(sound_spec())
    _mutations(draw, table)
    return table


def _numbers_in(value: Any) -> list[float]:
    if isinstance(value, bool) or isinstance(value, str):
        return []
    if isinstance(value, (int, float)):
        return [value]
    if isinstance(value, dict):
        return [n for v in value.values() for n in _numbers_in(v)]
    if isinstance(value, list):
        return [n for v in value for n in _numbers_in(v)]
    return []


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, navkit.ComponentRegistry]:
    folder = tmp_path_factory.mktemp("sweep_fuzz")
    (folder / "small.toml").write_text(SHORT_ROOM)
    return folder, navkit.load_plugins(load_external=False).registry


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(table=specs())
def test_a_generated_spec_is_refused_with_a_config_error_or_keeps_every_bound(world, table):
    folder, registry = world
    note(json.dumps(table, default=str))
    source = str(folder / "spec.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", NavkitWarning)
        try:
            spec = sweep_spec_from_table(table, registry, source=source)
        except ConfigError as exc:
            assert str(exc).startswith(source), exc  # it names the spec
            section = re.split(r"[.\[]", exc.key_path)[0] or "top"
            event(f"refused at {section}")
            return
    event("accepted")
    points = spec.points()
    assert len(points) <= MAX_POINTS and spec.episode_count() <= MAX_EPISODES
    assert 0 <= spec.seed and spec.seed + spec.trials - 1 <= MAX_SEED
    for a in spec.axes:
        assert all(math.isfinite(n) and abs(n) <= MAX_AXIS_MAGNITUDE for v in a.values for n in _numbers_in(v))
        assert len({json.dumps(v, sort_keys=True) for v in a.values}) == len(a.values)
    settings_seen = [json.dumps(p.settings, sort_keys=True) for p in points]
    assert len(set(settings_seen)) == len(settings_seen)  # no two points alike
    json.dumps(sweep_document(spec, resolve_points(spec, registry)), allow_nan=False)  # strict JSON
