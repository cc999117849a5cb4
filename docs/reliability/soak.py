"""The soak of docs/reliability.md: many episodes, sweeps or recording reads in one process,
memory and open files sampled as they run; nothing may grow.

    python docs/reliability/soak.py [--episodes 1000] [--scenario case_ii] [--planner enhanced] [--every 50]
    python docs/reliability/soak.py --mode sweeps [--sweeps 200] [--trials 2] [--jobs 1] [--every 10] [--warmup 30]
    python docs/reliability/soak.py --mode replay [--reads 2000] [--episodes 50] [--pedestrians DIR] [--every 100]

``--mode episodes`` (the default) runs the episodes one after another in this process
(seeds 1, 2, ...; one planner built once and reset by each episode, as ``navkit compare``
does), with traces recorded (the default of ``run_episode``) so that their temporary files
are exercised too. Every ``--every`` episodes it prints the episode count, the resident set
size (VmRSS) and the peak (VmHWM) [MiB] from /proc/self/status, the open file descriptors
(/proc/self/fd) and the temporary files navkit holds, then a summary: the growth of RSS
from the first sample after warm-up to the last, and the largest number of open files seen.

``--mode sweeps`` runs ``--sweeps`` small sweeps one after another through the Python API
(:func:`navkit.experiments.sweep.spec.load_sweep_spec`, :func:`navkit.experiments.sweep.run.run_sweep`),
each from its own spec into its own run folder under a temporary directory: the 8 m room of tests/test_sweep.py
(4 obstacles), ``enhanced`` at two heading weights, ``--trials`` trials (2: 4 episodes a
sweep), each sweep with its own seeds (sweep n from seed 1 + (n - 1) x trials: 200 sweeps
of 2 trials use seeds 1-400), so the motion of every sweep is new. Every second sweep is
interrupted and resumed by running it again, in turn one of two ways:

- stopped mid-run: the progress callback raises what navkit's SIGINT handler raises
  (:class:`navkit.errors.SignalStop`) once half its episodes are saved, so ``run.json``
  still says ``"running"`` (and, with ``--jobs 2``, the pool's workers are terminated);
- cut back: the sweep runs to the end, then ``episodes.jsonl`` is cut to its first half of
  lines and half of the next (a line cut short, as by a power cut).

While each run holds its folder the lock is checked to be taken (a second lock on the
folder is refused), after it, released (a second lock is taken and given back), and the
rerun must resume exactly the episodes saved. (A rerun that navkit refuses as another run
because its code on disk changed in between, an edit of the checkout, is said and run
again from the start.) Every ``--every`` sweeps it prints the sweeps done, the episodes
run, VmRSS, VmHWM, the open file descriptors, the threads (Threads of /proc/self/status)
and the child processes; RSS growth is counted from the first sample after ``--warmup``
sweeps (30: RSS climbs over the first sweeps, then holds). At the end every run folder is
checked complete (run.json ``"complete"``, every episode once, every output file there)
and free (no holder's note, a new lock on it can be taken). ``--jobs 1`` (the default)
runs the episodes in this process, ``--jobs 2`` in a local process pool started for each
run.

``--mode replay`` reads the ETH/UCY recordings (``--pedestrians``, else
NAVKIT_PEDESTRIANS_DIR, else ../shared/data/pedestrians beside the checkout; navkit does not
ship them) with :func:`navkit.io.pedestrians.read_obsmat` ``--reads`` times, going round the
files (each read checked to give the same arrays as the file's first), sampled every
``--every`` reads; then runs ``--episodes`` episodes (seeds 1, 2, ...) of the zara01 crossing
of docs/people.md (``--recording univ``: its univ crossing), whose ``replay`` motion model
reads the recording again for each trial, with ``--planner`` and traces recorded, sampled
every ``--replay-every`` episodes. Its summary gives each phase's growth of RSS.

Every mode ends with the figures of its summary; open file descriptors that were not open
at the first sample after warm-up are named. Any failed check is printed, and the script
exits with status 1.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
RECORDINGS = ("eth", "hotel", "univ", "zara01", "zara02")
ANNOTATION_STEP_S = 0.4  # every ETH/UCY set (docs/noise/accuracy.py)

#: The room of tests/test_sweep.py: 4 obstacles turning every second in an 8 m room.
SMALL_SCENARIO = (ROOT / "tests" / "small_crossing.toml").read_text()
SWEEP_SPEC = """description = "soak sweep {number}"
scenario = "small.toml"
planners = ["enhanced"]
include_base = false
[trials]
seed = {seed}
count = {trials}
[axes]
"cost_terms.heading.weight" = [0.2, 0.4]
"""


def people_crossings() -> dict[str, tuple[str, str]]:
    """The crossings of recorded pedestrians of docs/people.md, as docs/people/run.py writes
    them: {"zara01_crossing": (recording file, scenario text with {file} to fill), ...}."""
    import importlib.util

    run_py = Path(__file__).resolve().parents[1] / "people" / "run.py"
    spec = importlib.util.spec_from_file_location("navkit_docs_people_run", run_py)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.REPLAYS


def status_count(key: str) -> int:
    """The number on line ``key`` of /proc/self/status (VmRSS, VmHWM in kB; Threads), -1 if none."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return -1


