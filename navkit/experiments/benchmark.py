"""Timing of one planning tick: ``navkit benchmark``.

Each timed tick plans from a fresh random robot state among N obstacles scattered over
[-M, M]^2 m (M = ``arena_m``, default 8) and moving at up to 1.05 m/s (the paper's cap),
with two observations per tick so the linear predictor has velocities; only the second
``plan`` call is timed. Times are CPU time of the planning thread
(``time.thread_time_ns``), reported as median and 95th percentile over the timed ticks
after :data:`WARMUP_TICKS` warm-up ticks, with the planner's per-stage times
(``LocalPlanner.stage_times``) and a reference, the floor: a fused numpy pass over the
same tick's trajectories and predicted positions that computes every candidate x step x
obstacle centre distance and its minimum over obstacles (:func:`distance_floor`), timed
right after each tick. A benchmark, not a test: numbers depend on the machine and its
load. ``docs/benchmarks.md`` describes the report.
"""

from __future__ import annotations

import copy
import datetime
import json
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import navkit
from navkit import kernels
from navkit.assembly.composition import (
    PlannerComposition,
    composition_from_table,
    read_composition,
)
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError, NavkitError
from navkit.io.atomic import atomic_write_text, finite_json
from navkit.local_planner import build_local_planner, observations
from navkit.plugin.contracts import checks_mode
from navkit.plugin.robot import RobotState
from navkit.plugin.rollout import rollout_time_axis

#: Ticks planned (and floors computed) before timing starts; their times are discarded.
WARMUP_TICKS = 20
#: Default half-width [m] of the square the obstacles are scattered over.
DEFAULT_ARENA_M = 8.0
#: The aspect ratio linear_samples : angular_samples kept when ``dwa_grid`` is resized
#: to a candidate count (that of the presets' 11 x 21 grid).
GRID_ASPECT = (11, 21)
#: Generators ``--candidates`` can resize (``dwa_grid``'s two sample counts, ``mppi_sampler``'s samples).
RESIZABLE_GENERATORS = ("dwa_grid", "mppi_sampler")
#: Elements of each of :func:`distance_floor`'s two scratch buffers (2^15 float64: 256 KiB).
FLOOR_BLOCK_ELEMENTS = 1 << 15

_CLOCK = time.thread_time_ns


def grid_for_candidates(k: int) -> tuple[int, int]:
    """(linear_samples, angular_samples) of a ``dwa_grid`` with about ``k`` candidates:
    the 11 : 21 aspect ratio kept, linear_samples = round(sqrt(k * 11 / 21)) (at least 1),
    angular_samples = round(k / linear_samples) (at least 1). The generator adds the current
    velocity and omega = 0 to the axes when the window holds them, so a tick has up to
    (linear_samples + 1) x (angular_samples + 2) candidates."""
    if k < 1:
        raise ValueError(f"a candidate count must be at least 1, found {k!r}")
    linear = max(1, round(math.sqrt(k * GRID_ASPECT[0] / GRID_ASPECT[1])))
    return linear, max(1, round(k / linear))


