"""Paired comparisons of planners over seeded trials (the paper's method, Sec. 4.3).

A trial's seed generates its obstacle trajectories once; every planner of the comparison
then replays exactly that motion. Trial ``i`` (1-based) of a comparison with base seed
``S`` has seed ``S + i - 1``, so ``navkit run SCENARIO --seed S+i-1`` replays it alone.
Results other than wall-clock timings are identical for one seed and configuration.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from navkit.budget import Budget, BudgetExceeded
from navkit.composition import load_composition, parse_component_spec
from navkit.errors import NavkitError
from navkit.local_planner import LocalPlanner
from navkit.plugin_manager import load_plugins
from navkit.progress import worker_ticks
from navkit.registry import ComponentRegistry
from navkit.scenario import Scenario, load_scenario, obstacle_free_time_s
from navkit.simulation import STATIONARY_BELOW_M_S, EpisodeResult, base_seed, contact_fault, generate_obstacle_motion, run_episode, trial_seed

EPISODE_FIELDS = (
    "outcome", "arrival_time_s", "path_length_m", "min_clearance_m", "collisions", "collisions_at_fault", "collisions_at_rest",
    "time_near_s", "mean_abs_angular_acceleration", "ticks", "braking_ticks", "fallback_ticks", "time_no_admissible_s", "time_stationary_s",
    "time_stationary_admissible_s", "left_arena_s",
)
"""The scalar fields of an episode, in the order of results.json and trials.csv; an episode
also carries ``contacts``, one record per contact (:data:`CONTACT_FIELDS`)."""

CONTACT_FIELDS = (
    "time_s", "obstacle_id", "robot_speed_m_s", "braking", "fallback", "ticks_without_admissible",
    "robot_closing_m_s", "obstacle_closing_m_s", "closed_by", "bearing_rad", "since_heading_change_s", "fault",
)
"""The keys of a contact record (docs/formats.md); ``fault`` is one of :data:`navkit.simulation.FAULTS`."""

RECENT_HEADING_CHANGE_S = 0.5
"""A contact follows a recent change of the obstacle's course if ``since_heading_change_s`` is at most this [s]."""


def contact_csv_columns() -> tuple[str, ...]:
    """trials.csv's columns for an episode's first contact: ``contact_`` and the contact field,
    the bearing in degrees (``contact_bearing_deg``)."""
    return tuple("contact_bearing_deg" if k == "bearing_rad" else f"contact_{k}" for k in CONTACT_FIELDS)


