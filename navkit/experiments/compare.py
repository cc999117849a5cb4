"""Paired comparisons: every planner on the same trials (the same seeds, the same obstacle
motion), serial or in a local pool, into a run folder (results.json, trials.csv, figures).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navkit.assembly.composition import load_composition, parse_component_spec
from navkit.assembly.loading import load_plugins
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import NavkitError
from navkit.experiments.pool import run_in_workers, worker_process_setup
from navkit.experiments.progress import Progress, worker_ticks
from navkit.experiments.records import (
    EPISODE_FIELDS,
    contact_csv_cells,
    contact_csv_columns,
)
from navkit.experiments.statistics import INTERVALS, interval_text, pair, summarise
from navkit.io.atomic import atomic_write, atomic_write_text
from navkit.local_planner import LocalPlanner
from navkit.sim.budget import Budget, BudgetExceeded
from navkit.sim.episode import run_episode
from navkit.sim.motion import base_seed, generate_obstacle_motion, trial_seed
from navkit.sim.scenario import Scenario, load_scenario, obstacle_free_time_s


def planner_label(source: str) -> str:
    """The name a planner goes by in tables: the preset name, or a file's stem."""
    return Path(source).stem if source.endswith(".toml") else source


def planner_labels(planner_sources: Sequence[str]) -> tuple[str, ...]:
    """The planners' labels (:func:`planner_label`), in order; a NavkitError if two share one."""
    labels = tuple(planner_label(p) for p in planner_sources)
    if len(set(labels)) != len(labels):
        raise NavkitError(f"two planners share a name: {', '.join(labels)}; give each composition file its own name")
    return labels


def check_comparison(
    scenario_source: str,
    planner_sources: Sequence[str],
    registry: ComponentRegistry,
    sensors: Sequence[str] | None = None,
) -> tuple[Scenario, list[LocalPlanner]]:
    """Everything a comparison needs, built once before any of its files is written: the
    scenario (with ``sensors`` in place of its own, if given) and each planner; a
    NavkitError (a ConfigError naming the file and key) for any part that is wrong."""
    planner_labels(planner_sources)
    scenario = with_sensors(load_scenario(scenario_source, registry), sensors, registry)
    return scenario, [local_planner_for(p, scenario, registry) for p in planner_sources]


def local_planner_for(source: str, scenario: Scenario, registry: ComponentRegistry) -> LocalPlanner:
    """The local planner ``source`` (preset name or TOML path) for ``scenario``'s robot."""
    composition = load_composition(source, registry)
    return LocalPlanner(
        composition, registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry
    )


# --- workers ---------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def with_sensors(scenario: Scenario, sensors: Sequence[str] | None, registry: ComponentRegistry) -> Scenario:
    """The scenario with its sensor chain replaced by ``sensors`` (command-line specs), if given."""
    if not sensors:
        return scenario
    chain = tuple(parse_component_spec(text, "sensor", registry, "--sensor") for text in sensors)
    return dataclasses.replace(scenario, sensors=chain)


def init_trial_worker(
    scenario_source: str,
    planner_sources: Sequence[str],
    load_external: bool | None,
    sensors: Sequence[str] | None = None,
    parent: int | None = None,
    budget: Budget | None = None,
    checked: tuple[ComponentRegistry, Scenario, Sequence[LocalPlanner]] | None = None,
) -> None:
    if parent is not None:  # a worker process
        worker_process_setup()
    if checked is None:
        registry = load_plugins(load_external=load_external).registry
        scenario, planners = check_comparison(scenario_source, planner_sources, registry, sensors)
    else:
        registry, scenario, planners = checked
    _WORKER.update(
        registry=registry,
        scenario=scenario,
        planners=list(zip(planner_labels(planner_sources), planners, strict=True)),
        budget=budget,
        episode_progress=None,
    )


class TrialError(NavkitError):
    """An error inside one trial of a comparison; the message names the trial, its seed and
    the planner (or the obstacle motion) before the error's own message."""