def distance_floor(trajectories: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(K, H) least centre distance [m] over obstacles at each rollout step: trajectories
    (K, H, 3), the obstacles' predicted positions (N, H, 2) at the same steps; +inf where
    N = 0.

    The reference the benchmark compares a tick with: every candidate x step x obstacle
    centre distance, computed as tightly as plain numpy allows: squared distances built in
    place in two reused buffers of :data:`FLOOR_BLOCK_ELEMENTS` float64 (a block of
    candidates at a time, so the temporaries stay in cache and the (K, H, N) array is
    never materialised), their minimum over obstacles written straight into the (K, H)
    result, and one square root per minimum."""
    k, h, _ = trajectories.shape
    n = positions.shape[0]
    ox = np.ascontiguousarray(positions[:, :, 0].T)  # (H, N)
    oy = np.ascontiguousarray(positions[:, :, 1].T)
    nearest = np.empty((k, h))
    block = max(1, FLOOR_BLOCK_ELEMENTS // max(h * n, 1))
    dx, dy = np.empty((min(block, k), h, n)), np.empty((min(block, k), h, n))
    for first in range(0, k, block):
        last = min(k, first + block)
        a, b = dx[: last - first], dy[: last - first]
        np.subtract(trajectories[first:last, :, 0, None], ox, out=a)
        np.multiply(a, a, out=a)
        np.subtract(trajectories[first:last, :, 1, None], oy, out=b)
        np.multiply(b, b, out=b)
        a += b
        np.min(a, axis=2, out=nearest[first:last], initial=np.inf)
    return np.sqrt(nearest, out=nearest)


@dataclass(frozen=True)
class BenchmarkComposition:
    """One composition to time: its report name (file stem or preset name), the preset name
    or path as given, the composition and the candidate count asked for with
    ``--candidates`` (None: as written)."""

    name: str
    given: str
    composition: PlannerComposition
    requested_candidates: int | None = None


def benchmark_compositions(
    presets: Sequence[str], candidates: Sequence[int] | None, registry: ComponentRegistry
) -> list[BenchmarkComposition]:
    """The compositions to time, read and validated before any timing: each preset name or
    file as written or, with ``candidates``, one variant per count: ``dwa_grid`` resized by
    :func:`grid_for_candidates`, ``mppi_sampler`` with ``samples`` = K. Variants are built
    with :func:`~navkit.assembly.composition.composition_from_table` from the file's TOML table. A
    composition with another generator is a :class:`~navkit.errors.ConfigError`."""
    out = []
    for preset in presets:
        resolved = read_composition(preset)  # an extension's chain applied
        path, table, name = resolved.path, resolved.table, resolved.path.stem
        composition = resolved.build(registry)
        if not candidates:
            out.append(BenchmarkComposition(name, str(preset), composition))
            continue
        generator = composition.trajectories.name
        if generator not in RESIZABLE_GENERATORS:
            raise ConfigError(
                str(path),
                "trajectories.name",
                f"--candidates resizes only {' and '.join(RESIZABLE_GENERATORS)}; composition {name!r} uses "
                f"{generator!r}",
            )
        for k in candidates:
            variant = copy.deepcopy(table)
            trajectories = dict(variant.get("trajectories", {}))
            if generator == "dwa_grid":
                trajectories["linear_samples"], trajectories["angular_samples"] = grid_for_candidates(k)
            else:
                trajectories["samples"] = int(k)
            variant["trajectories"] = trajectories
            built = composition_from_table(variant, registry, source=f"{path} (--candidates {k})", name=name)
            out.append(BenchmarkComposition(name, str(preset), built, int(k)))
    return out


def _median(values: Sequence[float]) -> float:
    return float(np.median(values))


def time_case(
    entry: BenchmarkComposition,
    n_obstacles: int,
    ticks: int,
    seed: int,
    registry: ComponentRegistry,
    arena_m: float = DEFAULT_ARENA_M,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Time ``ticks`` planning ticks (after :data:`WARMUP_TICKS`) among ``n_obstacles``,
    each followed by :func:`distance_floor` on that tick's arrays; one case of the report.
    progress: called with the ticks done so far (warm-up included), outside the timed spans."""
    planner = build_local_planner(entry.composition, registry=registry)
    planner.stage_clock = _CLOCK
    rng = np.random.default_rng(seed)
    period = planner.control_period_s
    tick_ns, floor_ns, counts, stages, fallbacks = [], [], [], [], 0
    for i in range(ticks + WARMUP_TICKS):
        planner.reset()
        state = RobotState(*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), rng.uniform(0, 1.5), rng.uniform(-1, 1))
        start = rng.uniform(-arena_m, arena_m, (n_obstacles, 2))
        velocity = rng.uniform(-0.74, 0.74, (n_obstacles, 2))
        planner.plan(state, (10.0, 10.0), observations(start, 0.15, time_s=0.0))
        latest = observations(start + period * velocity, 0.15, time_s=period)
        t0 = _CLOCK()
        decision = planner.plan(state, (10.0, 10.0), latest)
        t1 = _CLOCK()
        trajectories, positions = decision.explanation.trajectories, decision.prediction.positions
        f0 = _CLOCK()
        distance_floor(trajectories, positions)
        f1 = _CLOCK()
        if i >= WARMUP_TICKS:
            tick_ns.append(t1 - t0)
            floor_ns.append(f1 - f0)
            counts.append(trajectories.shape[0])
            stages.append(dict(planner.stage_times))
            fallbacks += bool(decision.explanation.fallback)
        if progress is not None:
            progress(i + 1)
    tick_ms = np.array(tick_ns) / 1e6
    floor_ms = _median(np.array(floor_ns) / 1e6)
    names = list(stages[0])
    spec = entry.composition.trajectories
    median_ms = _median(tick_ms)
    return {
        "composition": entry.name,
        "source": entry.given,
        "generator": spec.name,
        "generator_params": dict(spec.params),
        "requested_candidates": entry.requested_candidates,
        "obstacles": int(n_obstacles),
        "arena_m": float(arena_m),
        "candidates": int(np.median(counts)),
        "candidates_min": int(min(counts)),
        "candidates_max": int(max(counts)),
        "horizon_steps": int(len(planner.time_axis)),
        "horizon_s": float(planner.time_axis[-1]),
        "repetitions": len(tick_ns),
        "tick_ms_median": median_ms,
        "tick_ms_p95": float(np.percentile(tick_ms, 95)),
        "stages_ms": {s: _median([t.get(s, 0) / 1e6 for t in stages]) for s in names},
        "floor_ms": floor_ms,
        "floor_ms_p95": float(np.percentile(np.array(floor_ns) / 1e6, 95)),
        "ratio_to_floor": median_ms / floor_ms if floor_ms > 0 else math.inf,
        "ns_per_element": median_ms * 1e6 / (np.median(counts) * len(planner.time_axis) * n_obstacles)
        if n_obstacles
        else None,
        "fallback_ticks": fallbacks,
    }