def status_mib(key: str) -> float:
    """:func:`status_count` of a size in kB, in MiB (NaN if none)."""
    count = status_count(key)
    return float("nan") if count < 0 else count / 1024


def children() -> int:
    """This process's child processes (live or not yet reaped), from /proc/self/task/*/children."""
    count = 0
    for task in Path("/proc/self/task").iterdir():
        try:
            count += len((task / "children").read_text().split())
        except OSError:
            pass
    return count


def open_files() -> dict[str, str]:
    """The open file descriptors: number -> what it is (a path, pipe:[...], socket:[...])."""
    found = {}
    for fd in os.listdir("/proc/self/fd"):
        try:
            found[fd] = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:  # the descriptor listdir itself had open
            pass
    return found


def sample(count: int, *more: int) -> tuple:
    """(count, VmRSS, VmHWM, open fds, threads, children, *more)."""
    return (
        count,
        status_mib("VmRSS"),
        status_mib("VmHWM"),
        len(os.listdir("/proc/self/fd")),
        status_count("Threads"),
        children(),
        *more,
    )


def print_sample(row: tuple) -> None:
    print(
        f"{row[0]:8d}  {row[1]:7.1f}  {row[2]:8.1f}  {row[3]:8d}  {row[4]:7d}  {row[5]:8d}"
        + "".join(f"  {v:8d}" for v in row[6:]),
        flush=True,
    )


def warm_index(samples: list[tuple], warmup: int = 0) -> int:
    """The first sample after warm-up: the first after the first, and after ``warmup`` counts."""
    return next((i for i, s in enumerate(samples) if i >= 1 and s[0] >= warmup), len(samples) - 1)


def growth(samples: list[tuple], unit: str, warmup: int = 0) -> str:
    """RSS from the first sample after warm-up to the last, the peak, open files, threads, children."""
    warm = samples[warm_index(samples, warmup)]
    last = samples[-1]
    return (
        f"RSS {warm[1]:.1f} MiB after {warm[0]} {unit}, {last[1]:.1f} MiB after {last[0]} "
        f"({last[1] - warm[1]:+.1f} MiB); "
        f"peak {last[2]:.1f} MiB; open files {min(s[3] for s in samples)}-{max(s[3] for s in samples)}; "
        f"threads {min(s[4] for s in samples)}-{max(s[4] for s in samples)}; "
        f"children at most {max(s[5] for s in samples)}"
    )


def new_files(before: dict[str, str], after: dict[str, str]) -> list[str]:
    return [
        f"fd {fd} -> {target}"
        for fd, target in sorted(after.items(), key=lambda kv: int(kv[0]))
        if before.get(fd) != target
    ]


