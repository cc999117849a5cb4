"""Running a sweep: its identity, its run folder, and its episodes on a local pool or a
Dask cluster, resumable.
"""

from __future__ import annotations

import functools
import itertools
import json
import logging
import shlex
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
from navkit.experiments.pool import POOL_RESTARTS, run_group, run_in_workers, task_sizes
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


def sweep_run_identity(spec: SweepSpec, registry: ComponentRegistry, load_external: bool | None) -> dict[str, Any]:
    """The whole identity of a sweep's run folder (run.json's ``identity``): the spec and its
    files (:func:`sweep_identity`) and what the points read (:func:`sweep_inputs`), from the
    points built when the spec was loaded (built here otherwise)."""

    resolved = list(spec.resolved) or check_points(spec, registry)
    return {**sweep_identity(spec, resolved, load_external is not False), **sweep_inputs(resolved, registry)}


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
    client: Any = None,
) -> None:
    """Run every task on the chosen executor, handing each result to ``finished``. budget:
    each episode's (:func:`run_episode_task`); episode_progress: the ticks of the episode
    running in this process, or of the one running longest in a local pool's workers (not
    on Dask, whose ticks do not reach this process). client: a ``distributed.Client`` to
    run on instead of ``scheduler``."""

    run = run_episode_task if budget is None else functools.partial(run_episode_task, budget=budget)
    if scheduler is not None or client is not None:
        _run_on_dask(tasks, finished, scheduler=scheduler, jobs=jobs, identity_key=identity_key, run=run, client=client)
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
        raise SweepError(
            '--scheduler needs Dask, the optional extra navkit[dask]: pip install ".[dask]" (from the checkout)'
        ) from None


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


#: What a Dask worker process that runs episodes is started with (its nanny's
#: ``pre-spawn-environ``): one malloc arena, and not Dask's own MALLOC_TRIM_THRESHOLD_.
#: A Dask worker runs its tasks in a thread, and glibc gives each thread its own malloc
#: arena, which made episodes about 20 % slower than in a main thread; one arena removes
#: most of that. Dask's MALLOC_TRIM_THRESHOLD_ (64 KiB: memory handed back to the system at
#: once) cost another 7 % on episodes, which allocate and free many small arrays every tick
#: (docs/sensitivity.md, "Scaling"). None: the variable is not set.
WORKER_PRE_SPAWN_ENVIRON: dict[str, int | None] = {"MALLOC_ARENA_MAX": 1, "MALLOC_TRIM_THRESHOLD_": None}


#: The rest of a Dask worker's configuration for episodes: its statistical profiler off (it
#: samples the task's thread every 10 ms, under the GIL the episode needs).
WORKER_DASK_SETTINGS: dict[str, Any] = {"distributed.worker.profile.enabled": False}

_PRE_SPAWN_KEY = "distributed.nanny.pre-spawn-environ"


def worker_dask_config() -> dict[str, Any]:
    """The Dask configuration (dotted keys, for ``dask.config.set``) of the workers navkit's
    LocalCluster starts: :data:`WORKER_PRE_SPAWN_ENVIRON` and :data:`WORKER_DASK_SETTINGS`."""

    config = {f"{_PRE_SPAWN_KEY}.{name}": value for name, value in WORKER_PRE_SPAWN_ENVIRON.items()}
    return {**config, **WORKER_DASK_SETTINGS}


def _dask_variable(key: str) -> str:
    """The environment variable Dask reads a dotted configuration key from."""
    return "DASK_" + key.upper().replace(".", "__").replace("-", "_")


def worker_environment() -> dict[str, str]:
    """:func:`worker_dask_config` as the environment variables Dask reads when a process
    starts (``DASK_...``, each value a Python literal), for the job script of a cluster's
    workers (dask-jobqueue's ``job_script_prologue``, docs/sweeps.md, "On a SLURM or PBS
    cluster"). The nanny's variables go as one table, since Dask lowercases the names of
    the variables it reads: {"MALLOC_ARENA_MAX": 1, "MALLOC_TRIM_THRESHOLD_": None}."""

    table = "{" + ", ".join(f'"{name}": {value!r}' for name, value in WORKER_PRE_SPAWN_ENVIRON.items()) + "}"
    return {
        _dask_variable(_PRE_SPAWN_KEY): table,
        **{_dask_variable(key): repr(value) for key, value in WORKER_DASK_SETTINGS.items()},
    }


