"""The local pool of worker processes that comparisons and sweeps share: started again
when a worker dies, stopped whole on any error or Ctrl-C, its workers' ticks read from a
shared board.
"""

from __future__ import annotations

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


def default_jobs() -> int:
    return max(1, (os.cpu_count() or 1))
