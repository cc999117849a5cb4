"""Finished work survives (navkit.experiments.runstore, ``navkit compare --out``): the folder is checked
before any work, another command into it is refused or replaced with ``--overwrite``, the
same command resumes without rerunning or duplicating a trial, SIGINT and SIGTERM stop it
with one line and exit 130 or 143, and a parent killed outright leaves no worker behind."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import navkit.experiments.compare as experiments
from conftest import SHORT_ROOM_FILE, build_once
from navkit.cli.main import main
from navkit.experiments import pool
from navkit.experiments.runstore import TRIALS, check_output_folder
from navkit.io.atomic import OutputError

SCENARIO = str(SHORT_ROOM_FILE)  # 50 ticks an episode: what is tested is the folder, not the episodes
PLANNERS = ["conventional", "enhanced"]


def command(out: Path, *extra: str, trials: int = 4, seed: int = 5) -> list[str]:
    return [
        "compare",
        SCENARIO,
        "--planners",
        *PLANNERS,
        "--trials",
        str(trials),
        "--seed",
        str(seed),
        "--out",
        str(out),
        "--quiet",
        "--no-external-plugins",
        "--jobs",  # in this process (a test's stand-in for run_trial reaches no worker); extra may say otherwise
        "1",
        *extra,
    ]


def results(out: Path) -> dict:
    return json.loads((out / "results.json").read_text())


def state(out: Path) -> str:
    return json.loads((out / "run.json").read_text())["state"]


@pytest.fixture
def uninterrupted(tmp_path_factory):
    """``uninterrupted(n)``: the folder of ``command(trials=n)`` run without interruption,
    once per session for every test that compares a stopped and resumed run with it (read
    it, never write it). Call it before changing anything the run uses (a monkeypatched
    trial or disk)."""

    def of(trials: int) -> Path:
        def build(folder: Path) -> None:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
                assert main(command(folder / "out", trials=trials)) == 0, err.getvalue()

        return build_once(tmp_path_factory, f"run-folders-{trials}-trials", build) / "out"

    return of


def one_line_error(capsys, argv) -> str:
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    return err


# --- the folder is checked before any work ---------------------------------------------------


def test_a_file_in_the_way_is_refused_before_any_trial(tmp_path, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr(experiments, "run_trial", lambda task: ran.append(task))
    blocker = tmp_path / "results"
    blocker.write_text("not a folder")
    err = one_line_error(capsys, command(blocker))
    assert f"--out {blocker}: {blocker} is a file, not a folder" in err
    err = one_line_error(capsys, command(blocker / "inside"))
    assert f"{blocker} is a file, not a folder" in err
    assert ran == []


def test_a_folder_that_cannot_be_written_is_refused(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("navkit.experiments.runstore.tempfile.mkstemp", refuse)
    with pytest.raises(OutputError, match=r"--out .*: cannot write in the folder: Permission denied"):
        check_output_folder(tmp_path / "out")


# --- another command, the same command -----------------------------------------------------


def test_another_command_is_refused_naming_what_differs_and_overwrite_starts_clean(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(command(out, "--figure-trials", "2", trials=2, seed=5)) == 0
    assert (out / "trajectories_trial2.png").is_file() and state(out) == "complete"
    capsys.readouterr()
    err = one_line_error(capsys, command(out, trials=2, seed=6))
    assert "holds another complete run: seed differs: this run 6, the folder's 5;" in err and "--overwrite" in err
    assert results(out)["seed"] == 5  # untouched
    assert main(command(out, "--overwrite", trials=2, seed=6)) == 0
    assert results(out)["seed"] == 6 and state(out) == "complete"
    assert not (out / "trajectories_trial2.png").exists()  # the old run's figure went with it
    assert (out / "trajectories_trial1.png").is_file()


def test_a_folder_with_outputs_but_no_run_record_is_not_mixed_into(tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    (out / "results.json").write_text("{}")
    (out / "notes.txt").write_text("mine")
    err = one_line_error(capsys, command(out, trials=1))
    assert "holds the output of another run" in err
    assert main(command(out, "--overwrite", trials=1)) == 0
    assert (out / "notes.txt").read_text() == "mine"  # only files a run writes are removed


def test_the_same_command_resumes_without_rerunning_or_duplicating(tmp_path, capsys, monkeypatch, uninterrupted):
    out, fresh = tmp_path / "interrupted", uninterrupted(4)

    calls = []
    real = experiments.run_trial

    def stop_after_two(task):
        if len(calls) == 2:
            from navkit.errors import SignalStop

            raise SignalStop("SIGINT", 130)  # what navkit's handler raises on Ctrl-C
        calls.append(task[0])
        return real(task)

    monkeypatch.setattr(experiments, "run_trial", stop_after_two)
    assert main(command(out, trials=4)) == 130
    assert "interrupted by SIGINT: 2 of 4 trials saved" in capsys.readouterr().err
    assert state(out) == "running" and not (out / "results.json").exists()
    assert len((out / TRIALS).read_text().splitlines()) == 2

    calls.clear()
    monkeypatch.setattr(experiments, "run_trial", lambda task: (calls.append(task[0]), real(task))[1])
    assert main(command(out, trials=4)) == 0
    assert calls == [3, 4]  # trials 1 and 2 came from the folder
    assert "resuming" in capsys.readouterr().err
    assert results(out) == results(fresh) and state(out) == "complete"
    assert sorted(json.loads(line)["trial"] for line in (out / TRIALS).read_text().splitlines()) == [1, 2, 3, 4]

    calls.clear()
    assert main(command(out, trials=4)) == 0  # a complete run: nothing runs again
    assert calls == [] and results(out) == results(fresh)


def test_a_trial_cut_short_while_being_written_runs_again(tmp_path, monkeypatch, uninterrupted):
    out, fresh = tmp_path / "cut", uninterrupted(3)
    assert main(command(out, trials=3)) == 0
    log = (out / TRIALS).read_text().splitlines()
    (out / "run.json").write_text((out / "run.json").read_text().replace('"complete"', '"running"'))
    (out / TRIALS).write_text("\n".join(log[:2]) + "\n" + log[2][: len(log[2]) // 2])  # the third line half written
    calls = []
    real = experiments.run_trial
    monkeypatch.setattr(experiments, "run_trial", lambda task: (calls.append(task[0]), real(task))[1])
    assert main(command(out, trials=3)) == 0
    assert calls == [3] and results(out) == results(fresh)
    assert len((out / TRIALS).read_text().splitlines()) == 3


# --- signals and orphans (real processes) ----------------------------------------------------


#: Trials of the runs stopped while they run: with 2 workers, about 2 s of trials are left
#: after the first are saved, so a signal or a kill lands with trials still to run.
STOPPED_TRIALS = 16


def _start(out: Path, trials: int, jobs: int) -> subprocess.Popen:
    argv = [sys.executable, "-m", "navkit", *command(out, "--jobs", str(jobs), trials=trials)]
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _wait_for_trials(out: Path, at_least: int, process: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        path = out / TRIALS
        if path.is_file() and len(path.read_text().splitlines()) >= at_least:
            return
        assert process.poll() is None, process.stderr.read()
        time.sleep(0.05)
    raise AssertionError(f"no {at_least} trials within {timeout_s} s")


def _children(pid: int) -> list[int]:
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                status = Path(f"/proc/{entry}/status").read_text()
            except OSError:
                continue
            ppid = next(int(line.split()[1]) for line in status.splitlines() if line.startswith("PPid:"))
            if ppid == pid:
                found.append(int(entry))
    return found


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "State:\tZ" not in status


@pytest.mark.slow
def test_a_killed_worker_of_a_comparison_is_replaced_and_the_comparison_completes(tmp_path, uninterrupted):
    # Before: the comparison ended with a BrokenProcessPool traceback, as a sweep did before
    # its pool was restarted; now both restart it through the same rule.
    out, fresh = tmp_path / "killed", uninterrupted(STOPPED_TRIALS)
    process = _start(out, trials=STOPPED_TRIALS, jobs=2)
    _wait_for_trials(out, 1, process)
    workers = [w for w in _children(process.pid) if b"resource_tracker" not in Path(f"/proc/{w}/cmdline").read_bytes()]
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert "a worker process ended without a result (killed, or out of memory?); restarting the pool for the" in err
    assert "trials left (1 of 2 restarts)" in err and "Traceback" not in err
    assert results(out) == results(fresh)  # no trial lost, none twice
    assert len((out / TRIALS).read_text().splitlines()) == STOPPED_TRIALS


@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.slow
def test_a_signal_stops_the_run_with_one_line_and_the_rerun_finishes_it(tmp_path, uninterrupted, signum, status):
    out, fresh = tmp_path / "stopped", uninterrupted(STOPPED_TRIALS)
    process = _start(out, trials=STOPPED_TRIALS, jobs=2)
    _wait_for_trials(out, 2, process)
    workers = _children(process.pid)
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == status, err
    saved = 0
    for line in (out / TRIALS).read_text().splitlines():  # whole lines only: one may be cut short
        try:
            json.loads(line)
            saved += 1
        except ValueError:
            pass
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert f"{saved} of {STOPPED_TRIALS} trials saved in {out}; run the same command again to resume" in err
    assert 2 <= saved < STOPPED_TRIALS and state(out) == "running"
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)
    rerun = _start(out, trials=STOPPED_TRIALS, jobs=2)
    _, err = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, err
    assert f"{saved} of {STOPPED_TRIALS} trials already saved" in err
    assert results(out) == results(fresh)  # identical to the uninterrupted run


def test_killing_the_parent_leaves_no_worker_behind(tmp_path):
    process = _start(tmp_path / "killed", trials=200, jobs=2)
    _wait_for_trials(tmp_path / "killed", 1, process)
    workers = _children(process.pid)
    assert len(workers) >= 2, workers
    process.kill()  # SIGKILL: the parent can tell nobody
    process.wait(timeout=10)
    deadline = time.monotonic() + 15
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert [w for w in workers if _alive(w)] == []


# --- errors name the trial ---------------------------------------------------------------------


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_error_inside_a_trial_names_the_trial_the_seed_and_the_planner(tmp_path, capsys, monkeypatch, jobs):
    from navkit.errors import PluginError

    real = experiments.run_episode

    def failing(scenario, planner, registry, *, seed, planner_name="", **kwargs):
        if seed == 7 and planner_name == "enhanced":
            raise PluginError("cost term 'risk' (plugin 'x') raised in cost at t=1.200 s: ValueError: boom")
        return real(scenario, planner, registry, seed=seed, planner_name=planner_name, **kwargs)

    monkeypatch.setattr(experiments, "run_episode", failing)  # forked workers inherit it
    err = one_line_error(capsys, command(tmp_path / "out", "--jobs", str(jobs), trials=3, seed=5))
    assert (
        "trial 3 (seed 7), planner 'enhanced': cost term 'risk' (plugin 'x') raised in cost at t=1.200 s: "
        "ValueError: boom" in err
    )


def test_a_line_that_is_not_a_trial_is_dropped_not_fatal(tmp_path, uninterrupted):
    out, fresh = tmp_path / "odd", uninterrupted(2)
    assert main(command(out, trials=2)) == 0
    log = (out / TRIALS).read_text().splitlines()
    (out / "run.json").write_text((out / "run.json").read_text().replace('"complete"', '"running"'))
    (out / TRIALS).write_text(log[0] + "\n{}\n[]\n")  # trial 1, then two lines that are no trial's
    assert main(command(out, trials=2)) == 0
    assert results(out) == results(fresh)


def test_trials_finished_beside_a_failing_one_are_kept(tmp_path, monkeypatch):
    from concurrent.futures import Future

    recorded = []
    ok, bad = Future(), Future()
    ok.set_result((1, ["rows"]))
    bad.set_exception(RuntimeError("boom"))

    class Pool:
        def __init__(self, *args, **kwargs):
            self.futures = iter([bad, ok])

        def submit(self, fn, task):
            return next(self.futures)

        def shutdown(self, wait=True, cancel_futures=False):
            pass

    monkeypatch.setattr(pool, "ProcessPoolExecutor", Pool)
    with pytest.raises(RuntimeError, match="boom"):
        pool.run_pool_once(
            [(2, 2), (1, 1)], 2, (), lambda trial, rows: recorded.append(trial), initializer=print, run=print
        )
    assert recorded == [1]


def test_other_figure_trials_are_the_same_run_and_replace_the_figures(tmp_path):
    out = tmp_path / "plots"
    assert main(command(out, "--figure-trials", "2", trials=2)) == 0
    assert main(command(out, "--figure-trials", "1", trials=2)) == 0  # resumed: no refusal
    assert (out / "trajectories_trial1.png").is_file() and not (out / "trajectories_trial2.png").exists()


def test_outputs_get_the_mode_of_a_new_file_not_a_private_one(tmp_path):
    import os

    from navkit.io.atomic import atomic_write_text

    previous = os.umask(0o022)
    try:
        written = atomic_write_text(tmp_path / "results.json", "{}\n")
        (tmp_path / "plain.txt").write_text("x")  # what open() gives under the same umask
    finally:
        os.umask(previous)
    assert oct(written.stat().st_mode & 0o777) == oct((tmp_path / "plain.txt").stat().st_mode & 0o777) == oct(0o644)


# --- a full disk -------------------------------------------------------------------------------


def _disk_full_at(monkeypatch, name: str, succeeding: int = 0) -> None:
    """Make navkit's writes of the file called ``name`` (or of its temporary, written
    through and renamed into place) fail as a full disk does (ENOSPC, reported by fsync,
    as ext4 and NFS report delayed allocation), after ``succeeding`` syncs of it that work."""
    import errno

    import navkit.experiments.runstore

    real, count = os.fsync, [0]
    stem, suffix = Path(name).stem, Path(name).suffix

    def fsync(fd: int) -> None:
        written = Path(os.readlink(f"/proc/self/fd/{fd}")).name
        if written == name or (written.startswith(f".{stem}-") and written.endswith(suffix)):
            count[0] += 1
            if count[0] > succeeding:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(navkit.experiments.runstore.os, "fsync", fsync)


def test_a_full_disk_while_saving_a_trial_is_one_line_and_the_rerun_resumes(
    tmp_path, capsys, monkeypatch, uninterrupted
):
    out, fresh = tmp_path / "full", uninterrupted(3)
    _disk_full_at(monkeypatch, TRIALS, succeeding=1)  # trial 1's line is saved, trial 2's is not
    err = one_line_error(capsys, command(out, trials=3))
    assert f"cannot write {out / TRIALS}: No space left on device; 1 of 3 trials saved in {out}" in err
    assert "run the same command again to resume" in err
    lines = (out / TRIALS).read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["trial"] == 1  # trial 2's line cut back, not left half
    monkeypatch.undo()
    assert main(command(out, trials=3)) == 0
    assert "1 of 3 trials already saved" in capsys.readouterr().err
    assert results(out) == results(fresh)


def test_a_full_disk_while_writing_the_results_keeps_every_trial(tmp_path, capsys, monkeypatch, uninterrupted):
    out, fresh = tmp_path / "full", uninterrupted(2)
    _disk_full_at(monkeypatch, "results.json")  # after both trials are saved
    err = one_line_error(capsys, command(out, trials=2))
    assert f"cannot write {out / 'results.json'}: No space left on device; 2 of 2 trials saved" in err
    assert not (out / "results.json").exists() and not list(out.glob(".results-*"))  # no half file, no temporary
    assert state(out) == "running"
    monkeypatch.undo()
    assert main(command(out, trials=2)) == 0
    assert "2 of 2 trials already saved" in capsys.readouterr().err
    assert results(out) == results(fresh)


@pytest.mark.slow
def test_a_file_size_limit_hit_mid_line_leaves_whole_lines_only(tmp_path, uninterrupted):
    """The kernel refuses the write itself (RLIMIT_FSIZE: EFBIG after part of the line, as a
    full disk refuses it with ENOSPC): the part written is cut back, and nothing of the line
    is flushed after the cut. The limit lets trial 1's line through and stops trial 2's
    halfway (the lines' lengths are taken from an unlimited run of the same command)."""
    import resource

    fresh, out = uninterrupted(3), tmp_path / "limited"
    first, second = (len(line) for line in (fresh / TRIALS).read_bytes().splitlines(keepends=True)[:2])
    size = first + second // 2
    assert (fresh / "run.json").stat().st_size < size  # run.json itself fits

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    argv = [sys.executable, "-m", "navkit", *command(out, trials=3)]
    done = subprocess.run(argv, capture_output=True, text=True, preexec_fn=limit, timeout=300)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert f"cannot write {out / TRIALS}: File too large; 1 of 3 trials saved in {out}" in done.stderr
    text = (out / TRIALS).read_bytes()
    # One whole line (its length varies by a few bytes with the timings it holds), trial 1's.
    assert text.endswith(b"\n") and [json.loads(line)["trial"] for line in text.splitlines()] == [1]
    assert main(command(out, trials=3)) == 0
    assert results(out) == results(fresh)


def _end_this_worker(task) -> None:
    os._exit(1)  # a worker process killed in the middle of its trial


def _nothing_to_prepare() -> None:
    pass


def test_a_pool_whose_worker_is_lost_each_time_gives_up_after_its_restarts_saying_so():
    from navkit.experiments.pool import POOL_RESTARTS, WorkerLost, run_in_workers

    said = []
    with pytest.raises(WorkerLost) as info:
        run_in_workers(
            [(1, 5)],
            1,
            (),
            lambda key, rows: None,
            key=lambda task: task[0],
            say=said.append,
            unit="trials",
            initializer=_nothing_to_prepare,
            run=_end_this_worker,
        )
    assert POOL_RESTARTS == 2 and len(said) == 2  # the pool started three times in all
    assert said[0].endswith("restarting the pool for the 1 trial left (1 of 2 restarts)")
    assert said[1].endswith("(2 of 2 restarts)")
    assert str(info.value) == "a worker process ended without a result 3 times (killed, or out of memory?)"


def test_a_comparison_whose_pool_gives_up_says_what_is_saved_and_how_to_resume(tmp_path, capsys, monkeypatch):
    from navkit.experiments.pool import WorkerLost

    def lost(*args, **kwargs):
        raise WorkerLost("a worker process ended without a result 3 times (killed, or out of memory?)")

    monkeypatch.setattr(experiments, "run_in_workers", lost)
    out = tmp_path / "lost"
    err = one_line_error(capsys, command(out, "--jobs", "2", trials=2))
    assert (
        f"3 times (killed, or out of memory?); 0 of 2 trials saved in {out}; run the same command again to resume"
        in err
    )
