"""The local pool of worker processes that comparisons and sweeps share: started again
when a worker dies, stopped whole on any error or Ctrl-C, its workers' ticks read from a
shared board.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from navkit.errors import NavkitError
from navkit.experiments.progress import TickBoard, set_worker_board


def _exit_when_orphaned(parent: int, period_s: float = 0.5) -> None:
    """In a worker process: exit at once when the process that started it has gone (a
    parent killed with SIGKILL cannot tell its workers), so no worker waits forever for
    work that will never come."""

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

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited through fork: just end
    # The process that started this worker: the run itself when forked, a fork server
    # otherwise (which ends with the run). Either way, gone means stop.
    _exit_when_orphaned(os.getppid())


class WorkerLost(NavkitError):
    """A worker process of the local pool ended without a result, more times than the pool
    is restarted."""


#: How many times a local pool whose worker process ended without a result (killed, out
#: of memory) is started again for the units left, before the run stops.
POOL_RESTARTS = 2


def run_in_workers(
    tasks: Sequence[Any],
    jobs: int,
    initargs: tuple,
    finished: Callable[[int, list], None],
    *,
    key: Callable[[Any], int],
    say: Callable[[str], None],
    unit: str,
    initializer: Callable[..., None],
    run: Callable[[Any], tuple[int, list]],
    restarts: int = POOL_RESTARTS,
    on_ticks: Callable[[str, int, int], None] | None = None,
) -> None:
    """:func:`run_pool_once`, started again for the tasks left (``key(task)``: the unit
    number ``run`` returns for it) when a worker process ends without a result, at most
    ``restarts`` times, each said through ``say`` (``unit``: "trials", "episodes").
    Raises :class:`WorkerLost` after that; what finished has been handed on. on_ticks:
    called while the pool runs with (what, ticks run, the time limit's ticks) of the
    episode that has run longest in a worker (:class:`navkit.experiments.progress.TickBoard`), as
    :meth:`navkit.experiments.progress.Progress.episode` is."""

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
            run_pool_once(
                remaining, jobs, initargs, record, initializer=initializer, run=run, board=board, on_ticks=on_ticks
            )
            return
        except BrokenProcessPool:
            remaining = [t for t in remaining if key(t) not in done]
            if attempt == restarts:
                raise WorkerLost(
                    f"a worker process ended without a result {restarts + 1} times (killed, or out of memory?)"
                ) from None
            left = f"{len(remaining)} {unit if len(remaining) != 1 else unit.removesuffix('s')}"
            say(
                f"a worker process ended without a result (killed, or out of memory?); restarting the pool for the "
                f"{left} left ({attempt + 1} of {restarts} restarts)"
            )


def board_worker_init(board: Any, initializer: Callable[..., None], *initargs: Any) -> None:
    """A pool's worker starting: claim a slot of the pool's tick board
    (:func:`navkit.experiments.progress.set_worker_board`), then ``initializer(*initargs)``."""

    set_worker_board(board)
    initializer(*initargs)


#: Seconds between two looks at the tick board while a pool runs.
BOARD_EVERY_S = 0.5


def run_pool_once(
    tasks: Sequence[Any],
    jobs: int,
    initargs: tuple,
    finished: Callable[[int, list], None],
    *,
    initializer: Callable[..., None],
    run: Callable[[Any], tuple[int, list]],
    board: Any = None,
    on_ticks: Callable[[str, int, int], None] | None = None,
) -> None:
    """Run ``tasks`` in ``jobs`` worker processes, handing each result to ``finished`` as it
    completes. ``run(task)`` returns (key, rows); ``initializer(*initargs)`` prepares each
    worker (a comparison's trials: ``navkit.experiments.compare``; a sweep's episodes:
    ``navkit.experiments.sweep.tasks``).
    board: a :class:`navkit.experiments.progress.TickBoard` the workers post their ticks on, read
    every :data:`BOARD_EVERY_S` seconds into ``on_ticks``. On any exception,
    KeyboardInterrupt included, the workers are terminated rather than waited for, and the
    exception goes on, after every result that finished beside it has been handed on."""

    if board is not None:
        initializer, initargs = board_worker_init, (board, initializer, *initargs)
    # No more workers than tasks: each costs a process (and its memory) for nothing.
    pool_size = max(1, min(jobs, len(tasks)))
    pool = ProcessPoolExecutor(max_workers=pool_size, initializer=initializer, initargs=initargs)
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


#: Seconds of work a task of several units (a sweep's episodes) aims at on a Dask cluster:
#: long enough that what a task costs besides its episodes (sending it, its result back,
#: the scheduler's bookkeeping, which on a LocalCluster runs on the workers' own cores) is
#: small beside it; short enough that an interruption loses little (a task's episodes are
#: saved when the whole task returns) and that the tasks spread evenly over the workers.
TASK_TARGET_S = 2.0


def task_sizes(unit_s: float, units: int, workers: int, *, target_s: float = TASK_TARGET_S) -> list[int]:
    """How many units each task runs, in the order the tasks are handed out, for ``units``
    units of about ``unit_s`` seconds each on ``workers`` workers (threads in all): each
    task takes ``floor(target_s / unit_s)`` units (at least 1; all of them when
    ``unit_s`` is 0), but never more than ``ceil(left / (2 * workers))`` of the ``left``
    units not yet in a task, so the tasks shrink toward the end and the last ones, a unit
    each, leave no worker idle for long while another finishes. The sizes sum to
    ``units``; none for 0 units. Raises ValueError for a ``unit_s`` that is not a finite
    number >= 0, ``units`` < 0, ``workers`` < 1 or ``target_s`` <= 0."""

    if not (isinstance(unit_s, (int, float)) and math.isfinite(unit_s) and unit_s >= 0):
        raise ValueError(f"unit_s: expected a finite number of seconds >= 0, found {unit_s!r}")
    if units < 0:
        raise ValueError(f"units: expected a whole number >= 0, found {units!r}")
    if workers < 1:
        raise ValueError(f"workers: expected a whole number >= 1, found {workers!r}")
    if not target_s > 0:
        raise ValueError(f"target_s: expected seconds > 0, found {target_s!r}")
    by_time = units if unit_s == 0 else max(1, math.floor(target_s / unit_s))
    sizes: list[int] = []
    left = units
    while left > 0:
        size = max(1, min(by_time, math.ceil(left / (2 * workers))))
        sizes.append(size)
        left -= size
    return sizes


def run_group(
    run: Callable[[Any], tuple[int, list]], group: Sequence[Any]
) -> tuple[list[tuple[int, list, float]], Exception | None]:
    """Run the tasks of ``group`` one after another in this process (``run(task)``: (key,
    rows), as :func:`run_pool_once` takes). Returns ([(key, rows, seconds the task took)]
    of every task that finished, in order, and the exception that stopped the group, or
    None), so that what finished before an error is handed on before the error is raised."""

    done: list[tuple[int, list, float]] = []
    for task in group:
        began = time.perf_counter()
        try:
            key, rows = run(task)
        except Exception as exc:  # handed back with what finished; the caller raises it
            return done, exc
        done.append((key, rows, time.perf_counter() - began))
    return done, None


def default_jobs() -> int:
    """``--jobs`` when none is given, for ``compare`` and ``sweep`` alike: every core this
    process may use (its CPU affinity where the system has one, else ``os.cpu_count()``).
    The most that helps, since a result never depends on how many processes ran it."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)
