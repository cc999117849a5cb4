"""Running a sweep: its identity, its run folder, and its episodes on a local pool or a
Dask cluster, resumable.
"""

from __future__ import annotations

import functools
import json
import logging
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import navkit
from navkit.assembly.composition import composition_digest
from navkit.assembly.registry import ComponentRegistry
from navkit.experiments.pool import POOL_RESTARTS, run_in_workers
from navkit.experiments.provenance import run_inputs
from navkit.experiments.runstore import RunStore, run_digest, took_over_text
from navkit.experiments.sweep.report import (
    EPISODE_LOG,
    SWEEP_OUTPUTS,
    write_report,
    write_tables,
)
from navkit.experiments.sweep.spec import (
    ResolvedPoint,
    SweepError,
    SweepSpec,
    check_points,
    table_digest,
)
from navkit.experiments.sweep.tasks import (
    episode_proofs,
    episode_row,
    episode_tasks,
    prepare_for_fork,
    run_episode_task,
    sweep_worker_init,
)
from navkit.io.atomic import atomic_write_text
from navkit.io.digests import file_digest
from navkit.sim.budget import BudgetExceeded

#: Seconds between two rewrites of episodes.parquet and episodes.csv while a sweep runs (at
#: least; longer once a rewrite takes more than a twentieth of it).
TABLE_EVERY_S = 5.0


# --- running ----------------------------------------------------------------------------------


def sweep_identity(spec: SweepSpec, resolved: Sequence[ResolvedPoint], external_plugins: bool) -> dict[str, Any]:
    """What makes two sweeps the same run: the spec as parsed (all but its description), and
    the content of the scenario and composition files it names. The executor is not part of it: a sweep begun
    on one machine may be resumed on a cluster."""

    first = resolved[0]
    return {
        "command": "sweep",
        "navkit": navkit.__version__,
        # Part by part, so that a refusal names what changed; as parsed, so that a default
        # written out is the same sweep; the axes in order, which numbers the episodes.
        # The description changes no episode and is left out.
        "spec.scenario": spec.table.get("scenario"),
        "spec.planners": [
            {"label": p.label, "base": p.source, "set": [list(kv) for kv in p.settings]} for p in spec.planners
        ],
        "spec.design": spec.design,
        "spec.include_base": spec.include_base if spec.design == "one_at_a_time" else None,
        "spec.trials": {"seed": spec.seed, "count": spec.trials},
        "spec.axes": [{"name": a.name, "paths": list(a.paths), "values": list(a.values)} for a in spec.axes],
        "scenario_sha256": file_digest(first.scenario_path),
        "planners_sha256": {planner.label: composition_digest(path) for planner, path, _ in first.compositions},
        "external_plugins": external_plugins,
    }


def sweep_inputs(resolved: Sequence[ResolvedPoint], registry: ComponentRegistry) -> dict[str, Any]:
    """The identity keys of what the sweep reads besides its named files: the recordings of
    every point's scenario and the code of every plugin any point uses
    (:func:`navkit.experiments.provenance.run_inputs`), from the scenarios and compositions
    :func:`check_points` built (each distinct one once)."""

    scenarios = {id(rp.built[0]): rp.built[0] for rp in resolved}
    compositions = {id(c): c for rp in resolved for c in rp.built[1]}
    return run_inputs(scenarios.values(), compositions.values(), registry)


def sweep_document(spec: SweepSpec, resolved: Sequence[ResolvedPoint]) -> dict[str, Any]:
    """sweep.json: what the folder's rows mean, for reports made from the folder alone."""
    return {
        "source": spec.source,
        "description": spec.description,
        "scenario": spec.scenario,
        "planners": [{"label": p.label, "source": p.source, "set": dict(p.settings)} for p in spec.planners],
        "design": spec.design,
        "include_base": spec.include_base if spec.design == "one_at_a_time" else None,
        "seed": spec.seed,
        "trials": spec.trials,
        "axes": [{"name": a.name, "paths": list(a.paths), "values": list(a.values)} for a in spec.axes],
        "base_values": resolved[0].axis_values if spec.design == "one_at_a_time" and spec.include_base else None,
        "points": len(resolved),
        "episodes": len(resolved) * spec.trials * len(spec.planners),
        # Each point's own (a scenario axis may change it), for aggregate(); null for a point not built.
        "t_star_s": [None if rp.t_star_s is None else round(rp.t_star_s, 9) for rp in resolved],
    }