# --- episodes ------------------------------------------------------------------------------


def soak_episodes(args: argparse.Namespace) -> int:
    args.episodes = 1000 if args.episodes is None else args.episodes
    args.every = 50 if args.every is None else args.every
    registry = navkit.load_plugins().registry
    scenario = load_scenario(args.scenario, registry)
    planner = local_planner_for(args.planner, scenario, registry)
    samples = []
    started = time.perf_counter()
    print("episodes  rss_mib  peak_mib  open_fds  ticks")
    ticks = 0
    for episode in range(1, args.episodes + 1):
        result = run_episode(scenario, planner, registry, seed=episode)
        ticks += result.metrics["ticks"]
        del result
        if episode % args.every == 0 or episode == 1:
            row = (episode, status_mib("VmRSS"), status_mib("VmHWM"), len(os.listdir("/proc/self/fd")), ticks)
            samples.append(row)
            print(f"{row[0]:8d}  {row[1]:7.1f}  {row[2]:8.1f}  {row[3]:8d}  {row[4]}", flush=True)
    elapsed = time.perf_counter() - started
    warm = samples[1] if len(samples) > 1 else samples[0]
    last = samples[-1]
    print(
        f"{args.episodes} episodes ({ticks} ticks) of {args.scenario} with {args.planner} in {elapsed:.0f} s; "
        f"RSS {warm[1]:.1f} MiB after {warm[0]} episodes, {last[1]:.1f} MiB after {last[0]} "
        f"({last[1] - warm[1]:+.1f} MiB); peak {last[2]:.1f} MiB; "
        f"open files {min(s[3] for s in samples)}-{max(s[3] for s in samples)}"
    )
    return 0


# --- sweeps --------------------------------------------------------------------------------


def whole_lines(path: Path) -> int:
    """The lines of a log that read as JSON: the episodes a rerun will not run again."""
    if not path.is_file():
        return 0
    count = 0
    for line in path.read_bytes().split(b"\n"):
        try:
            json.loads(line)
            count += 1
        except ValueError:
            pass
    return count


def lock_free(folder: Path) -> bool:
    """Whether a new lock on ``folder`` can be taken (then given back)."""
    from navkit.experiments.runstore import FolderLock
    from navkit.io.atomic import OutputError

    lock = FolderLock(folder)
    try:
        lock.acquire()
    except OutputError:
        return False
    lock.release()
    return True


