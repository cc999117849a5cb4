"""The commands of the ``navkit`` command line, one ``cmd_<name>`` function each
(:func:`navkit.cli.main.main` calls the one the parser chose). Errors navkit raises on
purpose (bad files, unknown names, failing plugins) are printed by ``main`` as one
message, without a traceback, and exit with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import shutil
import signal
import sys
import textwrap
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit

import navkit
from navkit import kernels
from navkit.assembly.composition import (
    composition_digest,
    composition_table,
    parse_component_spec,
    preset_names,
    read_composition,
)
from navkit.assembly.loading import Plugins, load_plugins
from navkit.assembly.registry import describe_parameters
from navkit.cli.parser import version_text
from navkit.errors import NavkitError, RunInterrupted, SignalStop, stop_on_signal
from navkit.experiments.benchmark import run_benchmark, write_benchmark_report
from navkit.experiments.compare import (
    COMPARE_OUTPUTS,
    check_comparison,
    compare,
    local_planner_for,
    planner_label,
    progress_bar,
    trial_table,
    with_sensors,
    write_comparison,
)
from navkit.experiments.figures import save_animation, save_trajectory, save_trial_chart
from navkit.experiments.pool import WorkerLost, default_jobs
from navkit.experiments.prediction_eval import evaluate_predictors
from navkit.experiments.progress import Progress
from navkit.experiments.provenance import run_inputs
from navkit.experiments.records import contact_sentence, episode_document
from navkit.experiments.runstore import (
    MANIFEST,
    FolderLock,
    RunStore,
    check_file_outside_run_folders,
    check_output_folder,
    default_run_folder,
    remove_outputs,
    run_digest,
    saved_units,
    task_digest,
    took_over_text,
)
from navkit.experiments.sweep.report import EPISODE_LOG, write_report
from navkit.experiments.sweep.run import run_sweep, sweep_run_identity
from navkit.experiments.sweep.spec import load_sweep_spec
from navkit.io.atomic import (
    OutputError,
    WriteFailed,
    atomic_write,
    atomic_write_text,
    finite_json,
)
from navkit.io.digests import file_digest
from navkit.sim.budget import Budget, BudgetExceeded
from navkit.sim.episode import run_episode
from navkit.sim.motion import base_seed, generate_obstacle_motion, trial_seed
from navkit.sim.scenario import (
    load_scenario,
    resolve_scenario_source,
    scenario_table,
)
from navkit.testing.check_plugin import check_plugin


def _plugins_from(args: argparse.Namespace) -> Plugins:
    return load_plugins(load_external=False if args.no_external_plugins else None)


@contextlib.contextmanager
def _document_stdout(json_mode: bool) -> Iterator[Any]:
    """Under ``--json`` standard output carries only the document: whatever else is
    printed meanwhile (a plugin's ``print``, at import or at run time) goes to standard
    error. Yields the stream to write the document to (standard output either way)."""
    document = sys.stdout
    if not json_mode:
        yield document
        return
    with contextlib.redirect_stdout(sys.stderr):
        yield document


def cmd_plugins(args: argparse.Namespace) -> int:
    """List every registered component; with --json, every parameter of each too."""
    with _document_stdout(args.json) as document_out:
        return _list_plugins(args, document_out)


def _list_plugins(args: argparse.Namespace, document_out: Any) -> int:

    plugins = _plugins_from(args)
    if args.json:
        rows = [
            {
                "kind": info.kind,
                "name": info.name,
                "plugin": info.plugin,
                "module": info.module,
                "distribution": info.distribution or "(in-process)",
                "summary": info.summary,
                "unit": getattr(info.target, "unit", None) if info.kind == "cost_term" else None,
                "parameters": describe_parameters(info),
            }
            for info in plugins.registry
        ]

        # JSON has no infinity: a non-finite default is written as TOML spells it ("inf").
        document = finite_json({"navkit": version_text(), "components": rows}, _toml_spelling)
        json.dump(document, document_out, indent=2, allow_nan=False)
        document_out.write("\n")
        return 0
    width = _terminal_width()
    kind = None
    for info in plugins.registry:
        if info.kind != kind:
            print(f"{'' if kind is None else chr(10)}{info.kind.replace('_', ' ')}s:")
            kind = info.kind
        where = f"({_short_module(info)}, {info.distribution or 'in-process'})"
        line = f"  {info.name}  {where}"
        print(
            line if len(line) <= width else f"  {info.name}\n{_wrapped(where, width, '    ')}"
        )  # too long: where goes below
        if info.summary:
            print(_wrapped(info.summary, width, "      "))
    print(
        "\n"
        + _wrapped(
            f"{len(plugins.registry)} components from {len(plugins.sources)} plugins; "
            "parameters: navkit plugins --json",
            width,
            "",
        )
    )
    return 0


def _toml_spelling(value: float) -> str:
    """A non-finite float as TOML writes it: "inf", "-inf", "nan"."""
    return "nan" if value != value else ("inf" if value > 0 else "-inf")


def _terminal_width() -> int:

    return max(40, min(100, shutil.get_terminal_size((80, 24)).columns))


def _wrapped(text: str, width: int, indent: str) -> str:
    """``text`` wrapped to ``width`` at word boundaries (never cut mid-word), indented."""

    return textwrap.fill(
        text, width, initial_indent=indent, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False
    )


def _short_module(info: Any) -> str:
    """Where a component is defined, briefly: its module, or for a scenario file its folder
    and name (``scenarios/case_ii.toml``), never a whole site-packages path."""
    if info.kind != "scenario":
        return info.module
    path = Path(info.module)
    return f"{path.parent.name}/{path.name}"


def cmd_presets(args: argparse.Namespace) -> int:
    """The planner presets with their descriptions."""

    width = _terminal_width()
    names = preset_names()
    for name in names:
        print(name)
        description = read_composition(name).table.get("description", "")
        if description:
            print(_wrapped(description, width, "    "))
    print("\n" + _wrapped(f"{len(names)} presets; the whole of one: navkit show preset NAME", width, ""))
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    """The registered scenarios with their descriptions."""
    registry = _plugins_from(args).registry
    width = _terminal_width()
    infos = [info for info in registry if info.kind == "scenario"]
    for info in infos:
        print(info.name)
        print(_wrapped(info.summary, width, "    "))
    print(
        "\n"
        + _wrapped(
            f"{len(infos)} scenarios; the whole of one: navkit show scenario NAME; where each is: navkit plugins",
            width,
            "",
        )
    )
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    """A preset or scenario, fully resolved, as TOML that loads back to the same thing."""

    registry = _plugins_from(args).registry
    if args.what == "preset":
        resolved = read_composition(args.name)
        table = composition_table(resolved.build(registry), registry)
        chain = " extends ".join(str(p) for p in resolved.chain)
        header = f"# {chain}\n" if len(resolved.chain) > 1 else f"# {resolved.path}\n"
    else:
        scenario = load_scenario(args.name, registry)
        table = scenario_table(scenario, registry)
        header = f"# {scenario.source}\n"
    note = "# fully resolved by navkit show: every default written out\n"
    sys.stdout.write(header + note + tomlkit.dumps(table))
    return 0


def cmd_check_plugin(args: argparse.Namespace) -> int:
    """Run the conformance suite on every component a plugin registers."""

    return check_plugin(args.target, sys.stdout)


def cmd_benchmark(args: argparse.Namespace) -> int:
    """Time planning ticks."""

    if args.json is not None and not Path(args.json).resolve().parent.is_dir():
        raise NavkitError(f"--json {args.json}: cannot write: no such directory {str(Path(args.json).parent)!r}")
    if args.json is not None:
        check_file_outside_run_folders(Path(args.json), "--json")
    try:
        kernels.use_kernel(args.kernel)
    except (ValueError, ImportError) as exc:
        raise NavkitError(f"--kernel: {exc}") from None

    report = run_benchmark(
        presets=args.presets,
        obstacles=args.obstacles,
        ticks=args.ticks,
        seed=args.seed,
        registry=_plugins_from(args).registry,
        stream=sys.stdout,
        arena_m=args.arena_m,
        candidates=args.candidates,
        progress=None if args.quiet else Progress("ticks", sys.stderr),
    )
    if args.json is not None:
        write_benchmark_report(report, args.json)
        print(f"wrote {args.json}")
    else:
        print("wrote nothing: give --json FILE to keep the report")
    return 0


def _stem(source: str) -> str:
    """A scenario's or spec's name in a default folder's name: a file's stem, a shipped name as it is."""
    return Path(source).stem


def cmd_run(args: argparse.Namespace) -> int:
    """One episode: episode.json, timing.json, trace.npz, trajectory.png (and a GIF)."""

    plugins = _plugins_from(args)
    scenario = with_sensors(load_scenario(args.scenario, plugins.registry), args.sensor, plugins.registry)
    planner = local_planner_for(args.planner, scenario, plugins.registry)
    seed = scenario.seed if args.seed is None else args.seed
    out = Path(args.out) if args.out is not None else _run_folder(args, scenario, planner, seed, plugins)
    check_output_folder(out)  # before any work
    if (out / MANIFEST).is_file():
        raise OutputError(
            f"--out {out} holds the run folder of another command ({MANIFEST}): navkit run would replace "
            "files of it (timing.json); give another --out"
        )
    lock = FolderLock(out)
    took_over = lock.acquire()
    try:
        if took_over is not None:
            print(took_over_text(out, took_over), file=sys.stderr)
        return _run_and_write(args, out, plugins, scenario, planner, seed)
    finally:
        lock.release()


def _run_folder(args: argparse.Namespace, scenario: Any, planner: Any, seed: int, plugins: Plugins) -> Path:
    """``navkit run``'s default folder (:func:`default_run_folder`): what defines its episode
    (as a comparison's identity, with its one planner and seed), so that another episode
    never replaces this one's files."""

    identity = _run_identity(
        "run",
        args,
        plugins.registry,
        scenario,
        [planner.composition],
        planner=args.planner,
        planner_sha256=composition_digest(args.planner),
        seed=seed,
    )
    return default_run_folder("run", _stem(args.scenario), identity)


def _run_identity(
    command: str, args: argparse.Namespace, registry: Any, scenario: Any, compositions: list[Any], **own: Any
) -> dict[str, Any]:
    """What makes two runs of ``command`` the same: the arguments that change results
    (``own``: the command's, between the scenario and the sensors), the content of every
    file they name (presets and shipped scenarios resolved to theirs), of every file their
    components read (recordings) and the code of the plugins that provide them."""

    return {
        "command": command,
        "navkit": navkit.__version__,
        "scenario": args.scenario,
        "scenario_sha256": file_digest(resolve_scenario_source(args.scenario, registry)),
        **own,
        "sensors": list(args.sensor or []),
        "external_plugins": not args.no_external_plugins,
        **run_inputs([scenario], compositions, registry),
    }


def _run_and_write(
    args: argparse.Namespace, out: Path, plugins: Plugins, scenario: Any, planner: Any, seed: int
) -> int:
    """The episode of ``navkit run`` and its files, into ``out`` (locked by the caller)."""

    label = planner_label(args.planner)

    try:
        result = run_episode(
            scenario,
            planner,
            plugins.registry,
            seed=seed,
            plugins=plugins,
            planner_name=label,
            progress=None if args.quiet else Progress("ticks", sys.stderr),
            budget=_budget(args),
        )
    except BudgetExceeded as exc:
        raise BudgetExceeded(f"{exc}; nothing written to {out}") from None
    document = episode_document(scenario, args.scenario, label, args.planner, seed, result)
    remove_outputs(out, ["trajectory.gif"])  # a GIF of an earlier episode never stays beside this one
    atomic_write_text(out / "episode.json", json.dumps(document, indent=2) + "\n")
    atomic_write_text(out / "timing.json", json.dumps(result.timing, indent=2) + "\n")
    trace = result.trace.arrays()
    atomic_write(out / "trace.npz", lambda p: np.savez_compressed(p, **trace))
    title = f"{label} (seed {seed}): {document['outcome']}"
    contacts = document["contacts"]
    figure = atomic_write(
        out / "trajectory.png", lambda p: save_trajectory(p, scenario, [(title, trace, document["outcome"], contacts)])
    )
    written = [out / "episode.json", out / "timing.json", out / "trace.npz", figure]
    if args.gif:
        gif_title = f"{scenario.name}, {label}, seed {seed}"
        frames = None if args.quiet else Progress("GIF frames", sys.stderr)
        written.append(
            atomic_write(
                out / "trajectory.gif",
                lambda p: save_animation(
                    p,
                    scenario,
                    trace,
                    gif_title,
                    contacts=contacts,
                    outcome=document["outcome"],
                    time_axis=planner.time_axis,
                    progress=frames,
                ),
            )
        )
    arrival = "" if document["arrival_time_s"] is None else f" at {document['arrival_time_s']:.1f} s"
    clearance = "no obstacle" if document["min_clearance_m"] is None else f"{document['min_clearance_m']:.3f} m"
    print(
        f"{scenario.name} / {label} / seed {seed}: {document['outcome']}{arrival}; path "
        f"{document['path_length_m']:.2f} m, "
        f"min clearance {clearance}, planning median {result.timing['planning_median_ms']:.2f} ms"
    )
    for contact in document["contacts"]:
        print(contact_sentence(contact))
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Paired trials: the table, results.json, timing.json, trials.csv and figures."""

    registry = _plugins_from(args).registry
    # Everything checked before run.json is written: a run refused for a bad scenario leaves
    # no record that would make the fixed command "another command's".
    scenario, planners = check_comparison(args.scenario, args.planners, registry, args.sensor)
    args.figure_trials = figure_trials(args.figure_trials, args.trials)
    base_seed(scenario, args.seed, args.trials)  # every trial's seed within what every output stores
    identity = _run_identity(
        "compare",
        args,
        registry,
        scenario,
        [p.composition for p in planners],
        planners=list(args.planners),
        planners_sha256=[composition_digest(p) for p in args.planners],
        trials=args.trials,
        seed=args.seed,
    )
    run = run_digest(identity)
    out = Path(args.out) if args.out is not None else default_run_folder("compare", _stem(args.scenario), identity)

    def proof(trial: int) -> str | None:
        """Trial ``trial``'s proof of which it is, in its line of trials.jsonl: its number
        and the digest of the run's whole identity."""
        if not 1 <= trial <= args.trials:
            return None
        return task_digest({"trial": trial, "run": run})

    store = RunStore(out, identity, COMPARE_OUTPUTS, overwrite=args.overwrite, tasks=proof)  # checked before any work
    with store:  # the folder's lock, for as long as the command runs
        if store.took_over is not None:
            print(took_over_text(out, store.took_over), file=sys.stderr)
        if store.rebuilt is not None:
            print(store.rebuilt, file=sys.stderr)
        if store.resumed and store.finished:
            print(f"resuming in {out}: {len(store.finished)} of {args.trials} trials already saved", file=sys.stderr)
        started = time.perf_counter()
        with _stops_as_errors(lambda: f"{store.saved()} of {args.trials} trials", out):
            return _compare_and_write(args, (registry, scenario, planners), store, out, started)


def figure_trials(chosen: list[int] | str, trials: int) -> list[int]:
    """The trials ``--figure-trials`` names (a list, or ``"all"``: 1 to ``trials``), in its
    order; refused (NavkitError, one line) when one is outside 1 to ``trials`` (``--trials``)
    or named twice."""

    if chosen == "all":
        return list(range(1, trials + 1))
    assert isinstance(chosen, list)
    given = ",".join(map(str, chosen))
    beyond = [t for t in chosen if not 1 <= t <= trials]
    if beyond:
        valid = "1" if trials == 1 else f"1 to {trials}"
        raise NavkitError(
            f"--figure-trials {given}: no trial{'s' if len(beyond) > 1 else ''} {', '.join(map(str, beyond))} "
            f"in a run of --trials {trials}; expected trial numbers {valid}, comma-separated, or all"
        )
    repeated = sorted({t for t in chosen if chosen.count(t) > 1})
    if repeated:
        raise NavkitError(
            f"--figure-trials {given}: trial {', '.join(map(str, repeated))} given more than once; name each trial once"
        )
    return chosen


def _jobs(args: argparse.Namespace) -> int:
    """The worker processes of ``compare`` and ``sweep``: ``--jobs``, else :func:`default_jobs`."""
    return args.jobs if args.jobs is not None else default_jobs()


def _compare_and_write(args: argparse.Namespace, checked: Any, store: Any, out: Path, started: float) -> int:
    """The comparison, its outputs and figures, and the run marked complete."""

    jobs = _jobs(args)
    bar = None if args.quiet else progress_bar(sys.stderr)
    comparison = compare(
        args.scenario,
        args.planners,
        trials=args.trials,
        seed=args.seed,
        jobs=jobs,
        load_external=False if args.no_external_plugins else None,
        progress=bar,
        sensors=args.sensor,
        store=store,
        budget=_budget(args),
        episode_progress=None if bar is None else bar.episode,
        checked=checked,
    )
    registry = checked[0]
    wall = time.perf_counter() - started
    comparison.timing["wall_time_s"] = wall
    comparison.timing["jobs"] = jobs
    print(trial_table(comparison))
    written = write_comparison(comparison, out)
    written.append(
        atomic_write(out / "trials.png", lambda p: save_trial_chart(p, comparison.results, comparison.labels))
    )
    # Trajectories of the chosen trials, every planner on each trial's obstacle motion.
    scenario = with_sensors(load_scenario(args.scenario, registry), args.sensor, registry)
    remove_outputs(out, ["trajectories_trial*.png"])  # another --figure-trials's figures never stay
    for trial in args.figure_trials:
        seed = trial_seed(comparison.results["seed"], trial)
        motion = generate_obstacle_motion(scenario, registry, seed)
        panels = []
        for source, label in zip(args.planners, comparison.labels, strict=True):
            result = run_episode(
                scenario,
                local_planner_for(source, scenario, registry),
                registry,
                seed=seed,
                motion=motion,
                planner_name=label,
                budget=_budget(args),
            )
            panels.append(
                (
                    f"{label}, trial {trial}: {result.metrics['outcome']}",
                    result.trace.arrays(),
                    result.metrics["outcome"],
                    result.metrics["contacts"],
                )
            )
        written.append(
            atomic_write(
                out / f"trajectories_trial{trial}.png", lambda p, panels=panels: save_trajectory(p, scenario, panels)
            )
        )
    store.complete()
    print(f"\nwall time {wall:.1f} s with --jobs {jobs}")
    for path in written:
        print(f"wrote {path}")
    return 0


def _budget(args: argparse.Namespace) -> Any:
    """The episodes' wall-clock budgets of --tick-timeout and --episode-timeout (None for neither)."""

    if args.tick_timeout is None and args.episode_timeout is None:
        return None
    return Budget(tick_s=args.tick_timeout, episode_s=args.episode_timeout)


def _over_budget(exc: Exception, saved: str, out: Path) -> Exception:
    """The one-line error of a run stopped by a wall-clock budget: the budget's message, what
    was saved where, and how to resume."""

    return BudgetExceeded(
        f"{exc}; {saved} saved in {out}; to resume, run the same command again "
        "(a budget is not part of the run: raise it, or leave it out)"
    )


def _interrupted(stop: BaseException, saved: str, out: Path) -> Exception:
    """The one-line error of a run stopped by a signal: what was saved where, how to
    resume, and the exit status (130 for SIGINT, 143 for SIGTERM)."""

    if not isinstance(stop, SignalStop):  # raised by code while navkit's handler held SIGINT, not by Ctrl-C
        return RunInterrupted(
            f"stopped by a KeyboardInterrupt that no signal raised (a plugin's code?): {saved} saved in "
            f"{out}; run the same command again to resume",
            2,
        )
    return RunInterrupted(
        f"interrupted by {stop.name}: {saved} saved in {out}; run the same command again to resume", stop.status
    )


def write_failed(exc: Exception, saved: str, out: Path) -> Exception:
    """The one-line error of a run that could not write a file (a full disk): which file and
    why, what is saved where, and that the same command resumes once it can write."""

    return WriteFailed(f"{exc}; {saved} saved in {out}: make room and run the same command again to resume")


@contextlib.contextmanager
def _stops_as_errors(saved: Callable[[], str], out: Path) -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM stop the run cleanly (:class:`_signals_as_interrupts`),
    and whatever stops a run into ``out`` becomes its one-line error, saying what is saved
    (``saved()``: "3 of 8 trials") and how to resume: a signal (or a KeyboardInterrupt no
    signal raised), a worker process lost more often than the pool restarts, a file that
    could not be written, a wall-clock budget run out."""

    try:
        with _signals_as_interrupts():
            yield
    except KeyboardInterrupt as stop:
        raise _interrupted(stop, saved(), out) from None
    except WorkerLost as exc:
        raise WorkerLost(f"{exc}; {saved()} saved in {out}; run the same command again to resume") from None
    except WriteFailed as exc:
        raise write_failed(exc, saved(), out) from None
    except BudgetExceeded as exc:
        raise _over_budget(exc, saved(), out) from None


class _signals_as_interrupts:
    """Within the block, SIGINT and SIGTERM raise :class:`navkit.errors.SignalStop` (exit
    130 and 143); the previous handlers come back afterwards."""

    def __enter__(self) -> None:

        self._previous = {s: signal.signal(s, stop_on_signal) for s in (signal.SIGINT, signal.SIGTERM)}

    def __exit__(self, *exc: object) -> None:

        for s, previous in self._previous.items():
            signal.signal(s, previous)


def cmd_sweep(args: argparse.Namespace) -> int:
    """A parameter sweep into a run folder (streamed, resumable), then its report; or, with
    --report, the report of a folder."""

    if args.report is not None:
        if args.spec is not None:
            raise NavkitError("give either SPEC.toml (run a sweep) or --report DIR (report a sweep's folder), not both")
        for path in write_report(Path(args.report)):
            print(f"wrote {path}")
        print((Path(args.report) / "summary.md").read_text(), end="")
        return 0
    if args.spec is None:
        raise NavkitError("expected SPEC.toml (a sweep spec, docs/sweeps.md), or --report DIR")
    if args.scheduler not in (None, "local") and args.jobs is not None:
        raise NavkitError(
            f"--jobs sets the local pool or the LocalCluster's workers; the cluster at {args.scheduler} has its own"
        )

    registry = _plugins_from(args).registry
    # Every point built: a refused value stops here. A large design says how far it is.
    spec = load_sweep_spec(
        args.spec, registry, progress=None if args.quiet else Progress("points checked", sys.stderr, silent_for_s=2.0)
    )
    load_external = False if args.no_external_plugins else None
    out = (
        Path(args.out)
        if args.out is not None
        else default_run_folder("sweep", _stem(args.spec), sweep_run_identity(spec, registry, load_external))
    )
    jobs = _jobs(args)
    where = (
        f"the Dask scheduler at {args.scheduler}"
        if args.scheduler not in (None, "local")
        else (
            f"a Dask LocalCluster of {jobs} workers"
            if args.scheduler == "local"
            else f"{jobs} local process{'es' if jobs > 1 else ''}"
        )
    )
    announce = (
        f"{spec.source}: {len(spec.points())} points x {spec.trials} trials x {len(spec.planners)} "
        f"planner{'s' if len(spec.planners) > 1 else ''} = {spec.episode_count()} episodes, on {where}, into {out}"
    )

    bar = None if args.quiet else Progress("episodes", sys.stderr)
    with _stops_as_errors(
        lambda: f"{saved_units(out / EPISODE_LOG, 'episode')} of {spec.episode_count()} episodes", out
    ):
        run = run_sweep(
            spec,
            out,
            registry,
            jobs=jobs,
            scheduler=args.scheduler,
            load_external=load_external,
            overwrite=args.overwrite,
            progress=bar,
            announce=announce,
            budget=_budget(args),
            episode_progress=None if bar is None else bar.episode,
        )
    rate = f", {run.ran / run.wall_time_s:.2f} episodes/s" if run.ran and run.wall_time_s > 0 else ""
    print((out / "summary.md").read_text(), end="")
    print(
        f"\n{run.episodes} episodes ({run.resumed} resumed, {run.ran} run in {run.wall_time_s:.1f} s{rate}); "
        f"{run.errors} ended in an error (the 'error' column)"
    )
    for path in run.written:
        print(f"wrote {path}")
    return 0


def cmd_predict_eval(args: argparse.Namespace) -> int:
    """ADE/FDE of predictors against the true future."""
    with _document_stdout(args.json) as document_out:
        return _predict_eval(args, document_out)


def _predict_eval(args: argparse.Namespace, document_out: Any) -> int:

    registry = _plugins_from(args).registry
    scenario = with_sensors(load_scenario(args.scenario, registry), args.sensor, registry)
    specs = [parse_component_spec(text, "predictor", registry, "--predictors") for text in args.predictors]

    if args.out is not None and not Path(args.out).resolve().parent.is_dir():
        raise NavkitError(f"--out {args.out}: cannot write: no such directory {str(Path(args.out).parent)!r}")
    if args.out is not None:
        check_file_outside_run_folders(Path(args.out), "--out")
    scores = evaluate_predictors(
        scenario,
        registry,
        specs,
        trials=args.trials,
        seed=args.seed,
        horizon_s=args.horizon_s,
        step_s=args.step_s,
        warmup_ticks=args.warmup_ticks,
        progress=None if args.quiet else Progress("ticks", sys.stderr),
    )
    if args.json or args.out is not None:
        document = {
            "scenario": scenario.name,
            "scenario_source": args.scenario,
            "trials": args.trials,
            "seed": scenario.seed if args.seed is None else args.seed,
            "horizon_s": args.horizon_s,
            "step_s": args.step_s or scenario.control_period_s,
            "sensors": [s.label for s in scenario.sensors],
            "predictors": [s.as_dict() for s in scores],
        }
        if args.out is not None:
            atomic_write_text(Path(args.out), json.dumps(document, indent=2) + "\n")
        if args.json:
            print(json.dumps(document, indent=2), file=document_out)
            # standard output is the document: the outcome line goes to standard error
            print(
                f"wrote {args.out}" if args.out is not None else "wrote nothing: give --out FILE to keep the scores",
                file=sys.stderr,
            )
            return 0
    sensors = " -> ".join(s.label for s in scenario.sensors)
    print(f"{scenario.name}: {args.trials} trials, horizon {args.horizon_s:g} s, sensors {sensors}")
    width = max(9, *(len(s.predictor) for s in scores))
    print(f"{'predictor'.ljust(width)}  {'ADE [m]':>8}  {'FDE [m]':>8}  {'samples':>8}")
    for s in scores:
        print(f"{s.predictor.ljust(width)}  {s.ade_m:8.3f}  {s.fde_m:8.3f}  {s.samples:8d}")
    print(f"wrote {args.out}" if args.out is not None else "wrote nothing: give --out FILE to keep the scores")
    return 0