def _execute(
    tasks: Sequence[Mapping[str, Any]],
    finished: Callable[[int, list], None],
    *,
    jobs: int,
    scheduler: str | None,
    load_external: bool | None,
    identity_key: str,
    say: Callable[[str], None],
    registry: ComponentRegistry | None = None,
    restarts: int = POOL_RESTARTS,
    budget: Any = None,
    episode_progress: Callable[[str, int, int], None] | None = None,
) -> None:
    """Run every task on the chosen executor, handing each result to ``finished``. budget:
    each episode's (:func:`run_episode_task`); episode_progress: the ticks of the episode
    running in this process, or of the one running longest in a local pool's workers (not
    on Dask, whose ticks do not reach this process)."""

    run = run_episode_task if budget is None else functools.partial(run_episode_task, budget=budget)
    if scheduler is not None:
        _run_on_dask(tasks, finished, scheduler=scheduler, jobs=jobs, identity_key=identity_key, run=run)
        return
    if jobs == 1 or len(tasks) <= 1:
        for task in tasks:
            finished(*run_episode_task(task, registry, budget=budget, progress=episode_progress))
        return

    prepare_for_fork(registry, load_external)
    run_in_workers(
        tasks,
        jobs,
        (load_external,),
        finished,
        key=lambda task: task["episode"],
        say=say,
        unit="episodes",
        initializer=sweep_worker_init,
        run=run,
        restarts=restarts,
        on_ticks=episode_progress,
    )


def _require_dask() -> None:
    try:
        import distributed  # noqa: F401, PLC0415 (optional: navkit[dask])
    except ImportError:
        raise SweepError("--scheduler needs Dask: pip install 'navkit[dask]'") from None


def check_scheduler_address(scheduler: str) -> None:
    """Refuse, before any work, a ``--scheduler`` that is neither ``"local"`` nor an
    address Dask can connect to (``tcp://host:port``, ``host:port``, ``tls://host:port``);
    raises :class:`SweepError` with Dask's reason."""
    if scheduler == "local":
        return
    from distributed.comm.addressing import get_address_host_port  # noqa: PLC0415 (optional: navkit[dask])

    try:
        get_address_host_port(scheduler)
    except ValueError as exc:
        raise SweepError(
            f"--scheduler {scheduler}: not a Dask scheduler address ({exc}); expected 'local' or host:port, "
            "for example tcp://127.0.0.1:8786"
        ) from None


