"""The static-map ratio of docs/benchmarks.md: per-tick CPU time of ``enhanced_map`` over
``enhanced``, both fed the same inputs, on the corridor scenario's walls.

    python docs/benchmarks/static_map_ratio.py [--seeds 300 301 302]

The ``enhanced_map`` corridor episodes of the given seeds are run; every tick's inputs
(robot state, goal, observations, instant) are recorded and then planned again by a fresh
``enhanced_map`` (with the corridor's geometry) and a fresh ``enhanced`` (without), tick
for tick and interleaved, each ``plan`` timed with ``time.thread_time_ns``. Prints the
median time of each and the ratio of the medians; the corridor's motion is deterministic,
so the seeds give the same episode (three runs of it).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario


def recorded_ticks(scenario, registry, seed: int) -> list[tuple]:
    planner = local_planner_for("enhanced_map", scenario, registry)
    ticks = []
    plan = planner.plan

    def recording(state, goal, obstacles, now_s=None):
        ticks.append((state, goal, obstacles, now_s))
        return plan(state, goal, obstacles, now_s)

    planner.plan = recording
    run_episode(scenario, planner, registry, seed=seed, record=False)
    return ticks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[300, 301, 302])
    args = parser.parse_args()
    registry = navkit.load_plugins().registry
    scenario = load_scenario("corridor", registry)
    times: dict[str, list[int]] = {"enhanced_map": [], "enhanced": []}
    for seed in args.seeds:
        ticks = recorded_ticks(scenario, registry, seed)
        planners = {name: local_planner_for(name, scenario, registry) for name in times}
        for planner in planners.values():
            planner.reset(seed)
        for tick in ticks:
            for name, planner in planners.items():
                start = time.thread_time_ns()
                planner.plan(*tick)
                times[name].append(time.thread_time_ns() - start)
    medians = {name: float(np.median(t)) / 1e6 for name, t in times.items()}
    print(
        f"{len(times['enhanced'])} ticks of the corridor (seeds {', '.join(map(str, args.seeds))}), "
        f"kernel {navkit.kernels.selected_kernel()}: enhanced_map {medians['enhanced_map']:.3f} ms, "
        f"enhanced {medians['enhanced']:.3f} ms, ratio {medians['enhanced_map'] / medians['enhanced']:.2f}"
    )


if __name__ == "__main__":
    main()