def worker_job_script_prologue() -> list[str]:
    """:func:`worker_environment` as the shell lines of a batch job's script that starts
    Dask workers (``export NAME=VALUE``, the value quoted for the shell): dask-jobqueue's
    ``job_script_prologue``."""

    return [f"export {name}={shlex.quote(value)}" for name, value in worker_environment().items()]


def local_cluster(workers: int) -> Any:
    """The ``distributed.LocalCluster`` of ``--scheduler local``: ``workers`` worker
    processes of one thread each, on loopback, no dashboard, started with
    :func:`worker_dask_config`."""

    import dask  # noqa: PLC0415 (optional: navkit[dask])
    from distributed import LocalCluster  # noqa: PLC0415 (optional: navkit[dask])

    # Set for the workers this cluster starts and those its nannies restart (the nannies
    # read the environment and pass the configuration on when they are made).
    with dask.config.set(worker_dask_config()), warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "Port 8787 is already in use": another cluster's
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )


def _episodes_text(group: Sequence[Mapping[str, Any]]) -> str:
    numbers = [t["episode"] for t in group]
    return f"episode {numbers[0]}" if len(numbers) == 1 else f"episodes {', '.join(map(str, numbers))}"


def _run_on_dask(
    tasks: Sequence[Mapping[str, Any]],
    finished: Callable[[int, list], None],
    *,
    scheduler: str | None,
    jobs: int,
    identity_key: str,
    run: Callable[..., tuple[int, list]] = run_episode_task,
    client: Any = None,
) -> None:
    """Run the tasks on Dask: on ``client`` when given (it is neither started nor closed
    here), else on a :func:`local_cluster` of ``jobs`` workers for ``"local"``, else on the
    scheduler at ``scheduler``. The episodes go in groups (:func:`_run_grouped`). A lost
    worker's groups are run again elsewhere by Dask's scheduler."""
    _require_dask()
    from distributed import Client  # noqa: PLC0415 (optional: navkit[dask])

    cluster = None
    own = client is None
    try:
        if client is not None:
            pass
        elif scheduler == "local":
            cluster = local_cluster(jobs)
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
    futures: dict[Any, Sequence[Mapping[str, Any]]] = {}
    try:
        _run_grouped(client, tasks, finished, identity_key=identity_key, run=run, futures=futures)
    finally:
        try:
            client.cancel(list(futures))
        finally:
            if own:
                client.close()
            if cluster is not None:
                cluster.close()


#: Episodes of each of a Dask sweep's first tasks, one for each thread of the cluster's
#: workers: the time of the last of them, on a worker warmed up by the first, sizes the rest.
CALIBRATION_EPISODES = 2


def _cluster_threads(client: Any) -> int:
    """The threads of the cluster's workers now (at least 1: workers may be still to come)."""
    return max(1, sum(client.nthreads().values()))