def first_contact_columns(contacts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The first contact's fields under their table columns (:func:`contact_csv_columns`),
    the bearing in degrees rounded to 6 decimals; every value None without a contact."""
    first = contacts[0] if contacts else None
    columns = {}
    for k, column in zip(CONTACT_FIELDS, contact_csv_columns()):
        value = None if first is None else first[k]
        if k == "bearing_rad" and value is not None:
            value = round(math.degrees(value), 6)
        columns[column] = value
    return columns


def _contact_csv_cells(contacts: Sequence[dict[str, Any]]) -> list[Any]:
    return ["" if value is None else value for value in first_contact_columns(contacts).values()]


def bearing_sector(bearing_rad: float) -> str:
    """``"front"`` for |bearing| <= 45 deg, ``"side"`` up to 135 deg, ``"rear"`` beyond."""
    b = abs(math.degrees(bearing_rad))
    return "front" if b <= 45.0 else "side" if b <= 135.0 else "rear"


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
    scenario_source: str, planner_sources: Sequence[str], registry: ComponentRegistry, sensors: Sequence[str] | None = None,
) -> tuple[Scenario, list[LocalPlanner]]:
    """Everything a comparison needs, built once before any of its files is written: the
    scenario (with ``sensors`` in place of its own, if given) and each planner; a
    NavkitError (a ConfigError naming the file and key) for any part that is wrong."""
    planner_labels(planner_sources)
    scenario = with_sensors(load_scenario(scenario_source, registry), sensors, registry)
    return scenario, [build_planner(p, scenario, registry) for p in planner_sources]


def build_planner(source: str, scenario: Scenario, registry: ComponentRegistry) -> LocalPlanner:
    """The local planner ``source`` (preset name or TOML path) for ``scenario``'s robot."""
    composition = load_composition(source, registry)
    return LocalPlanner(composition, registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry)


# --- workers ---------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def with_sensors(scenario: Scenario, sensors: Sequence[str] | None, registry: ComponentRegistry) -> Scenario:
    """The scenario with its sensor chain replaced by ``sensors`` (command-line specs), if given."""
    if not sensors:
        return scenario
    chain = tuple(parse_component_spec(text, "sensor", registry, "--sensor") for text in sensors)
    return dataclasses.replace(scenario, sensors=chain)


def _exit_when_orphaned(parent: int, period_s: float = 0.5) -> None:
    """In a worker process: exit at once when the process that started it has gone (a
    parent killed with SIGKILL cannot tell its workers), so no worker waits forever for
    work that will never come."""
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(period_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="navkit-orphan-watch", daemon=True).start()


def worker_process_setup() -> None:
    """In a worker process of a local pool: leave SIGINT to the parent (Ctrl-C reaches the
    whole process group; the parent stops the workers), end at once on SIGTERM, and exit
    when the parent has gone."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited through fork: just end
    # The process that started this worker: the run itself when forked, a fork server
    # otherwise (which ends with the run). Either way, gone means stop.
    _exit_when_orphaned(os.getppid())


def _worker_init(
    scenario_source: str, planner_sources: Sequence[str], load_external: bool | None, sensors: Sequence[str] | None = None,
    parent: int | None = None, budget: Budget | None = None,
    checked: tuple[ComponentRegistry, Scenario, Sequence[LocalPlanner]] | None = None,
) -> None:
    if parent is not None:  # a worker process
        worker_process_setup()
    if checked is None:
        registry = load_plugins(load_external=load_external).registry
        scenario, planners = check_comparison(scenario_source, planner_sources, registry, sensors)
    else:
        registry, scenario, planners = checked
    _WORKER.update(registry=registry, scenario=scenario, planners=list(zip(planner_labels(planner_sources), planners)),
                   budget=budget, episode_progress=None)


class TrialError(NavkitError):
    """An error inside one trial of a comparison; the message names the trial, its seed and
    the planner (or the obstacle motion) before the error's own message."""


def _run_trial(args: tuple[int, int]) -> tuple[int, list[dict[str, Any]]]:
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
        ticks = None if shown is None else (lambda done, total, what=f"trial {trial}, {label}": shown(what, done, total))
        try:
            result = run_episode(scenario, planner, registry, seed=seed, motion=motion, planner_name=label, record=False,
                                 progress=ticks, budget=_WORKER.get("budget"))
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
    :class:`navkit.runstore.RunStore`: trials it holds already are not run again, and
    each trial is recorded in it as soon as it finishes (in any order), so an interrupted
    comparison loses at most the trials running when it stopped. The result is the same
    whichever trials came from the store. say: where a lost worker's restart of the pool
    is told (default: standard error). budget: wall-clock budgets of each episode's
    ticks and of each episode (:class:`navkit.budget.Budget`): one exceeded raises
    :class:`navkit.budget.BudgetExceeded` (after the trials finished beside it are
    recorded), naming the trial; it never changes a result. episode_progress: called
    after every tick of the episode running in this process with (which trial and
    planner, ticks run, the time limit's ticks), in this process or, with ``jobs`` > 1, for
    the episode that has run longest in the pool's workers (:meth:`navkit.progress.Progress.episode`).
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
    _worker_init(scenario_source, planner_sources, load_external, sensors, budget=budget, checked=checked)  # validates everything up front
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

    if progress:  # from the start: the first trial counts in the rate, and an episode's ticks show beside "0/N"
        progress(len(by_trial), trials)
    if jobs == 1 or len(tasks) <= 1:
        _WORKER["episode_progress"] = episode_progress
        try:
            for task in tasks:
                finished(*_run_trial(task))
        finally:
            _WORKER["episode_progress"] = None
    elif tasks:
        run_in_workers(tasks, jobs, (scenario_source, list(planner_sources), load_external, list(sensors or []), os.getpid(), budget),
                       finished, key=lambda task: task[0], say=say, unit="trials", on_ticks=episode_progress)

    planners: dict[str, Any] = {}
    timing: dict[str, Any] = {"planners": {}}
    for label, source in zip(labels, planner_sources):
        episodes = []
        medians, p95s = [], []
        for t in sorted(by_trial):
            row = next(r for r in by_trial[t] if r["planner"] == label)
            episodes.append({"trial": row["trial"], "seed": row["seed"], **{k: row[k] for k in EPISODE_FIELDS}, "contacts": row["contacts"]})
            medians.append(row["_timing"]["planning_median_ms"])
            p95s.append(row["_timing"]["planning_p95_ms"])
        planners[label] = {"composition": source, "episodes": episodes, "summary": summarise(episodes, t_star_s=t_star_s)}
        timing["planners"][label] = {
            "planning_median_ms": float(np.median(medians)), "planning_p95_ms": float(np.median(p95s)),
        }
    paired = {}
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            paired[f"{a}/{b}"] = pair(planners[a]["episodes"], planners[b]["episodes"])
    results = {
        "scenario": scenario.name, "scenario_source": str(scenario_source), "seed": base, "trials": trials,
        "sensors": [spec.label for spec in scenario.sensors], "t_star_s": round(t_star_s, 6),
        "planners": planners, "paired": paired,
    }
    return Comparison(results, timing, labels)


class WorkerLost(NavkitError):
    """A worker process of the local pool ended without a result, more times than the pool
    is restarted."""


#: How many times a local pool whose worker process ended without a result (killed, out
#: of memory) is started again for the units left, before the run stops.
POOL_RESTARTS = 2


def run_in_workers(
    tasks: Sequence[Any], jobs: int, initargs: tuple, finished: Callable[[int, list], None], *,
    key: Callable[[Any], int], say: Callable[[str], None], unit: str,
    initializer: Callable[..., None] | None = None, run: Callable[[Any], tuple[int, list]] | None = None,
    restarts: int = POOL_RESTARTS, on_ticks: Callable[[str, int, int], None] | None = None,
) -> None:
    """:func:`_run_in_pool`, started again for the tasks left (``key(task)``: the unit
    number ``run`` returns for it) when a worker process ends without a result, at most
    ``restarts`` times, each said through ``say`` (``unit``: "trials", "episodes").
    Raises :class:`WorkerLost` after that; what finished has been handed on. on_ticks:
    called while the pool runs with (what, ticks run, the time limit's ticks) of the
    episode that has run longest in a worker (:class:`navkit.progress.TickBoard`), as
    :meth:`navkit.progress.Progress.episode` is."""
    from concurrent.futures.process import BrokenProcessPool

    from navkit.progress import TickBoard

    board = None if on_ticks is None else TickBoard(jobs)

    done: set[int] = set()

    def record(number: int, rows: list) -> None:
        done.add(number)
        finished(number, rows)

    remaining = list(tasks)
    for attempt in range(restarts + 1):
        if board is not None:
            board.clear()  # no slot of a worker that has gone is shown
        try:
            _run_in_pool(remaining, jobs, initargs, record, initializer=initializer, run=run, board=board, on_ticks=on_ticks)
            return
        except BrokenProcessPool:
            remaining = [t for t in remaining if key(t) not in done]
            if attempt == restarts:
                raise WorkerLost(
                    f"a worker process ended without a result {restarts + 1} times (killed, or out of memory?)"
                ) from None
            left = f"{len(remaining)} {unit if len(remaining) != 1 else unit.removesuffix('s')}"
            say(f"a worker process ended without a result (killed, or out of memory?); restarting the pool for the "
                f"{left} left ({attempt + 1} of {restarts} restarts)")


def board_worker_init(board: Any, initializer: Callable[..., None], *initargs: Any) -> None:
    """A pool's worker starting: claim a slot of the pool's tick board
    (:func:`navkit.progress.set_worker_board`), then ``initializer(*initargs)``."""
    from navkit.progress import set_worker_board

    set_worker_board(board)
    initializer(*initargs)


#: Seconds between two looks at the tick board while a pool runs.
BOARD_EVERY_S = 0.5


def _run_in_pool(
    tasks: Sequence[Any], jobs: int, initargs: tuple, finished: Callable[[int, list], None], *,
    initializer: Callable[..., None] | None = None, run: Callable[[Any], tuple[int, list]] | None = None,
    board: Any = None, on_ticks: Callable[[str, int, int], None] | None = None,
) -> None:
    """Run ``tasks`` in ``jobs`` worker processes, handing each result to ``finished`` as it
    completes. ``run(task)`` returns (key, rows); ``initializer(*initargs)`` prepares each
    worker (default: a comparison's trials, :func:`_run_trial` after :func:`_worker_init`).
    board: a :class:`navkit.progress.TickBoard` the workers post their ticks on, read
    every :data:`BOARD_EVERY_S` seconds into ``on_ticks``. On any exception,
    KeyboardInterrupt included, the workers are terminated rather than waited for, and the
    exception goes on, after every result that finished beside it has been handed on."""
    from concurrent.futures import FIRST_COMPLETED, wait

    initializer = _worker_init if initializer is None else initializer
    run = _run_trial if run is None else run
    if board is not None:
        initializer, initargs = board_worker_init, (board, initializer, *initargs)
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=initializer, initargs=initargs)
    try:
        pending = {pool.submit(run, task) for task in tasks}
        while pending:
            done, pending = wait(pending, timeout=None if board is None else BOARD_EVERY_S, return_when=FIRST_COMPLETED)
            if board is not None and on_ticks is not None and (running := board.longest()) is not None:
                on_ticks(*running)
            # Record every trial that finished before raising any error among them.
            failed = [f for f in done if f.exception() is not None]
            for future in sorted((f for f in done if f.exception() is None), key=lambda f: f.result()[0]):
                finished(*future.result())
            if failed:
                raise failed[0].exception()
    except BaseException:
        # Terminate the workers first: shutting the pool down under them would make them
        # fail reading their queue, each with a traceback.
        workers = list(getattr(pool, "_processes", {}).values())
        for process in workers:
            process.terminate()
        for process in workers:
            process.join(timeout=5)
        # Then wait for the pool's manager thread, which ends once it sees its workers gone:
        # left running, it raced the interpreter's exit and could print "OSError: [Errno 9]
        # Bad file descriptor" after the run's last line.
        pool.shutdown(wait=not any(p.is_alive() for p in workers), cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _ci95(values: Sequence[float]) -> list[float] | None:
    if len(values) < 2:
        return None
    a = np.asarray(values, dtype=float)
    half = float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a)))
    return [round(float(a.mean()) - half, 6), round(float(a.mean()) + half, 6)]


