"""A run folder has one writer (navkit.experiments.runstore.FolderLock): a second writer is refused at
once with a line naming the holder, a lock left by a process that no longer runs is taken
over and said, the lock is given back when the command ends, and ``navkit run`` does not
write into another command's run folder."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from navkit.cli.main import main
from navkit.experiments.runstore import HOLDER, MANIFEST, FolderLock, RunStore
from navkit.io.atomic import OutputError

IDENTITY = {"command": "test", "value": 1}


def hold_in_another_process(folder: Path) -> subprocess.Popen:
    """A process that takes the folder's lock, says so on its standard output, and keeps it
    until its standard input closes."""
    code = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        from navkit.experiments.runstore import FolderLock
        lock = FolderLock(Path({str(folder)!r}))
        lock.acquire()
        print("held", flush=True)
        sys.stdin.read()
        lock.release()
    """)
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    return holder


def test_a_second_writer_is_refused_at_once_naming_the_holder(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    holder = hold_in_another_process(folder)
    try:
        with pytest.raises(OutputError) as refused:
            RunStore(folder, IDENTITY, ["results.json"])
        message = str(refused.value)
        assert "being written by another navkit command" in message
        assert f"pid {holder.pid}" in message and str(folder) in message
        # Refused before anything was written: no run.json of the second writer.
        assert not (folder / MANIFEST).exists()
    finally:
        holder.communicate("")
    # Once the holder is done, the folder is free again.
    with RunStore(folder, IDENTITY, ["results.json"]) as store:
        assert store.took_over is None


def test_two_stores_of_one_process_on_one_folder_are_one_writer_too(tmp_path):
    """The race of two runs started at the same moment, both past the folder check: the
    second to take the lock is refused, whichever it is, before it reads or writes run.json."""
    first = RunStore(tmp_path, IDENTITY, ["results.json"])
    try:
        with pytest.raises(OutputError, match="being written by another navkit command"):
            RunStore(tmp_path, IDENTITY, ["results.json"])
    finally:
        first.close()
    RunStore(tmp_path, IDENTITY, ["results.json"]).close()  # free once the first is closed


def test_a_lock_left_by_a_process_that_no_longer_runs_is_taken_over_and_said(tmp_path):
    # A killed run leaves its note; the operating system has released its lock.
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True, check=True
    )
    note = {
        "pid": int(gone.stdout),
        "command": "navkit compare case_ii --out run",
        "started_utc": "2026-01-01T00:00:00+00:00",
    }
    (tmp_path / HOLDER).write_text(json.dumps(note))
    with RunStore(tmp_path, IDENTITY, ["results.json"]) as store:
        assert store.took_over == note
        # The note is now this process's.
        assert json.loads((tmp_path / HOLDER).read_text())["pid"] != note["pid"]
    assert not (tmp_path / HOLDER).exists()


def test_the_lock_is_given_back_when_a_store_is_refused_for_another_run(tmp_path):
    RunStore(tmp_path, IDENTITY, ["results.json"]).close()
    with pytest.raises(OutputError, match="holds another unfinished run: value differs"):
        RunStore(tmp_path, {"command": "test", "value": 2}, ["results.json"])
    # Refused for a different identity: the lock was released, the same run can resume.
    with RunStore(tmp_path, IDENTITY, ["results.json"]) as store:
        assert store.resumed


def test_a_folder_lock_is_a_context_manager_and_says_nothing_was_taken_over(tmp_path):
    with FolderLock(tmp_path) as lock:
        assert json.loads((tmp_path / HOLDER).read_text())["pid"] > 0
        with pytest.raises(OutputError):
            FolderLock(tmp_path).acquire()
        assert lock is not None
    assert not (tmp_path / HOLDER).exists()
    assert FolderLock(tmp_path).acquire() is None


def test_navkit_run_refuses_another_commands_run_folder(tmp_path, capsys):
    (tmp_path / MANIFEST).write_text(json.dumps({"state": "complete", "identity": {"command": "sweep"}}))
    (tmp_path / "timing.json").write_text('{"wall_time_s": 12.0}\n')
    status = main(
        ["run", "case_i1", "--planner", "enhanced", "--out", str(tmp_path), "--quiet", "--no-external-plugins"]
    )
    err = capsys.readouterr().err
    assert status != 0
    assert "holds the run folder of another command" in err and str(tmp_path) in err
    assert (tmp_path / "timing.json").read_text() == '{"wall_time_s": 12.0}\n'  # untouched


def test_navkit_run_into_a_folder_being_written_is_refused(tmp_path, capsys):
    holder = hold_in_another_process(tmp_path)
    try:
        status = main(
            ["run", "case_i1", "--planner", "enhanced", "--out", str(tmp_path), "--quiet", "--no-external-plugins"]
        )
    finally:
        holder.communicate("")
    err = capsys.readouterr().err
    assert status != 0 and f"pid {holder.pid}" in err
    assert not (tmp_path / "episode.json").exists()


# --- rows prove their unit ------------------------------------------------------------------


def proofs(count):
    """A run of ``count`` units 1..count, each with its own digest."""
    from navkit.experiments.runstore import task_digest

    return lambda unit: task_digest({"unit": unit, "run": "a"}) if 1 <= unit <= count else None