def soak_sweeps(args: argparse.Namespace) -> int:
    from navkit.errors import SignalStop
    from navkit.experiments.runstore import HOLDER, read_manifest
    from navkit.experiments.sweep.report import EPISODE_LOG, SWEEP_OUTPUTS, parquet_available, read_sweep_folder
    from navkit.experiments.sweep.run import run_sweep
    from navkit.experiments.sweep.spec import load_sweep_spec
    from navkit.io.atomic import OutputError

    args.every = 10 if args.every is None else args.every
    registry = navkit.load_plugins().registry
    episodes = 2 * args.trials  # two heading weights, no base point
    half = episodes // 2
    problems: list[str] = []
    counts = {"ran": 0, "resumed": 0, "stopped": 0, "cut": 0, "held": 0, "code_changed": 0}
    samples: list[tuple] = []
    folders: list[Path] = []
    with tempfile.TemporaryDirectory(prefix="navkit-soak-") as tmp:
        base = Path(tmp)
        (base / "small.toml").write_text(SMALL_SCENARIO)
        (base / "runs").mkdir()
        started = time.perf_counter()
        print("  sweeps  rss_mib  peak_mib  open_fds  threads  children  episodes")
        for number in range(1, args.sweeps + 1):
            spec_path = base / f"sweep_{number:04d}.toml"
            spec_path.write_text(
                SWEEP_SPEC.format(number=number, seed=1 + (number - 1) * args.trials, trials=args.trials)
            )
            out = base / "runs" / f"sweep_{number:04d}"
            folders.append(out)
            how = None if number % 2 else ("stop" if number % 4 == 2 else "cut")
            notes: list[str] = []
            checked = [False]

            def progress(
                saved: int,
                total: int,
                stop: bool = how == "stop",
                checked: list[bool] = checked,
                out: Path = out,
                number: int = number,
            ) -> None:
                if not checked[0]:  # the run holds its folder: a second lock is refused
                    checked[0] = True
                    if lock_free(out):
                        problems.append(f"sweep {number}: its folder's lock was not held while it ran")
                    else:
                        counts["held"] += 1
                if stop and saved >= half and saved < total:
                    raise SignalStop("SIGINT", 130)

            spec = load_sweep_spec(spec_path, registry)
            try:
                done = run_sweep(spec, out, registry, jobs=args.jobs, say=notes.append, progress=progress)
            except SignalStop:
                counts["stopped"] += 1
                counts["ran"] += whole_lines(out / EPISODE_LOG)  # what the stopped run saved
                state = (read_manifest(out)[0] or {}).get("state")
                if state != "running":
                    problems.append(f"sweep {number}: stopped, run.json says {state!r}, not 'running'")
            else:
                counts["ran"] += done.ran
                if (done.resumed, done.ran) != (0, episodes):
                    problems.append(
                        f"sweep {number}: first run resumed {done.resumed} and ran {done.ran} of {episodes} episodes"
                    )
                if how == "cut":
                    log = out / EPISODE_LOG
                    lines = log.read_bytes().split(b"\n")
                    log.write_bytes(
                        b"".join(line + b"\n" for line in lines[:half]) + lines[half][: len(lines[half]) // 2]
                    )
                    counts["cut"] += 1
            if how is not None:
                if not lock_free(out):
                    problems.append(
                        f"sweep {number}: the lock was still held after the "
                        f"{'stopped' if how == 'stop' else 'first'} run"
                    )
                saved = whole_lines(out / EPISODE_LOG)
                checked[0] = False
                fresh = False
                try:
                    again = run_sweep(
                        load_sweep_spec(spec_path, registry),
                        out,
                        registry,
                        jobs=args.jobs,
                        say=notes.append,
                        progress=lambda saved, total: progress(saved, total, stop=False),
                    )
                except OutputError as exc:
                    if "code of " not in str(exc):
                        raise
                    # The checkout's code was edited on disk between the run and its rerun: the
                    # rerun is rightly another run. Said, and the sweep run again from the start.
                    print(f"sweep {number}: {exc}", flush=True)
                    counts["code_changed"] += 1
                    checked[0], fresh, saved = False, True, 0
                    again = run_sweep(
                        load_sweep_spec(spec_path, registry),
                        out,
                        registry,
                        jobs=args.jobs,
                        say=notes.append,
                        overwrite=True,
                        progress=lambda saved, total: progress(saved, total, stop=False),
                    )
                counts["ran"] += again.ran
                counts["resumed"] += again.resumed
                if (again.resumed, again.ran) != (saved, episodes - saved) or not (fresh or 0 < saved < episodes):
                    problems.append(
                        f"sweep {number}: {saved} episodes saved, the rerun resumed {again.resumed} and ran {again.ran}"
                    )
                if saved and not any(note.startswith(f"resuming in {out}: {saved} of {episodes}") for note in notes):
                    problems.append(f"sweep {number}: the rerun did not say it resumed ({notes})")
            if not lock_free(out):
                problems.append(f"sweep {number}: the lock was still held after the sweep")
            unexpected = [note for note in notes if not note.startswith("resuming in ")]
            if unexpected:
                problems.append(f"sweep {number} said: {unexpected}")
            del spec, notes
            if number % args.every == 0 or number == 1:
                samples.append(sample(number, counts["ran"]))
                print_sample(samples[-1])
                if len(samples) - 1 == warm_index(samples, args.warmup):
                    files_warm = open_files()
        elapsed = time.perf_counter() - started
        files_end = open_files()

        outputs = [name for name in SWEEP_OUTPUTS if name != "episodes.parquet" or parquet_available()]
        complete = free = 0
        for out in folders:
            try:
                _, rows, state = read_sweep_folder(out)
            except Exception as exc:  # noqa: BLE001 - a soak reports every folder that fails
                problems.append(f"{out.name}: cannot be read back: {exc}")
                continue
            missing = [name for name in outputs if not (out / name).is_file()]
            errors = sum(bool(r.get("error")) for r in rows)
            if (
                state == "complete"
                and sorted(r["episode"] for r in rows) == list(range(episodes))
                and not missing
                and not errors
            ):
                complete += 1
            else:
                problems.append(
                    f"{out.name}: state {state}, episodes {sorted(r['episode'] for r in rows)}, "
                    f"missing {missing}, {errors} error rows"
                )
            if (out / HOLDER).exists():
                problems.append(f"{out.name}: the holder's note {HOLDER} is still there")
            elif lock_free(out):
                free += 1
            else:
                problems.append(f"{out.name}: its lock is still held")
    interrupted = counts["stopped"] + counts["cut"]
    print(
        f"{args.sweeps} sweeps of {episodes} episodes (small_crossing, enhanced at 2 heading weights, "
        f"{args.trials} trials) "
        f"with jobs={args.jobs} in {elapsed:.0f} s: {counts['ran']} episodes run, {interrupted} sweeps interrupted "
        f"({counts['stopped']} stopped mid-run, {counts['cut']} cut back) and resumed "
        f"({counts['resumed']} episodes resumed); "
        f"{growth(samples, 'sweeps', args.warmup)}"
    )
    print(
        f"run folders complete {complete}/{len(folders)}; locks free {free}/{len(folders)}; "
        f"held while running {counts['held']}/{len(folders) + interrupted + counts['code_changed']} runs"
        + (
            f"; {counts['code_changed']} reruns refused as another run, navkit's code having changed on disk, "
            "and run again from the start"
            if counts["code_changed"]
            else ""
        )
    )
    return report(problems, new_files(files_warm, files_end))


# --- replay --------------------------------------------------------------------------------


def fingerprint(recording) -> str:
    h = hashlib.sha256(recording.ids.tobytes())
    h.update(repr((recording.frame_rate_hz, recording.frame_step)).encode())
    for times, xy in recording.tracks:
        h.update(times.tobytes())
        h.update(xy.tobytes())
    return h.hexdigest()


def soak_replay(args: argparse.Namespace) -> int:
    from navkit.io.pedestrians import read_obsmat

    args.every = 100 if args.every is None else args.every
    args.episodes = 50 if args.episodes is None else args.episodes
    folder = Path(
        args.pedestrians or os.environ.get("NAVKIT_PEDESTRIANS_DIR") or ROOT.parent / "shared" / "data" / "pedestrians"
    ).resolve()
    files = [folder / f"{name}.obsmat.txt" for name in RECORDINGS if (folder / f"{name}.obsmat.txt").is_file()]
    if not files or not (folder / f"{args.recording}.obsmat.txt").is_file():
        print(
            f"soak.py: no ETH/UCY recordings ({args.recording} among them) in {folder}; give --pedestrians DIR "
            "or set NAVKIT_PEDESTRIANS_DIR",
            file=sys.stderr,
        )
        return 2
    problems: list[str] = []
    first: dict[Path, str] = {}
    reads: list[tuple] = []
    started = time.perf_counter()
    print(f"reading {', '.join(p.name for p in files)} from {folder}")
    print("   reads  rss_mib  peak_mib  open_fds  threads  children")
    for number in range(1, args.reads + 1):
        path = files[(number - 1) % len(files)]
        digest = fingerprint(read_obsmat(path, annotation_step_s=ANNOTATION_STEP_S))
        if first.setdefault(path, digest) != digest:
            problems.append(f"read {number} of {path.name} gave other arrays than its first read")
        if number % args.every == 0 or number == 1:
            reads.append(sample(number))
            print_sample(reads[-1])
            if len(reads) == 2:
                files_warm = open_files()
    read_s = time.perf_counter() - started
    files_reads = open_files()

    registry = navkit.load_plugins().registry
    episodes: list[tuple] = []
    ticks = 0
    outcomes: dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="navkit-soak-") as tmp:
        scenario_path = Path(tmp) / f"{args.recording}_crossing.toml"
        recording, text = people_crossings()[f"{args.recording}_crossing"]
        scenario_path.write_text(text.format(file=folder / recording))
        scenario = load_scenario(scenario_path, registry)
        planner = local_planner_for(args.planner, scenario, registry)
        started = time.perf_counter()
        print(f"replay episodes of {scenario.name} with {args.planner}")
        print("episodes  rss_mib  peak_mib  open_fds  threads  children     ticks")
        for episode in range(1, args.episodes + 1):
            result = run_episode(scenario, planner, registry, seed=episode)
            ticks += result.metrics["ticks"]
            outcomes[result.metrics["outcome"]] = outcomes.get(result.metrics["outcome"], 0) + 1
            del result
            if episode % args.replay_every == 0 or episode == 1:
                episodes.append(sample(episode, ticks))
                print_sample(episodes[-1])
                if len(episodes) == 2:
                    files_episodes = open_files()
        episode_s = time.perf_counter() - started
    files_end = open_files()
    print(f"{args.reads} reads of {len(files)} recordings in {read_s:.0f} s: {growth(reads, 'reads')}")
    print(
        f"{args.episodes} replay episodes ({ticks} ticks) of {scenario.name} with {args.planner} in {episode_s:.0f} s "
        f"({', '.join(f'{n} {k}' for k, n in sorted(outcomes.items()))}): {growth(episodes, 'episodes')}"
    )
    grew = new_files(files_warm if len(reads) > 1 else {}, files_reads)
    grew += new_files(files_episodes if len(episodes) > 1 else files_reads, files_end)
    return report(problems, grew)