def _mean_or_none(values: Sequence[float]) -> float | None:
    return round(float(np.mean(values)), 6) if values else None


def clopper_pearson(k: int, n: int) -> list[float]:
    """Exact (Clopper-Pearson) 95% confidence interval of a rate of k events in n trials."""
    low = 0.0 if k == 0 else float(stats.beta.ppf(0.025, k, n - k + 1))
    high = 1.0 if k == n else float(stats.beta.ppf(0.975, k + 1, n - k))
    return [round(low, 6), round(high, 6)]


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> list[float]:
    """Wilson score interval [low, high] of a rate of k events in n trials (n >= 1), 95% with
    the default z (the normal distribution's 97.5th percentile): with p = k / n,
    (p + z^2 / (2 n) -+ z sqrt(p (1 - p) / n + z^2 / (4 n^2))) / (1 + z^2 / n), rounded to 6
    decimals as :func:`clopper_pearson`."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: expected 0 <= k <= n and n >= 1, found k = {k}, n = {n}")
    p = k / n
    scale = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / scale
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / scale
    # Within [0, 1] exactly, but for the last bit at k = 0 or k = n (never a "-0.0").
    return [round(max(0.0, centre - half), 6), round(min(1.0, centre + half), 6)]


def fault_of(contact: Mapping[str, Any]) -> str:
    """A contact record's fault class: its ``fault``, or, for a record saved before navkit
    recorded one, :func:`navkit.simulation.contact_fault` of its recorded speeds (the same rule)."""
    fault = contact.get("fault")
    return fault if fault is not None else contact_fault(contact["robot_speed_m_s"], contact["robot_closing_m_s"])


def summarise_contacts(contacts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """How a set of contacts came about (the ``contacts`` block of a summary, docs/formats.md)."""
    runs = [c["ticks_without_admissible"] for c in contacts]
    sectors = [bearing_sector(c["bearing_rad"]) for c in contacts]
    return {
        "count": len(contacts),
        "at_standstill": sum(abs(c["robot_speed_m_s"]) < STATIONARY_BELOW_M_S for c in contacts),
        "braking": sum(bool(c["braking"]) for c in contacts),
        "under_fallback": sum(c["fallback"] != "" for c in contacts),
        "median_ticks_without_admissible": float(np.median(runs)) if runs else None,
        "closed_by": {who: sum(c["closed_by"] == who for c in contacts) for who in ("obstacle", "robot")},
        "bearing_sector": {sector: sectors.count(sector) for sector in ("front", "side", "rear")},
        "heading_change_within_0_5_s": sum(
            c["since_heading_change_s"] is not None and c["since_heading_change_s"] <= RECENT_HEADING_CHANGE_S for c in contacts
        ),
    }


def summarise(episodes: Sequence[dict[str, Any]], *, t_star_s: float | None = None) -> dict[str, Any]:
    """Rates of each outcome (the collision rate with its exact and its Wilson 95% interval),
    the rates of trials with a contact at fault and at rest (each contact's ``fault``) with
    their Wilson intervals, and the mean arrival time over successful trials with its 95%
    confidence interval (Student's t; null with fewer than two successes); with ``t_star_s``,
    the scenario's obstacle-free time T* [s] (:func:`navkit.scenario.obstacle_free_time_s`),
    the mean over successful trials of arrival_time_s / T* with its Student's t interval
    (all three null without ``t_star_s``, the ratios null without a success or with T* = 0);
    the mean times with nothing admissible and stationary, and how every contact of the
    episodes came about. docs/formats.md defines each key."""
    n = len(episodes)
    arrivals = [e["arrival_time_s"] for e in episodes if e["outcome"] == "goal"]
    collided = sum(e["outcome"] == "collision" for e in episodes)
    at_fault = sum(any(fault_of(c) == "at_fault" for c in e["contacts"]) for e in episodes)
    at_rest = sum(any(fault_of(c) == "at_rest" for c in e["contacts"]) for e in episodes)
    over_t_star = [a / t_star_s for a in arrivals] if t_star_s else []
    return {
        "success_rate": round(sum(e["outcome"] == "goal" for e in episodes) / n, 6),
        "collision_rate": round(collided / n, 6),
        "ci95_collision_rate": clopper_pearson(collided, n),
        "ci95_collision_rate_wilson": wilson_interval(collided, n),
        "at_fault_rate": round(at_fault / n, 6),
        "ci95_at_fault_rate_wilson": wilson_interval(at_fault, n),
        "at_rest_rate": round(at_rest / n, 6),
        "ci95_at_rest_rate_wilson": wilson_interval(at_rest, n),
        "timeout_rate": round(sum(e["outcome"] == "timeout" for e in episodes) / n, 6),
        "collisions": sum(e["outcome"] == "collision" for e in episodes),
        "collisions_at_fault": at_fault,
        "collisions_at_rest": at_rest,
        "successes": len(arrivals),
        "mean_arrival_time_s": round(float(np.mean(arrivals)), 6) if arrivals else None,
        "ci95_arrival_time_s": _ci95(arrivals),
        "t_star_s": None if t_star_s is None else round(t_star_s, 6),
        "mean_arrival_over_t_star": _mean_or_none(over_t_star),
        "ci95_arrival_over_t_star": _ci95(over_t_star),
        "mean_min_clearance_m": _mean_or_none([e["min_clearance_m"] for e in episodes if e["min_clearance_m"] is not None]),
        "mean_time_no_admissible_s": _mean_or_none([e["time_no_admissible_s"] for e in episodes]),
        "mean_time_stationary_s": _mean_or_none([e["time_stationary_s"] for e in episodes]),
        "mean_time_stationary_admissible_s": _mean_or_none([e["time_stationary_admissible_s"] for e in episodes]),
        "contacts": summarise_contacts([c for e in episodes for c in e["contacts"]]),
    }


def pair(a: Sequence[dict[str, Any]], b: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Paired statistics over the trials both planners finished: how many, each one's mean
    arrival time there, and the mean of the per-trial ratios b / a with its 95% CI."""
    both = [(x["arrival_time_s"], y["arrival_time_s"]) for x, y in zip(a, b) if x["outcome"] == "goal" and y["outcome"] == "goal"]
    ratios = [y / x for x, y in both if x > 0]
    return {
        "both_succeeded": len(both),
        "mean_arrival_time_s": [round(float(np.mean([x for x, _ in both])), 6), round(float(np.mean([y for _, y in both])), 6)] if both else None,
        "arrival_time_ratio": round(float(np.mean(ratios)), 6) if ratios else None,
        "ci95_arrival_time_ratio": _ci95(ratios),
        "only_first_collided": sum(x["outcome"] == "collision" and y["outcome"] != "collision" for x, y in zip(a, b)),
        "only_second_collided": sum(y["outcome"] == "collision" and x["outcome"] != "collision" for x, y in zip(a, b)),
    }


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
        "  95% CI [%]": lambda s: f"{100 * s['ci95_collision_rate'][0]:.0f}-{100 * s['ci95_collision_rate'][1]:.0f}",
        "  at fault": lambda s: f"{s['collisions_at_fault']}/{comparison.results['trials']}",
        "  at rest": lambda s: f"{s['collisions_at_rest']}/{comparison.results['trials']}",
        "timeouts": lambda s: f"{round(s['timeout_rate'] * comparison.results['trials'])}/{comparison.results['trials']}",
        "mean arrival [s]": lambda s: "-" if s["mean_arrival_time_s"] is None else f"{s['mean_arrival_time_s']:.1f}",
        "  95% CI [s]": lambda s: "-" if s["ci95_arrival_time_s"] is None else f"{s['ci95_arrival_time_s'][0]:.1f}-{s['ci95_arrival_time_s'][1]:.1f}",
        "mean arrival / T*": lambda s: "-" if s["mean_arrival_over_t_star"] is None else f"{s['mean_arrival_over_t_star']:.3f}",
    }
    name_width = max(len(name) for name in rows)
    for name, fmt in rows.items():
        lines.append(f"{name:<{name_width}}" + "  ".join(fmt(planners[label]["summary"]).rjust(width) for label in labels))
    lines.append(f"T* = {comparison.results['t_star_s']:.2f} s: the obstacle-free time (navkit.scenario.obstacle_free_time_s)")
    for key, p in comparison.results["paired"].items():
        a, b = key.split("/")
        if p["arrival_time_ratio"] is None:
            lines.append(f"paired {key}: no trial finished by both")
            continue
        ci = p["ci95_arrival_time_ratio"]
        ci_text = f" (95% CI {ci[0]:.3f}-{ci[1]:.3f})" if ci else ""
        lines.append(
            f"paired {key}: both reached the goal in {p['both_succeeded']} trials; mean arrival there "
            f"{p['mean_arrival_time_s'][0]:.1f} s vs {p['mean_arrival_time_s'][1]:.1f} s; {b}/{a} time ratio {p['arrival_time_ratio']:.3f}{ci_text}"
        )
    return "\n".join(lines)


def write_comparison(comparison: Comparison, out: Path) -> list[Path]:
    """Write results.json, timing.json and trials.csv into ``out``, each atomically (a
    temporary file renamed into place: :func:`navkit.runstore.atomic_write`); return their
    paths."""
    from navkit.runstore import atomic_write, atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    results = atomic_write_text(out / "results.json", json.dumps(comparison.results, indent=2, sort_keys=False) + "\n")
    timing = atomic_write_text(out / "timing.json", json.dumps(comparison.timing, indent=2) + "\n")

    def table(path: Path) -> None:
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["trial", "seed", "planner", *EPISODE_FIELDS, *contact_csv_columns()])
            for label in comparison.labels:
                for e in comparison.results["planners"][label]["episodes"]:
                    writer.writerow([
                        e["trial"], e["seed"], label, *("" if e[k] is None else e[k] for k in EPISODE_FIELDS), *_contact_csv_cells(e["contacts"]),
                    ])

    return [results, timing, atomic_write(out / "trials.csv", table)]