def write_lines(folder: Path, lines):
    (folder / "trials.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))


def started(folder: Path):
    """A run of 3 units into ``folder`` that saved units 1 and 2, then stopped."""
    store = RunStore(folder, IDENTITY, ["results.json"], tasks=proofs(3))
    store.record(1, [{"planner": "p", "trial": 1}])
    store.record(2, [{"planner": "p", "trial": 2}])
    store.close()
    return [json.loads(line) for line in (folder / "trials.jsonl").read_text().splitlines()]


def test_each_line_carries_its_units_digest_and_the_same_run_resumes(tmp_path):
    lines = started(tmp_path)
    assert [line["task"] for line in lines] == [proofs(3)(1), proofs(3)(2)]
    with RunStore(tmp_path, IDENTITY, ["results.json"], tasks=proofs(3)) as store:
        assert sorted(store.finished) == [1, 2]


@pytest.mark.parametrize(
    ("tamper", "says"),
    [
        (lambda lines: lines + [lines[0]], "line 3 holds trial 1 a second time"),
        (lambda lines: lines + [dict(lines[0], trial=74)], "line 3 holds trial 74, which this run does not have"),
        (lambda lines: [lines[0], dict(lines[1], task=proofs(3)(1))], "line 2 holds trial 2 of another run"),
        (lambda lines: [lines[0], {k: v for k, v in lines[1].items() if k != "task"}], "without the task digest"),
        (lambda lines: [lines[0], dict(lines[1], rows=[])], "line 2 holds trial 2 with rows of the wrong shape"),
        (lambda lines: [lines[0], dict(lines[1], rows={"planner": "p"})], "with rows of the wrong shape"),
    ],
)
def test_a_resume_refuses_a_foreign_or_repeated_line_naming_it(tmp_path, tamper, says):
    write_lines(tmp_path, tamper(started(tmp_path)))
    before = (tmp_path / "trials.jsonl").read_bytes()
    with pytest.raises(OutputError) as refused:
        RunStore(tmp_path, IDENTITY, ["results.json"], tasks=proofs(3))
    assert says in str(refused.value) and "trials.jsonl" in str(refused.value) and "--overwrite" in str(refused.value)
    assert (tmp_path / "trials.jsonl").read_bytes() == before  # nothing rewritten
    # Refused, the folder is not locked: --overwrite starts clean.
    with RunStore(tmp_path, IDENTITY, ["results.json"], tasks=proofs(3), overwrite=True) as store:
        assert store.finished == {}


@pytest.mark.slow
def test_a_compare_whose_log_holds_another_runs_trial_is_refused_with_status_2(tmp_path, capsys):
    args = [
        "compare",
        "case_i1",
        "--planners",
        "conventional",
        "--trials",
        "2",
        "--seed",
        "5",
        "--out",
        str(tmp_path),
        "--quiet",
        "--no-external-plugins",
    ]
    assert main(args) == 0
    lines = [json.loads(line) for line in (tmp_path / "trials.jsonl").read_text().splitlines()]
    # The row of trial 2 of a run with another seed, under trial 2's number.
    other = [
        "compare",
        "case_i1",
        "--planners",
        "conventional",
        "--trials",
        "2",
        "--seed",
        "6",
        "--out",
        str(tmp_path / "b"),
        "--quiet",
        "--no-external-plugins",
    ]
    assert main(other) == 0
    foreign = [json.loads(line) for line in (tmp_path / "b" / "trials.jsonl").read_text().splitlines()]
    by_trial = {line["trial"]: line for line in foreign}
    write_lines(tmp_path, [line if line["trial"] == 1 else by_trial[2] for line in lines])
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "holds trial 2 of another run" in err and "Traceback" not in err


# --- no command writes into another command's run folder -------------------------------------


def a_sweep_folder(folder: Path) -> Path:
    folder.mkdir()
    (folder / MANIFEST).write_text(json.dumps({"state": "running", "identity": {"command": "sweep"}}))
    log = folder / "episodes.jsonl"
    log.write_text('{"episode": 0, "rows": []}\n')
    return log


def test_predict_eval_does_not_write_over_a_sweeps_log(tmp_path, capsys):
    log = a_sweep_folder(tmp_path / "s1")
    status = main(
        [
            "predict-eval",
            "case_i1",
            "--predictors",
            "linear",
            "--trials",
            "1",
            "--out",
            str(log),
            "--quiet",
            "--no-external-plugins",
        ]
    )
    err = capsys.readouterr().err
    assert status == 2 and "is the run folder of another command" in err and str(log) in err
    assert log.read_text() == '{"episode": 0, "rows": []}\n'


def test_benchmark_does_not_write_its_report_into_a_run_folder(tmp_path, capsys):
    a_sweep_folder(tmp_path / "s1")
    report = tmp_path / "s1" / "timing.json"
    status = main(
        [
            "benchmark",
            "--presets",
            "enhanced",
            "--ticks",
            "2",
            "--json",
            str(report),
            "--quiet",
            "--no-external-plugins",
        ]
    )
    assert status == 2 and "is the run folder of another command" in capsys.readouterr().err
    assert not report.exists()
