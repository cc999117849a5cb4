"""A sweep stopped any way resumes: killed outright (SIGKILL), interrupted (SIGINT), with a
worker of the local pool killed, with a Dask worker lost. Each ends with the rows of an
uninterrupted sweep, none lost and none twice; a changed spec in the same folder is refused."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep import write_spec

from conftest import SHORT_ROOM, build_once, require_extra
from navkit.experiments.sweep.report import read_sweep_folder

pytestmark = pytest.mark.slow

AXES = '"cost_terms.heading.weight" = [0.2, 0.4, 0.6, 0.8]'
TRIALS = 12
EPISODES = 4 * TRIALS  # one planner, no base point: with 50 ticks an episode, 3 to 6 s of episodes


def spec_in(folder: Path) -> Path:
    return write_spec(
        folder, AXES, planners='["enhanced"]', trials=TRIALS, extra="include_base = false", scenario=SHORT_ROOM
    )


def sweep_command(spec: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "navkit", "sweep", str(spec), "--out", str(out), "--quiet", *extra]


def saved_lines(out: Path) -> int:
    """Whole lines of episodes.jsonl: the episodes a rerun will not run again."""
    path = out / "episodes.jsonl"
    if not path.is_file():
        return 0
    whole = 0
    for line in path.read_bytes().split(b"\n"):
        try:
            json.loads(line)
            whole += 1
        except ValueError:
            pass
    return whole


def start_and_wait(command: list[str], out: Path, at_least: int, timeout_s: float = 120.0) -> subprocess.Popen:
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout_s
    while saved_lines(out) < at_least:
        assert process.poll() is None, f"the sweep ended early: {process.communicate()}"
        assert time.monotonic() < deadline, "the sweep saved too few episodes in time"
        time.sleep(0.05)
    return process


def final_rows(out: Path) -> list[dict]:
    _, rows, state = read_sweep_folder(out)
    assert state == "complete"
    return [{k: v for k, v in r.items() if k != "_timing"} for r in rows]


def _sweep_once(folder: Path) -> None:
    done = subprocess.run(sweep_command(spec_in(folder), folder / "out", "--jobs", "1"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.fixture
def reference_folder(tmp_path_factory) -> Path:
    """The folder of the same sweep, never interrupted: its spec and its ``out``, run once a
    session for every test here (read it, never write it)."""
    return build_once(tmp_path_factory, "sweep-resume-reference", _sweep_once)


@pytest.fixture
def reference(reference_folder) -> list[dict]:
    """The rows of the same sweep, never interrupted."""
    rows = final_rows(reference_folder / "out")
    assert [r["episode"] for r in rows] == list(range(EPISODES))
    return rows


def test_a_sweep_killed_outright_resumes_to_the_rows_of_an_uninterrupted_one(tmp_path, reference):
    spec, out = spec_in(tmp_path), tmp_path / "out"
    process = start_and_wait(sweep_command(spec, out, "--jobs", "1"), out, at_least=6)
    process.kill()  # SIGKILL: nothing runs after it
    process.wait()
    before = saved_lines(out)
    assert 6 <= before < EPISODES
    assert json.loads((out / "run.json").read_text())["state"] == "running"
    again = subprocess.run(sweep_command(spec, out, "--jobs", "1"), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"resuming in {out}: {before} of {EPISODES} episodes already saved" in again.stderr
    timing = json.loads((out / "timing.json").read_text())
    assert timing["episodes_run"] == EPISODES - before  # only the missing ones ran
    after = final_rows(out)
    print(
        f"\nSIGKILL after {before} of {EPISODES} episodes; the rerun ran {timing['episodes_run']}; "
        f"rows after: {len(after)}"
    )
    assert saved_lines(out) == len(after) == EPISODES  # nothing twice, nothing lost
    assert after == reference


def test_ctrl_c_stops_with_one_line_and_the_rerun_resumes(tmp_path, reference):
    spec, out = spec_in(tmp_path), tmp_path / "out"
    process = start_and_wait(sweep_command(spec, out, "--jobs", "2"), out, at_least=4)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    saved = saved_lines(out)
    assert err.strip().splitlines()[-1] == (
        f"navkit: interrupted by SIGINT: {saved} of {EPISODES} episodes saved in {out}; "
        "run the same command again to resume"
    )
    assert "Traceback" not in err
    again = subprocess.run(sweep_command(spec, out, "--jobs", "2"), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert final_rows(out) == reference


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def is_python_worker(pid: int) -> bool:
    try:
        command = (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ")
    except OSError:
        return False
    return b"resource_tracker" not in command


def test_a_killed_worker_of_the_local_pool_is_replaced_and_the_sweep_completes(tmp_path, reference):
    spec, out = spec_in(tmp_path), tmp_path / "out"
    process = start_and_wait(sweep_command(spec, out, "--jobs", "2"), out, at_least=3)
    workers = [pid for pid in children(process.pid) if is_python_worker(pid)]
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert "a worker process ended without a result" in err and "restarting the pool" in err
    assert final_rows(out) == reference


def test_a_lost_dask_worker_is_replaced_and_the_sweep_completes(tmp_path, reference):
    require_extra("distributed", "dask")
    spec, out = spec_in(tmp_path), tmp_path / "out"
    process = start_and_wait(sweep_command(spec, out, "--scheduler", "local", "--jobs", "2"), out, at_least=3)
    workers = [pid for pid in children(process.pid) if is_python_worker(pid)]
    assert workers, "no Dask worker process found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = process.communicate(timeout=180)
    assert process.returncode == 0, err
    assert final_rows(out) == reference


def test_a_changed_spec_in_the_same_folder_is_refused(tmp_path, reference_folder):
    shutil.copytree(reference_folder, tmp_path, dirs_exist_ok=True)  # a complete sweep of the spec
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    assert json.loads((out / "run.json").read_text())["state"] == "complete"
    spec.write_text(spec.read_text().replace(f"count = {TRIALS}", f"count = {TRIALS + 1}"))
    again = subprocess.run(sweep_command(spec, out, "--jobs", "1"), capture_output=True, text=True)
    assert again.returncode == 2
    line = again.stderr.strip()
    assert line.startswith(f"navkit: error: --out {out} holds another complete run: spec.trials differs: this run {{")
    assert f"count: {TRIALS + 1}}}, the folder's {{" in line and line.count(f"count: {TRIALS}}}") == 1
    assert line.endswith("give another --out, or --overwrite to replace it") and "\n" not in line