def _run_grouped(
    client: Any,
    tasks: Sequence[Mapping[str, Any]],
    finished: Callable[[int, list], None],
    *,
    identity_key: str,
    run: Callable[..., tuple[int, list]],
    futures: dict[Any, Sequence[Mapping[str, Any]]],
) -> None:
    """Run the episode tasks on ``client`` several to a Dask task
    (:func:`navkit.experiments.pool.run_group`): first :data:`CALIBRATION_EPISODES`
    episodes for each thread of the cluster's workers, then, once the first of those groups
    returns, the rest in groups sized by :func:`navkit.experiments.pool.task_sizes` from the
    time its last episode took on its worker (the first of a worker also loads the plugins
    and the kernel, and builds the scenario and planner). Each group's episodes are handed
    to ``finished`` one by one when the group returns, so an interruption loses the groups
    running then (their episodes run again on resume) and saves no episode twice.
    ``futures``: {future: its episode tasks} of every group not yet handed on."""
    from distributed import as_completed  # noqa: PLC0415 (optional: navkit[dask])

    def submit(group: Sequence[Mapping[str, Any]]) -> Any:
        key = f"navkit-episodes-{identity_key}-{group[0]['episode']}-{len(group)}"
        future = client.submit(run_group, run, list(group), key=key, pure=False)
        futures[future] = group
        return future

    workers = _cluster_threads(client)
    first, rest = list(tasks[: CALIBRATION_EPISODES * workers]), list(tasks[CALIBRATION_EPISODES * workers :])
    running = as_completed(
        [submit(first[i : i + CALIBRATION_EPISODES]) for i in range(0, len(first), CALIBRATION_EPISODES)]
    )
    for future in running:
        group = futures.pop(future)  # its result released on the cluster once handed on
        try:
            done, error = future.result()
        except Exception as exc:  # the group catches an episode's errors: this is the cluster's
            done, error = [], exc
        for key, rows, _seconds in done:
            finished(key, rows)
        if isinstance(error, BudgetExceeded):  # the episode's, not the cluster's: it stops the sweep, as locally
            raise error from None
        if error is not None:
            raise SweepError(
                f"the Dask cluster could not run {_episodes_text(group[len(done) :])}: {type(error).__name__}: "
                f"{error} (do its workers have navkit and the same plugins installed?); the episodes that finished "
                "are saved: run the same command again to resume"
            ) from None
        if rest:
            sizes = task_sizes(done[-1][2], len(rest), max(workers, _cluster_threads(client)))
            starts = list(itertools.accumulate(sizes, initial=0))
            for begin, end in itertools.pairwise(starts):
                running.add(submit(rest[begin:end]))
            rest = []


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
    client: Any = None,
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
    (:meth:`navkit.experiments.progress.Progress.episode`). client: a
    ``distributed.Client`` to run the episodes on, whatever its cluster (a LocalCluster, a
    dask-jobqueue SLURMCluster or PBSCluster, ...), instead of ``scheduler``; navkit
    neither starts nor closes it (docs/sweeps.md, "On a SLURM or PBS cluster")."""

    say = say or (lambda text: print(text, file=sys.stderr))
    if client is not None and scheduler is not None:
        raise SweepError(f"give a Dask client or a scheduler, not both (scheduler {scheduler!r} with a client)")
    if scheduler is not None:
        _require_dask()  # before the run folder is made
        check_scheduler_address(scheduler)
    resolved = list(spec.resolved) or check_points(spec, registry)  # built when the spec was loaded
    identity = sweep_run_identity(spec, registry, load_external)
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
            client=client,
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
    client: Any = None,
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
    # What episodes.parquet's schema metadata names the run by (docs/formats.md).
    digests = {"spec_sha256": file_digest(spec.source), "run_sha256": run_digest(identity)}

    def finished(key: int, results: list) -> None:
        task = tasks[key]
        rp = points[task["point"]]
        row = episode_row(task, rp.point, rp.axis_values[task["planner"]], results[0])
        store.record(key, [row])
        if progress:
            progress(len(store.finished), len(tasks))
        if time.monotonic() >= next_tables[0]:
            began = time.monotonic()
            write_tables(out, [r[0] for r in store.finished.values()], axis_names, digests)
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
            client=client,
        )
    wall = time.perf_counter() - started
    rows = [store.finished[k][0] for k in range(len(tasks))]
    written = write_tables(out, rows, axis_names, digests)
    if todo or not (out / "timing.json").is_file():  # a rerun with nothing left keeps the timing of the run that worked
        timing = {
            "wall_time_s": wall,
            "episodes_run": len(todo),
            "episodes_per_s": len(todo) / wall if wall > 0 and todo else None,
            # The local workers; an existing cluster's are its own.
            "jobs": jobs if scheduler in (None, "local") and client is None else None,
            "scheduler": scheduler if client is None else client.scheduler.address,
        }
        written.append(atomic_write_text(out / "timing.json", json.dumps(timing, indent=2) + "\n"))
    written.extend(write_report(out, state="complete"))  # what run.json says next, once every output is there
    store.complete()
    return SweepRun(len(tasks), len(saved), len(todo), sum(bool(r["error"]) for r in rows), wall, written)
