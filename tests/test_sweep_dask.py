"""A sweep on Dask runs its episodes several to a task: the rule that sizes the tasks, the
rows of one process from a cluster the caller made (the path a dask-jobqueue cluster
takes), a stop in the middle of a group resumed with no episode lost or saved twice, and
the workers' configuration, for navkit's LocalCluster and for a batch job's script."""

from __future__ import annotations

import json
import logging
import math
import os
import subprocess
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st
from test_sweep import rows_without_timing, write_spec

from conftest import SHORT_ROOM, require_extra
from navkit.experiments import pool
from navkit.experiments.sweep import run as sweep_run
from navkit.experiments.sweep.run import run_sweep
from navkit.experiments.sweep.spec import SweepError, load_sweep_spec

# --- the size of a task -------------------------------------------------------------------------


def test_tasks_are_the_target_s_worth_of_episodes_and_shrink_toward_the_end():
    # 0.25 s episodes, a 2 s target: at most 8 a task; 58 episodes on 2 workers. Each task
    # takes min(8, ceil(left / 4)): left 58, 50, 42, 34 -> 8 each; 26 -> 7; 19 -> 5; 14 -> 4;
    # 10 -> 3; 7 -> 2; 5 -> 2; 3, 2, 1 -> 1.
    assert pool.task_sizes(0.25, 58, 2, target_s=2.0) == [8, 8, 8, 8, 7, 5, 4, 3, 2, 2, 1, 1, 1]


def test_episodes_longer_than_the_target_go_one_to_a_task():
    assert pool.task_sizes(3.0, 5, 4, target_s=2.0) == [1, 1, 1, 1, 1]


def test_few_episodes_on_many_workers_go_one_to_a_task():
    # ceil(left / (2 x 16)) is 1 for any left <= 32: no worker waits while another runs a group.
    assert pool.task_sizes(0.01, 20, 16, target_s=2.0) == [1] * 20


def test_episodes_that_take_no_time_are_bounded_by_the_workers_alone():
    # 40 on 1 worker: ceil(40/2) = 20, then ceil(20/2) = 10, 5, 3 (ceil 5/2), 1, 1.
    assert pool.task_sizes(0.0, 40, 1) == [20, 10, 5, 3, 1, 1]
    assert pool.task_sizes(0.5, 0, 3) == []


@given(
    unit_s=st.floats(min_value=0.0, max_value=100.0),
    units=st.integers(min_value=0, max_value=3000),
    workers=st.integers(min_value=1, max_value=64),
    target_s=st.floats(min_value=0.01, max_value=60.0),
)
def test_every_episode_is_in_one_task_and_no_task_is_over_its_bounds(unit_s, units, workers, target_s):
    sizes = pool.task_sizes(unit_s, units, workers, target_s=target_s)
    assert sum(sizes) == units and all(size >= 1 for size in sizes)
    assert sizes == sorted(sizes, reverse=True)  # larger first, the smallest last
    left = units
    for size in sizes:
        assert size <= max(1, math.ceil(left / (2 * workers)))
        if unit_s > 0:
            assert size == 1 or size * unit_s <= target_s * (1 + 1e-12)
        left -= size


@pytest.mark.parametrize(
    ("arguments", "named"),
    [
        ((-0.1, 10, 2), "unit_s"),
        ((float("nan"), 10, 2), "unit_s"),
        ((float("inf"), 10, 2), "unit_s"),
        ((0.1, -1, 2), "units"),
        ((0.1, 10, 0), "workers"),
    ],
)
def test_sizes_of_impossible_inputs_are_refused_naming_the_argument(arguments, named):
    with pytest.raises(ValueError, match=rf"^{named}: expected"):
        pool.task_sizes(*arguments)


def test_a_group_hands_back_what_finished_before_the_error_that_stopped_it():
    def run(task):
        if task == 3:
            raise RuntimeError("the third")
        return task, [{"square": task * task}]

    done, error = pool.run_group(run, [1, 2, 3, 4])
    assert [(key, rows) for key, rows, _ in done] == [(1, [{"square": 1}]), (2, [{"square": 4}])]
    assert all(seconds >= 0 for _, _, seconds in done)
    assert isinstance(error, RuntimeError) and str(error) == "the third"
    assert pool.run_group(run, [5])[1] is None