def run_trial(args: tuple[int, int]) -> tuple[int, list[dict[str, Any]]]:
    trial, seed = args
    scenario, registry = _WORKER["scenario"], _WORKER["registry"]
    try:
        motion = generate_obstacle_motion(scenario, registry, seed)
    except NavkitError as exc:
        raise TrialError(f"trial {trial} (seed {seed}), generating the obstacle motion: {exc}") from None
    rows = []
    poster = worker_ticks()  # a pool's worker: its slot on the pool's tick board
    for label, planner in _WORKER["planners"]:
        shown = _WORKER.get("episode_progress") or poster  # (what runs, ticks, the time limit's)
        ticks = (
            None
            if shown is None
            else (lambda done, total, what=f"trial {trial}, {label}", shown=shown: shown(what, done, total))
        )
        try:
            result = run_episode(
                scenario,
                planner,
                registry,
                seed=seed,
                motion=motion,
                planner_name=label,
                record=False,
                progress=ticks,
                budget=_WORKER.get("budget"),
            )
        except BudgetExceeded as exc:  # stops the comparison: the caller says what was saved
            raise BudgetExceeded(f"trial {trial}: {exc}") from None
        except NavkitError as exc:
            # A plain message, so that it crosses from a worker process intact.
            raise TrialError(f"trial {trial} (seed {seed}), planner {label!r}: {exc}") from None
        finally:
            if poster is not None:
                poster.clear()
        rows.append({"planner": label, "trial": trial, "seed": seed, **result.metrics, "_timing": result.timing})
    return trial, rows


# --- the comparison --------------------------------------------------------------------------


