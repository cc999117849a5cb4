"""A sweep's episodes as tasks: their keys and proofs, and one episode run in a worker,
with the worker's caches of registry, scenarios, planners and motion.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navkit import kernels
from navkit.assembly.composition import composition_from_table
from navkit.assembly.loading import load_plugins
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import NavkitError
from navkit.experiments.pool import worker_process_setup
from navkit.experiments.progress import worker_ticks
from navkit.experiments.records import EPISODE_FIELDS
from navkit.experiments.runstore import task_digest
from navkit.experiments.sweep.spec import Point, ResolvedPoint, SweepSpec, table_digest
from navkit.local_planner import LocalPlanner
from navkit.sim.budget import BudgetExceeded
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion, trial_seed
from navkit.sim.scenario import scenario_from_table

#: What a task's digest covers: the proof each line of episodes.jsonl carries of its episode
#: (its number, point, trial, seed and planner, with the digest of the run's whole identity,
#: which holds the spec and the digests of every file and plugin it reads: :func:`episode_proofs`).
TASK_PROOF = ("episode", "point", "trial", "seed", "planner")


# --- episodes ---------------------------------------------------------------------------------


def episode_keys(points: int, trials: int, seed: int, planners: Sequence[str]) -> list[dict[str, Any]]:
    """What numbers a sweep's episodes: point by point (0 to ``points`` - 1), trial by trial
    (1 to ``trials``, trial t with seed :func:`navkit.sim.motion.trial_seed` (seed, t)),
    planner by planner (their labels, in the spec's order): one dict of :data:`TASK_PROOF`
    per episode, in episode order."""

    combos = itertools.product(range(points), range(1, trials + 1), planners)
    return [
        {"episode": e, "point": p, "trial": t, "seed": trial_seed(seed, t), "planner": label}
        for e, (p, t, label) in enumerate(combos)
    ]


def episode_proofs(keys: Sequence[Mapping[str, Any]], run: str) -> dict[int, str]:
    """{episode: the task digest its line of episodes.jsonl carries}: its
    :data:`TASK_PROOF` (:func:`episode_keys`) and ``run``, the digest of the run's whole
    identity (:func:`navkit.experiments.runstore.run_digest`)."""

    return {k["episode"]: task_digest({**{name: k[name] for name in TASK_PROOF}, "run": run}) for k in keys}


def episode_tasks(
    spec: SweepSpec, resolved: Sequence[ResolvedPoint], load_external: bool | None
) -> list[dict[str, Any]]:
    """One task per episode, numbered point by point, trial by trial, planner by planner
    (:func:`episode_keys`). A task holds everything a worker needs (the tables, not their
    files), so it runs the same in a local process and on a cluster's worker."""
    tasks = []
    labels = [p.label for p in spec.planners]
    keyed: dict[int, tuple[str, dict[str, tuple[str, str, Mapping[str, Any]]]]] = {}
    for key in episode_keys(len(resolved), spec.trials, spec.seed, labels):
        rp = resolved[key["point"]]
        if key["point"] not in keyed:
            scenario_key = table_digest(rp.scenario_table)
            keyed[key["point"]] = (
                scenario_key,
                {
                    planner.label: (scenario_key + table_digest(table), path, table)
                    for planner, path, table in rp.compositions
                },
            )
        scenario_key, by_label = keyed[key["point"]]
        planner_key, path, table = by_label[key["planner"]]
        tasks.append(
            {
                **key,
                "composition_source": path,
                "composition": table,
                "scenario_source": rp.scenario_path,
                "scenario": rp.scenario_table,
                "load_external": load_external,
                "scenario_key": scenario_key,
                "planner_key": planner_key,  # what a worker caches them under
            }
        )
    return tasks


_CACHE_SIZE = 32
_WORKER: dict[str, Any] = {
    "registry": None,
    "load_external": "unset",
    "scenarios": OrderedDict(),
    "planners": OrderedDict(),
    "motion": OrderedDict(),
}


def _cached(cache: OrderedDict, key: str, make: Callable[[], Any]) -> Any:
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = cache[key] = make()
    while len(cache) > _CACHE_SIZE:
        cache.popitem(last=False)
    return value


def _adopt_registry(registry: ComponentRegistry, load_external: bool | None) -> None:
    """Run this process's episodes against ``registry`` (loaded with ``load_external``);
    what was cached for another registry is dropped."""
    if _WORKER["registry"] is not registry or _WORKER["load_external"] != load_external:
        _WORKER["registry"], _WORKER["load_external"] = registry, load_external
        for name in ("scenarios", "planners", "motion"):
            _WORKER[name].clear()


def _worker_registry(load_external: bool | None) -> Any:
    """This process's registry, loaded once (or inherited through fork)."""

    if _WORKER["registry"] is None or _WORKER["load_external"] != load_external:
        _adopt_registry(load_plugins(load_external=load_external).registry, load_external)
    return _WORKER["registry"]


def motion_digest(motion: Any) -> str:
    """sha256 of a trial's obstacle motion (ids, radii, instants, positions): equal digests,
    the same motion to the bit."""

    h = hashlib.sha256()
    for array in (motion.ids, motion.radii, motion.times_s, motion.positions):
        a = np.ascontiguousarray(array)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def run_episode_task(
    task: Mapping[str, Any],
    registry: ComponentRegistry | None = None,
    *,
    budget: Any = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> tuple[int, list[dict[str, Any]]]:
    """Run one episode (a task of :func:`episode_tasks`) in this process. Returns (episode,
    [result]) where result holds the metrics, the motion's digest and ``error`` (""; or, if
    any part of the episode raised, the message, with every metric null). Wall-clock
    timings go under ``_timing``. registry: the one to use (default: this process's own,
    loaded once with the task's ``load_external``). budget: the episode's wall-clock
    budgets (:class:`navkit.sim.budget.Budget`): one exceeded is no error row but raises
    :class:`navkit.sim.budget.BudgetExceeded` naming the episode, which stops the sweep (how
    long an episode takes is the machine's, not the episode's). progress: called after
    every tick with (which episode, ticks run, the time limit's ticks)."""

    result: dict[str, Any] = {"motion_sha256": "", "error": ""}
    try:
        if registry is not None:
            _adopt_registry(registry, task["load_external"])
        else:
            registry = _worker_registry(task["load_external"])
        source, skey = task["scenario_source"], task["scenario_key"]
        scenario = _cached(
            _WORKER["scenarios"],
            skey,
            lambda: scenario_from_table(task["scenario"], registry, source=source, default_name=Path(source).stem),
        )

        def make_planner() -> Any:
            composition = composition_from_table(
                task["composition"], registry, source=task["composition_source"], name=task["planner"]
            )
            return LocalPlanner(
                composition, registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry
            )

        planner = _cached(_WORKER["planners"], task["planner_key"], make_planner)

        def make_motion() -> tuple[Any, str]:
            motion = generate_obstacle_motion(scenario, registry, task["seed"])
            return motion, motion_digest(motion)

        motion, result["motion_sha256"] = _cached(_WORKER["motion"], f"{skey}:{task['seed']}", make_motion)
        what = (
            f"episode {task['episode']} (point {task['point']}, trial {task['trial']}, seed {task['seed']}, "
            f"{task['planner']})"
        )
        poster = worker_ticks() if progress is None else None  # a pool's worker: its slot on the pool's tick board
        shown = progress or poster
        ticks = None if shown is None else (lambda done, total: shown(what, done, total))
        try:
            episode = run_episode(
                scenario,
                planner,
                registry,
                seed=task["seed"],
                motion=motion,
                planner_name=task["planner"],
                record=False,
                progress=ticks,
                budget=budget,
            )
        except BudgetExceeded as exc:
            _WORKER["planners"].clear()  # a planner stopped mid-episode is not reused
            raise BudgetExceeded(
                f"episode {task['episode']} (point {task['point']}, trial {task['trial']}): {exc}"
            ) from None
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


def prepare_for_fork(registry: ComponentRegistry, load_external: bool | None) -> None:
    """Before a local pool is forked: load the plugins (or take the caller's registry) and
    the kernel in this process, so that each forked worker inherits them rather than
    spending a second and a half loading them again. Workers started another way (spawn,
    forkserver) load their own."""

    if registry is None:
        _worker_registry(load_external)
    else:
        _adopt_registry(registry, load_external)
    kernels.warm_up()


def sweep_worker_init(load_external: bool | None) -> None:

    worker_process_setup()
    _worker_registry(load_external)


# --- rows and tables --------------------------------------------------------------------------


def episode_row(
    task: Mapping[str, Any], point: Point, axis_values: Mapping[str, Any], result: Mapping[str, Any]
) -> dict[str, Any]:
    """The row of one episode (docs/formats.md, "Sweep folders"): what it was, every axis's
    value in effect, the metrics (null where it failed) and ``error``."""

    row: dict[str, Any] = {
        "episode": task["episode"],
        "point": point.index,
        "axis": point.axis,
        "value": None if point.value is None else json.dumps(point.value),
        "planner": task["planner"],
        "trial": task["trial"],
        "seed": task["seed"],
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