# --- on a cluster the caller made -------------------------------------------------------------------


def _cluster(workers: int):
    distributed = require_extra("distributed", "dask")
    return distributed.LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )


@pytest.mark.slow
def test_a_client_of_the_callers_cluster_gives_the_rows_and_tables_of_one_process_and_of_the_pool(
    tmp_path, registry, monkeypatch
):
    distributed = require_extra("distributed", "dask")
    spec = load_sweep_spec(
        write_spec(tmp_path, '"cost_terms.heading.weight" = [0.2, 0.8]', trials=3, scenario=SHORT_ROOM), registry
    )
    episodes = 3 * 3 * 2  # base point and two values, three trials, two planners
    sizes_asked: list[tuple[int, int]] = []

    def recording_sizes(unit_s, units, workers):
        # A generous target, so that groups of several episodes come even on a busy machine
        # where an episode of this room takes longer than the default target allows.
        sizes = pool.task_sizes(unit_s, units, workers, target_s=60.0)
        sizes_asked.append((units, workers))
        assert max(sizes) > 1, "the test needs groups of several episodes"
        return sizes

    monkeypatch.setattr(sweep_run, "task_sizes", recording_sizes)
    inline = run_sweep(spec, tmp_path / "inline", registry, jobs=1)
    in_pool = run_sweep(spec, tmp_path / "pool", registry, jobs=2)
    with _cluster(2) as cluster, distributed.Client(cluster) as client:
        on_dask = run_sweep(spec, tmp_path / "dask", registry, client=client)
        assert client.status == "running"  # the caller's client: navkit leaves it open
    # Two episodes for each of the 2 workers first, then the other 14 sized once.
    assert sizes_asked == [(episodes - 4, 2)]
    assert inline.ran == in_pool.ran == on_dask.ran == episodes
    reference = rows_without_timing(tmp_path / "inline")
    assert rows_without_timing(tmp_path / "pool") == reference
    assert rows_without_timing(tmp_path / "dask") == reference
    for name in ("episodes.csv", "episodes.parquet", "summary.json", "summary.md", "sweep.json"):
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "inline" / name).read_bytes(), name
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "inline" / name).read_bytes(), name
    timing = json.loads((tmp_path / "dask" / "timing.json").read_text())
    assert timing["jobs"] is None and timing["scheduler"] == cluster.scheduler_address


def test_a_client_and_a_scheduler_together_are_refused(tmp_path, registry):
    spec = load_sweep_spec(
        write_spec(tmp_path, '"cost_terms.heading.weight" = [0.2]', planners='["enhanced"]', trials=1), registry
    )
    with pytest.raises(SweepError, match="a Dask client or a scheduler, not both"):
        run_sweep(spec, tmp_path / "out", registry, scheduler="local", client=object())
    assert not (tmp_path / "out").exists()


class Stop(Exception):
    """Raised from the progress callback: the sweep stopped by its caller."""