def report(problems: list[str], grew: list[str]) -> int:
    if grew:
        print("open since the first sample after warm-up: " + "; ".join(grew))
    for problem in problems:
        print(f"FAILED: {problem}")
    return 1 if problems else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mode", choices=("episodes", "sweeps", "replay"), default="episodes")
    parser.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="episodes (default 1000); replay episodes in --mode replay (default 50)",
    )
    parser.add_argument("--scenario", default="case_ii")
    parser.add_argument("--planner", default="enhanced")
    parser.add_argument(
        "--every", type=int, default=None, help="sample every N episodes (50), sweeps (10) or reads (100)"
    )
    parser.add_argument("--sweeps", type=int, default=200, help="--mode sweeps: how many sweeps")
    parser.add_argument("--trials", type=int, default=2, help="--mode sweeps: trials a sweep (2 heading weights each)")
    parser.add_argument(
        "--jobs", type=int, default=1, help="--mode sweeps: 1 (in this process) or a local pool of N workers"
    )
    parser.add_argument(
        "--warmup", type=int, default=30, help="--mode sweeps: sweeps of warm-up before RSS growth is counted"
    )
    parser.add_argument("--reads", type=int, default=2000, help="--mode replay: reads of the recordings")
    parser.add_argument(
        "--pedestrians", default=None, help="--mode replay: folder of the ETH/UCY obsmat files (not shipped)"
    )
    parser.add_argument(
        "--recording", choices=("zara01", "univ"), default="zara01", help="--mode replay: the crossing replayed"
    )
    parser.add_argument("--replay-every", type=int, default=5, help="--mode replay: sample every N replay episodes")
    args = parser.parse_args()
    if args.mode == "sweeps" and args.trials < 1:
        parser.error("--trials: expected at least 1")
    return {"episodes": soak_episodes, "sweeps": soak_sweeps, "replay": soak_replay}[args.mode](args)


if __name__ == "__main__":
    sys.exit(main())
