"""Timing of one planning tick: ``navkit benchmark``.

Each timed tick plans from a fresh random robot state among N obstacles moving at up to
1.05 m/s (the paper's cap), with two observations per tick so the linear predictor has
velocities. Times are wall-clock per ``plan`` call, reported as median and 95th
percentile. A benchmark, not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Sequence
from typing import TextIO

import numpy as np

from navkit.local_planner import build_local_planner, observations
from navkit.registry import ComponentRegistry
from navkit.robot import RobotState


def time_ticks(preset: str, n_obstacles: int, ticks: int, seed: int, registry: ComponentRegistry) -> np.ndarray:
    """Seconds per ``plan`` call over ``ticks`` random ticks (after 20 warm-up ticks)."""
    planner = build_local_planner(preset, registry=registry)
    rng = np.random.default_rng(seed)
    period = planner.control_period_s
    times = []
    for i in range(ticks + 20):
        planner.reset()
        state = RobotState(*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi), rng.uniform(0, 1.5), rng.uniform(-1, 1))
        start = rng.uniform(-8, 8, (n_obstacles, 2))
        velocity = rng.uniform(-0.74, 0.74, (n_obstacles, 2))
        planner.plan(state, (10.0, 10.0), observations(start, 0.15, time_s=0.0))
        latest = observations(start + period * velocity, 0.15, time_s=period)
        t0 = time.perf_counter()
        planner.plan(state, (10.0, 10.0), latest)
        elapsed = time.perf_counter() - t0
        if i >= 20:
            times.append(elapsed)
    return np.array(times)


def run_benchmark(
    presets: Sequence[str], obstacles: Sequence[int], ticks: int, seed: int, registry: ComponentRegistry, stream: TextIO
) -> dict[tuple[str, int], dict[str, float]]:
    """Print and return the median and p95 tick time [ms] per preset and obstacle count."""
    results = {}
    print(f"navkit tick benchmark: {ticks} ticks each, Python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}", file=stream)
    for preset in presets:
        planner = build_local_planner(preset, registry=registry)
        spec = planner.composition.trajectories
        params = ", ".join(f"{k} = {v!r}" for k, v in spec.params.items())
        print(f"{preset}: trajectories {spec.name}{f' ({params})' if params else ''}, "
              f"horizon {planner.composition.rollout.horizon_s} s in {len(planner.time_axis)} steps", file=stream)
        for n in obstacles:
            t = time_ticks(preset, n, ticks, seed, registry) * 1e3
            results[(preset, n)] = {"median_ms": float(np.median(t)), "p95_ms": float(np.percentile(t, 95))}
            print(f"  {n:4d} obstacles: median {np.median(t):.3f} ms, p95 {np.percentile(t, 95):.3f} ms", file=stream)
    return results