@pytest.mark.slow
def test_a_sweep_stopped_inside_a_group_resumes_with_no_episode_lost_or_saved_twice(tmp_path, registry, monkeypatch):
    distributed = require_extra("distributed", "dask")
    # Groups bounded by the workers alone (a target no episode of this room reaches), so
    # that they are the same on a busy machine.
    monkeypatch.setattr(sweep_run, "task_sizes", lambda unit_s, units, workers: pool.task_sizes(0.0, units, workers))
    axes = '"cost_terms.heading.weight" = [0.2, 0.4, 0.6, 0.8]'
    spec = load_sweep_spec(
        write_spec(
            tmp_path, axes, planners='["enhanced"]', trials=6, extra="include_base = false", scenario=SHORT_ROOM
        ),
        registry,
    )
    episodes = 4 * 6
    run_sweep(spec, tmp_path / "inline", registry, jobs=1)
    # 2 workers: episodes 0-1 and 2-3 first, then 20 in groups of 5, 4, 3, 2, 2, 1, 1, 1, 1
    # (ceil(left / 4) each). Stopping once 5 are saved stops while the first of the groups
    # of 5 and 4 to return is being handed on: its first episode saved, the others not.
    stop_at = 5
    saved_when_stopped: list[int] = []

    def stop(saved: int, total: int) -> None:
        if saved == stop_at:
            saved_when_stopped.append(saved)
            raise Stop

    out = tmp_path / "dask"
    with _cluster(2) as cluster, distributed.Client(cluster) as client:
        with pytest.raises(Stop):
            run_sweep(spec, out, registry, client=client, progress=stop)
        lines = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
        assert len(lines) == stop_at and saved_when_stopped == [stop_at]
        notes: list[str] = []
        again = run_sweep(spec, out, registry, client=client, say=notes.append)
    assert f"resuming in {out}: {stop_at} of {episodes} episodes already saved" in notes
    assert again.resumed == stop_at and again.ran == episodes - stop_at
    numbers = [json.loads(line)["episode"] for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert sorted(numbers) == list(range(episodes))  # each episode once
    assert rows_without_timing(out) == rows_without_timing(tmp_path / "inline")


# --- the workers' configuration -------------------------------------------------------------------


@pytest.mark.slow
def test_navkits_local_cluster_starts_one_thread_workers_with_one_arena_and_no_profiler(monkeypatch):
    require_extra("distributed", "dask")
    import dask

    # A nanny sets its variables in the environment of the process that starts it, where
    # the workers of any later cluster inherit them: the other tests' clusters left Dask's
    # own MALLOC_TRIM_THRESHOLD_ here. navkit's command starts one cluster per process.
    for name in ("MALLOC_ARENA_MAX", "MALLOC_TRIM_THRESHOLD_"):
        monkeypatch.delenv(name, raising=False)

    with sweep_run.local_cluster(2) as cluster:
        from distributed import Client

        with Client(cluster) as client:
            assert list(client.nthreads().values()) == [1, 1]
            seen = client.run(
                lambda: (
                    os.environ.get("MALLOC_ARENA_MAX"),
                    os.environ.get("MALLOC_TRIM_THRESHOLD_"),
                    dask.config.get("distributed.worker.profile.enabled"),
                )
            )
    assert list(seen.values()) == [("1", None, False)] * 2
    # Set for the cluster's workers only, not left in this process's configuration.
    assert dask.config.get("distributed.worker.profile.enabled") is True


WORKER_SIDE = """
import json, os, dask, distributed.nanny
print(json.dumps({
    "profile": dask.config.get("distributed.worker.profile.enabled"),
    "pre_spawn": distributed.nanny._get_env_variables("distributed.nanny.pre-spawn-environ"),
}))
"""


def test_the_job_script_environment_configures_a_worker_as_navkits_local_cluster_does():
    require_extra("distributed", "dask")
    environment = {k: v for k, v in os.environ.items() if not k.startswith(("DASK_", "MALLOC_"))}
    prologue = "\n".join(sweep_run.worker_job_script_prologue())
    shell = subprocess.run(
        ["bash", "-c", f"{prologue}\nexec {sys.executable} -c '{WORKER_SIDE}'"],
        capture_output=True,
        text=True,
        env=environment,
        check=True,
    )
    seen = json.loads(shell.stdout)
    assert seen["profile"] is False
    # What the nanny sets before it starts the worker: one arena, no trim threshold, and
    # Dask's own defaults kept beside them (one OpenMP/BLAS thread).
    assert seen["pre_spawn"]["MALLOC_ARENA_MAX"] == "1"
    assert "MALLOC_TRIM_THRESHOLD_" not in seen["pre_spawn"]
    assert seen["pre_spawn"]["OMP_NUM_THREADS"] == "1"


def test_a_slurm_job_as_docs_sweeps_writes_it_runs_one_thread_workers_with_that_environment():
    jobqueue = require_extra("dask_jobqueue", "cluster")
    with jobqueue.SLURMCluster(
        cores=8,
        processes=8,
        memory="16GB",
        walltime="02:00:00",
        job_script_prologue=sweep_run.worker_job_script_prologue(),
        scheduler_options={"host": "127.0.0.1", "dashboard_address": None},
    ) as cluster:
        script = cluster.job_script()
    assert "--nthreads 1" in script and "--nworkers 8" in script
    assert "#SBATCH --cpus-per-task=8" in script
    for line in sweep_run.worker_job_script_prologue():
        assert line in script