def machine_info() -> dict[str, Any]:
    """What the numbers depend on besides the code: versions, platform, processors, and the
    nearest-obstacle kernel in use (:mod:`navkit.kernels`) with numba's version (or null),
    and the check mode of the planners' components (:func:`navkit.plugin.contracts.checks_mode`)."""
    try:
        import numba  # noqa: PLC0415 (optional: navkit[fast])

        numba_version: str | None = numba.__version__
    except ImportError:
        numba_version = None
    return {
        "navkit": navkit.__version__,
        "kernel": kernels.selected_kernel(),
        "checks": checks_mode(),
        "numba": numba_version,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
    }


def _load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def run_benchmark(
    presets: Sequence[str],
    obstacles: Sequence[int],
    ticks: int,
    seed: int,
    registry: ComponentRegistry,
    stream: TextIO,
    arena_m: float | Sequence[float] = DEFAULT_ARENA_M,
    candidates: Sequence[int] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Time every composition (see :func:`benchmark_compositions`) at every obstacle count,
    print one line per case to ``stream`` and return the report: ``{"cases": [...]}`` with
    the machine, the settings and the load average before and after. progress: called with
    (ticks done, ticks in all) over every case, warm-up ticks included
    (:class:`navkit.experiments.progress.Progress`)."""
    arenas = [arena_m] if isinstance(arena_m, (int, float)) else list(arena_m)
    entries = benchmark_compositions(presets, candidates, registry)
    for entry in entries:  # components refuse bad parameters when built: before any timing
        build_local_planner(entry.composition, registry=registry)
    report: dict[str, Any] = {
        **machine_info(),
        "clock": "time.thread_time_ns (CPU time of the planning thread)",
        "ticks": int(ticks),
        "warmup_ticks": WARMUP_TICKS,
        "seed": int(seed),
        "arena_m": [float(m) for m in arenas],
        "obstacle_counts": [int(n) for n in obstacles],
        "requested_candidates": None if not candidates else [int(k) for k in candidates],
        "started_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "load_average_start": _load(),
        "cases": [],
    }
    print(
        f"navkit tick benchmark: {ticks} ticks each, Python {platform.python_version()}, numpy {np.__version__}, "
        f"{platform.machine()}, {report['kernel']} kernel, {report['checks']} checks; thread CPU time",
        file=stream,
    )
    per_case = ticks + WARMUP_TICKS
    total = per_case * len(entries) * len(arenas) * len(obstacles)
    done = 0
    for entry in entries:
        spec = entry.composition.trajectories
        params = ", ".join(f"{k} = {v!r}" for k, v in spec.params.items())
        steps = len(rollout_time_axis(entry.composition.rollout.horizon_s, entry.composition.rollout.step_s))
        print(
            f"{entry.name}: trajectories {spec.name}{f' ({params})' if params else ''}, "
            f"horizon {entry.composition.rollout.horizon_s} s in {steps} steps",
            file=stream,
        )
        for arena, n in ((arena, n) for arena in arenas for n in obstacles):
            offset = done
            case = time_case(
                entry,
                n,
                ticks,
                seed,
                registry,
                arena,
                None if progress is None else lambda k, offset=offset: progress(offset + k, total),
            )
            done += per_case
            report["cases"].append(case)
            print(
                f"  {n:4d} obstacles in [-{arena:g}, {arena:g}]^2 m: median {case['tick_ms_median']:.3f} ms, "
                f"p95 {case['tick_ms_p95']:.3f} ms, K {case['candidates']}, floor {case['floor_ms']:.3f} ms "
                f"(x{case['ratio_to_floor']:.1f})",
                file=stream,
                flush=True,
            )
    report["load_average_end"] = _load()
    return report


def write_benchmark_report(report: dict[str, Any], path: str | Path) -> None:
    """Write the report as indented JSON (a non-finite ratio as null)."""

    try:
        atomic_write_text(Path(path), json.dumps(finite_json(report), indent=2) + "\n")
    except OSError as exc:
        raise NavkitError(f"--json {path}: cannot write: {exc.strerror or exc}") from None