def _run_on_dask(
    tasks: Sequence[Mapping[str, Any]],
    finished: Callable[[int, list], None],
    *,
    scheduler: str,
    jobs: int,
    identity_key: str,
    run: Callable[..., tuple[int, list]] = run_episode_task,
) -> None:
    """Run the tasks on Dask: a LocalCluster of ``jobs`` single-threaded worker processes
    on loopback for ``"local"``, else the scheduler at ``scheduler``. A lost worker's
    episodes are run again elsewhere by Dask's scheduler."""
    _require_dask()
    import dask  # noqa: PLC0415 (optional: navkit[dask])
    from distributed import Client, LocalCluster, as_completed  # noqa: PLC0415 (optional: navkit[dask])

    cluster = None
    try:
        if scheduler == "local":
            # A Dask worker runs its tasks in a thread, and glibc gives each thread its own
            # malloc arena, which made episodes about 20 % slower than in a main thread; one
            # arena removes most of that. Dask's own MALLOC_TRIM_THRESHOLD_ (64 KiB: memory
            # handed back to the system at once) cost another 7 % on episodes, which
            # allocate and free many small arrays every tick (docs/sensitivity.md,
            # "Scaling"). Set for the workers this cluster starts and those its nannies restart.
            dask.config.set(
                {
                    "distributed.nanny.pre-spawn-environ.MALLOC_ARENA_MAX": 1,
                    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
                }
            )
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "Port 8787 is already in use": another cluster's
                cluster = LocalCluster(
                    n_workers=jobs,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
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
                    f"the Dask cluster could not run episode {episode}: {type(exc).__name__}: {exc} (do its workers "
                    "have "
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
    spec: SweepSpec,
    out: Path,
    registry: ComponentRegistry,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    load_external: bool | None = None,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    say: Callable[[str], None] | None = None,
    announce: str | None = None,
    budget: Any = None,
    episode_progress: Callable[[str, int, int], None] | None = None,
) -> SweepRun:
    """Run the sweep into the run folder ``out`` (resuming what it holds of the same sweep),
    then write the tables and the report. See the module docstring. progress: called with
    (saved, total) as episodes finish. say: where notes go (default: stderr); announce: a
    note said once the folder has been accepted. budget: each episode's wall-clock budgets
    (:class:`navkit.sim.budget.Budget`; not part of the run's identity, since it changes no
    result): one exceeded stops the sweep with :class:`navkit.sim.budget.BudgetExceeded`, the
    episodes finished so far saved. episode_progress: called after every tick of the
    episode running in this process with (which episode, ticks run, the time limit's
    ticks), locally: in this process or a pool's workers, not on Dask
    (:meth:`navkit.experiments.progress.Progress.episode`)."""

    say = say or (lambda text: print(text, file=sys.stderr))
    if scheduler is not None:
        _require_dask()  # before the run folder is made
        check_scheduler_address(scheduler)
    resolved = list(spec.resolved) or check_points(spec, registry)  # built when the spec was loaded
    identity = {**sweep_identity(spec, resolved, load_external is not False), **sweep_inputs(resolved, registry)}
    tasks = episode_tasks(spec, resolved, load_external)
    proofs = episode_proofs(tasks, run_digest(identity))
    store = RunStore(
        out, identity, SWEEP_OUTPUTS, overwrite=overwrite, log=EPISODE_LOG, unit="episode", tasks=proofs.get
    )
    with store:  # the folder's lock, for as long as the sweep runs
        if store.took_over is not None:
            say(took_over_text(out, store.took_over))
        if store.rebuilt is not None:
            say(store.rebuilt)
        return _sweep_into(
            spec,
            out,
            registry,
            store,
            resolved,
            identity,
            tasks,
            jobs=jobs,
            scheduler=scheduler,
            load_external=load_external,
            progress=progress,
            say=say,
            announce=announce,
            budget=budget,
            episode_progress=episode_progress,
        )


def _sweep_into(
    spec: SweepSpec,
    out: Path,
    registry: ComponentRegistry,
    store: Any,
    resolved: list,
    identity: dict,
    tasks: list,
    *,
    jobs: int,
    scheduler: str | None,
    load_external: bool | None,
    progress: Callable[[int, int], None] | None,
    say: Callable[[str], None],
    announce: str | None,
    budget: Any = None,
    episode_progress: Callable[[str, int, int], None] | None = None,
) -> SweepRun:
    """:func:`run_sweep` once its folder is locked and accepted (``store``)."""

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
            todo,
            finished,
            jobs=jobs,
            scheduler=scheduler,
            load_external=load_external,
            identity_key=table_digest(identity)[:12],
            say=say,
            registry=registry,
            budget=budget,
            episode_progress=episode_progress,
        )
    wall = time.perf_counter() - started
    rows = [store.finished[k][0] for k in range(len(tasks))]
    written = write_tables(out, rows, axis_names)
    if todo or not (out / "timing.json").is_file():  # a rerun with nothing left keeps the timing of the run that worked
        timing = {
            "wall_time_s": wall,
            "episodes_run": len(todo),
            "episodes_per_s": len(todo) / wall if wall > 0 and todo else None,
            # The local workers; an existing cluster's are its own.
            "jobs": jobs if scheduler in (None, "local") else None,
            "scheduler": scheduler,
        }
        written.append(atomic_write_text(out / "timing.json", json.dumps(timing, indent=2) + "\n"))
    written.extend(write_report(out, state="complete"))  # what run.json says next, once every output is there
    store.complete()
    return SweepRun(len(tasks), len(saved), len(todo), sum(bool(r["error"]) for r in rows), wall, written)