#: Every file ``navkit compare`` writes into its folder besides run.json and trials.jsonl
#: (glob patterns): what a clean start removes.
COMPARE_OUTPUTS = ("results.json", "timing.json", "trials.csv", "trials.png", "trajectories_trial*.png")


def progress_bar(stream: Any = sys.stderr, unit: str = "trials") -> Callable[[int, int], None]:
    """A progress callback (:class:`navkit.progress.Progress`): a redrawn bar with the rate
    and the time left on a terminal, a line every few seconds otherwise."""
    from navkit.progress import Progress

    return Progress(unit, stream)


def default_jobs() -> int:
    return max(1, (os.cpu_count() or 1))


def contact_sentence(contact: Mapping[str, Any]) -> str:
    """One contact record (docs/formats.md, ``contacts``) in words: when, with what, and how
    fast: ``"collision with obstacle 3 at 12.43 s (robot at 0.80 m/s, obstacle closing at
    1.02 m/s)"``."""
    def speed(value: float) -> str:
        return f"{0.0 if abs(value) < 0.005 else value:.2f} m/s"  # never "-0.00"

    what = "static geometry" if contact.get("obstacle_id") is None else f"obstacle {contact['obstacle_id']}"
    closing = "" if contact.get("obstacle_id") is None else f", obstacle closing at {speed(contact['obstacle_closing_m_s'])}"
    return f"collision with {what} at {contact['time_s']:.2f} s (robot at {speed(contact['robot_speed_m_s'])}{closing})"


def episode_document(scenario: Scenario, scenario_source: str, label: str, source: str, seed: int, result: EpisodeResult) -> dict[str, Any]:
    """The reproducible part of one episode, for episode.json (sources as the user gave them,
    so that the file does not depend on where the checkout lies)."""
    return {
        "scenario": scenario.name, "scenario_source": str(scenario_source), "planner": label, "composition": source,
        "seed": seed, "sensors": [spec.label for spec in scenario.sensors], **result.metrics,
    }