@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`: ``results`` (JSON-ready, reproducible), ``timing``
    (wall-clock, not reproducible), and the planners' labels in order."""

    results: dict[str, Any]
    timing: dict[str, Any]
    labels: tuple[str, ...]


def compare(
    scenario_source: str,
    planner_sources: Sequence[str],
    *,
    trials: int,
    seed: int | None = None,
    jobs: int = 1,
    load_external: bool | None = None,
    progress: Callable[[int, int], None] | None = None,
    sensors: Sequence[str] | None = None,
    store: Any = None,
    say: Callable[[str], None] = lambda line: print(line, file=sys.stderr),
    budget: Budget | None = None,
    episode_progress: Callable[[str, int, int], None] | None = None,
    checked: tuple[ComponentRegistry, Scenario, Sequence[LocalPlanner]] | None = None,
) -> Comparison:
    """Run ``trials`` paired trials of every planner on the scenario.

    seed: base seed (default: the scenario's). jobs: worker processes (1 runs in this
    process). progress: called with (done, total) after each trial. sensors: a sensor
    chain (``name:key=value,...`` specs) replacing the scenario's. store: a
    :class:`navkit.experiments.runstore.RunStore`: trials it holds already are not run again, and
    each trial is recorded in it as soon as it finishes (in any order), so an interrupted
    comparison loses at most the trials running when it stopped. The result is the same
    whichever trials came from the store. say: where a lost worker's restart of the pool
    is told (default: standard error). budget: wall-clock budgets of each episode's
    ticks and of each episode (:class:`navkit.sim.budget.Budget`): one exceeded raises
    :class:`navkit.sim.budget.BudgetExceeded` (after the trials finished beside it are
    recorded), naming the trial; it never changes a result. episode_progress: called
    after every tick of the episode running in this process with (which trial and
    planner, ticks run, the time limit's ticks), in this process or, with ``jobs`` > 1, for
    the episode that has run longest in the pool's workers (:meth:`navkit.experiments.progress.Progress.episode`).
    checked: the registry (loaded with ``load_external``) and what :func:`check_comparison`
    built with it for these sources, when the caller built them already (the command line
    does, before its run folder is written); None: built here.

    On KeyboardInterrupt (or any exception) the worker processes are stopped at once, not
    waited for; what finished is in the store.
    """
    if trials < 1:
        raise NavkitError(f"trials must be at least 1, found {trials}")
    if jobs < 1:
        raise NavkitError(f"jobs must be at least 1, found {jobs}")
    labels = planner_labels(planner_sources)
    init_trial_worker(
        scenario_source, planner_sources, load_external, sensors, budget=budget, checked=checked
    )  # validates everything up front
    scenario: Scenario = _WORKER["scenario"]
    t_star_s = obstacle_free_time_s(scenario)
    base = base_seed(scenario, seed, trials)
    by_trial: dict[int, list[dict[str, Any]]] = {}
    if store is not None:
        by_trial.update({t: rows for t, rows in store.finished.items() if 1 <= t <= trials})
    tasks = [(t, trial_seed(base, t)) for t in range(1, trials + 1) if t not in by_trial]

    def finished(trial: int, rows: list[dict[str, Any]]) -> None:
        by_trial[trial] = rows
        if store is not None:
            store.record(trial, rows)
        if progress:
            progress(len(by_trial), trials)

    if progress:  # from the start: the trials saved before this run, and an episode's ticks beside "0/N"
        progress(len(by_trial), trials)
    if jobs == 1 or len(tasks) <= 1:
        _WORKER["episode_progress"] = episode_progress
        try:
            for task in tasks:
                finished(*run_trial(task))
        finally:
            _WORKER["episode_progress"] = None
    elif tasks:
        run_in_workers(
            tasks,
            jobs,
            (scenario_source, list(planner_sources), load_external, list(sensors or []), os.getpid(), budget),
            finished,
            key=lambda task: task[0],
            say=say,
            unit="trials",
            initializer=init_trial_worker,
            run=run_trial,
            on_ticks=episode_progress,
        )

    planners: dict[str, Any] = {}
    timing: dict[str, Any] = {"planners": {}}
    for label, source in zip(labels, planner_sources, strict=True):
        episodes = []
        medians, p95s = [], []
        for t in sorted(by_trial):
            row = next(r for r in by_trial[t] if r["planner"] == label)
            episodes.append(
                {
                    "trial": row["trial"],
                    "seed": row["seed"],
                    **{k: row[k] for k in EPISODE_FIELDS},
                    "contacts": row["contacts"],
                }
            )
            medians.append(row["_timing"]["planning_median_ms"])
            p95s.append(row["_timing"]["planning_p95_ms"])
        planners[label] = {
            "composition": source,
            "episodes": episodes,
            "summary": summarise(episodes, t_star_s=t_star_s),
        }
        timing["planners"][label] = {
            "planning_median_ms": float(np.median(medians)),
            "planning_p95_ms": float(np.median(p95s)),
        }
    paired = {}
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            paired[f"{a}/{b}"] = pair(planners[a]["episodes"], planners[b]["episodes"])
    results = {
        "scenario": scenario.name,
        "scenario_source": str(scenario_source),
        "seed": base,
        "trials": trials,
        "sensors": [spec.label for spec in scenario.sensors],
        "t_star_s": round(t_star_s, 6),
        "planners": planners,
        "paired": paired,
        "intervals": INTERVALS,
    }
    return Comparison(results, timing, labels)


# --- output -----------------------------------------------------------------------------------


def trial_table(comparison: Comparison) -> str:
    """Per-trial arrival time or outcome per planner, in the layout of the paper's Table 2,
    then the summary rows (trials with a contact at fault and at rest under the collisions,
    the mean arrival time over T* under the mean arrival time), the scenario's T* and the
    paired statistics."""
    labels = comparison.labels
    planners = comparison.results["planners"]
    width = max(12, *(len(label) for label in labels))
    lines = ["trial  seed   " + "  ".join(label.rjust(width) for label in labels)]
    for i, first in enumerate(planners[labels[0]]["episodes"]):
        cells = []
        for label in labels:
            e = planners[label]["episodes"][i]
            cells.append((f"{e['arrival_time_s']:.1f}" if e["outcome"] == "goal" else e["outcome"]).rjust(width))
        lines.append(f"{first['trial']:5d}  {first['seed']:<5d}  " + "  ".join(cells))
    lines.append("")
    rows = {
        "success": lambda s: f"{s['successes']}/{comparison.results['trials']}",
        "collisions": lambda s: f"{s['collisions']}/{comparison.results['trials']}",
        "  95% CI [%]": lambda s: f"[{100 * s['ci95_collision_rate'][0]:.0f}, {100 * s['ci95_collision_rate'][1]:.0f}]",
        "  at fault": lambda s: f"{s['collisions_at_fault']}/{comparison.results['trials']}",
        "  at rest": lambda s: f"{s['collisions_at_rest']}/{comparison.results['trials']}",
        "timeouts": lambda s: (
            f"{round(s['timeout_rate'] * comparison.results['trials'])}/{comparison.results['trials']}"
        ),
        "mean arrival [s]": lambda s: "-" if s["mean_arrival_time_s"] is None else f"{s['mean_arrival_time_s']:.1f}",
        "  95% CI [s]": lambda s: interval_text(s["ci95_arrival_time_s"], "{:.1f}") if s["successes"] else "-",
        "mean arrival / T*": lambda s: (
            "-" if s["mean_arrival_over_t_star"] is None else f"{s['mean_arrival_over_t_star']:.3f}"
        ),
    }
    name_width = max(len(name) for name in rows)
    for name, fmt in rows.items():
        lines.append(
            f"{name:<{name_width}}" + "  ".join(fmt(planners[label]["summary"]).rjust(width) for label in labels)
        )
    lines.append(
        f"T* = {comparison.results['t_star_s']:.2f} s: the obstacle-free time "
        "(navkit.sim.scenario.obstacle_free_time_s)"
    )
    for key, p in comparison.results["paired"].items():
        a, b = key.split("/")
        if p["arrival_time_ratio"] is None:
            lines.append(f"paired {key}: no trial finished by both")
            continue
        ci_text = interval_text(p["ci95_arrival_time_ratio"], "{:.3f}")
        lines.append(
            f"paired {key}: both reached the goal in {p['both_succeeded']} trials; mean arrival there "
            f"{p['mean_arrival_time_s'][0]:.1f} s vs {p['mean_arrival_time_s'][1]:.1f} s; {b}/{a} time ratio "
            f"(geometric mean) {p['arrival_time_ratio']:.3f}, 95% CI {ci_text}"
        )
    return "\n".join(lines)


def write_comparison(comparison: Comparison, out: Path) -> list[Path]:
    """Write results.json, timing.json and trials.csv into ``out``, each atomically (a
    temporary file renamed into place: :func:`navkit.io.atomic.atomic_write`); return their
    paths."""

    out.mkdir(parents=True, exist_ok=True)
    results = atomic_write_text(out / "results.json", json.dumps(comparison.results, indent=2, sort_keys=False) + "\n")
    timing = atomic_write_text(out / "timing.json", json.dumps(comparison.timing, indent=2) + "\n")

    def table(path: Path) -> None:
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["trial", "seed", "planner", *EPISODE_FIELDS, *contact_csv_columns()])
            for label in comparison.labels:
                for e in comparison.results["planners"][label]["episodes"]:
                    writer.writerow(
                        [
                            e["trial"],
                            e["seed"],
                            label,
                            *("" if e[k] is None else e[k] for k in EPISODE_FIELDS),
                            *contact_csv_cells(e["contacts"]),
                        ]
                    )

    return [results, timing, atomic_write(out / "trials.csv", table)]


#: Every file ``navkit compare`` writes into its folder besides run.json and trials.jsonl
#: (glob patterns): what a clean start removes.
COMPARE_OUTPUTS = ("results.json", "timing.json", "trials.csv", "trials.png", "trajectories_trial*.png")


def progress_bar(stream: Any = sys.stderr, unit: str = "trials") -> Callable[[int, int], None]:
    """A progress callback (:class:`navkit.experiments.progress.Progress`): a redrawn bar with the rate
    and the time left on a terminal, a line every few seconds otherwise."""

    return Progress(unit, stream)
