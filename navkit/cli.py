"""The ``navkit`` command line.

Errors navkit raises on purpose (bad files, unknown names, failing plugins) are printed
as one message, without a traceback, and exit with status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from navkit.errors import NavkitError, SignalStop, stop_on_signal
from navkit.plugin_manager import DISABLE_EXTERNAL_ENV, Plugins, load_plugins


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
    from navkit.registry import describe_parameters

    plugins = _plugins_from(args)
    if args.json:
        rows = [
            {
                "kind": info.kind, "name": info.name, "plugin": info.plugin, "module": info.module,
                "distribution": info.distribution or "(in-process)", "summary": info.summary,
                "unit": getattr(info.target, "unit", None) if info.kind == "cost_term" else None,
                "parameters": describe_parameters(info),
            }
            for info in plugins.registry
        ]
        from navkit.runstore import finite_json

        # JSON has no infinity: a non-finite default is written as TOML spells it ("inf").
        document = finite_json({"navkit": _version(), "components": rows}, _toml_spelling)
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
        print(line if len(line) <= width else f"  {info.name}\n{_wrapped(where, width, '    ')}")  # too long: where goes below
        if info.summary:
            print(_wrapped(info.summary, width, "      "))
    print("\n" + _wrapped(f"{len(plugins.registry)} components from {len(plugins.sources)} plugins; parameters: navkit plugins --json", width, ""))
    return 0


def _toml_spelling(value: float) -> str:
    """A non-finite float as TOML writes it: "inf", "-inf", "nan"."""
    return "nan" if value != value else ("inf" if value > 0 else "-inf")


def _version() -> str:
    import navkit

    return navkit.__version__


def _terminal_width() -> int:
    import shutil

    return max(40, min(100, shutil.get_terminal_size((80, 24)).columns))


def _wrapped(text: str, width: int, indent: str) -> str:
    """``text`` wrapped to ``width`` at word boundaries (never cut mid-word), indented."""
    import textwrap

    return textwrap.fill(text, width, initial_indent=indent, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False)


def _short_module(info: Any) -> str:
    """Where a component is defined, briefly: its module, or for a scenario file its folder
    and name (``scenarios/case_ii.toml``), never a whole site-packages path."""
    if info.kind != "scenario":
        return info.module
    path = Path(info.module)
    return f"{path.parent.name}/{path.name}"


def cmd_presets(args: argparse.Namespace) -> int:
    """The planner presets with their descriptions."""
    from navkit.composition import preset_names, read_composition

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
    print("\n" + _wrapped(f"{len(infos)} scenarios; the whole of one: navkit show scenario NAME; where each is: navkit plugins", width, ""))
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    """A preset or scenario, fully resolved, as TOML that loads back to the same thing."""
    import tomlkit

    registry = _plugins_from(args).registry
    if args.what == "preset":
        from navkit.composition import composition_table, read_composition

        resolved = read_composition(args.name)
        table = composition_table(resolved.build(registry), registry)
        chain = " extends ".join(str(p) for p in resolved.chain)
        header = f"# {chain}\n" if len(resolved.chain) > 1 else f"# {resolved.path}\n"
    else:
        from navkit.scenario import load_scenario, scenario_table

        scenario = load_scenario(args.name, registry)
        table = scenario_table(scenario, registry)
        header = f"# {scenario.source}\n"
    note = "# fully resolved by navkit show: every default written out\n"
    sys.stdout.write(header + note + tomlkit.dumps(table))
    return 0


def cmd_check_plugin(args: argparse.Namespace) -> int:
    """Run the conformance suite on every component a plugin registers."""
    from navkit.plugin_check import check_plugin

    return check_plugin(args.target, sys.stdout)


def cmd_benchmark(args: argparse.Namespace) -> int:
    """Time planning ticks."""
    from navkit.benchmark import run_benchmark, write_report

    from navkit import kernels

    if args.json is not None and not Path(args.json).resolve().parent.is_dir():
        raise NavkitError(f"--json {args.json}: cannot write: no such directory {str(Path(args.json).parent)!r}")
    if args.json is not None:
        from navkit.runstore import check_file_outside_run_folders

        check_file_outside_run_folders(Path(args.json), "--json")
    try:
        kernels.use_kernel(args.kernel)
    except (ValueError, ImportError) as exc:
        raise NavkitError(f"--kernel: {exc}") from None
    from navkit.progress import Progress

    report = run_benchmark(
        presets=args.presets, obstacles=args.obstacles, ticks=args.ticks, seed=args.seed,
        registry=_plugins_from(args).registry, stream=sys.stdout, arena_m=args.arena_m, candidates=args.candidates,
        progress=None if args.quiet else Progress("ticks", sys.stderr),
    )
    if args.json is not None:
        write_report(report, args.json)
        print(f"wrote {args.json}")
    else:
        print("wrote nothing: give --json FILE to keep the report")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """One episode: episode.json, timing.json, trace.npz, trajectory.png (and a GIF)."""
    from navkit.runstore import MANIFEST, FolderLock, OutputError, check_output_folder, took_over_text

    out = Path(args.out)
    check_output_folder(out)  # before any work
    if (out / MANIFEST).is_file():
        raise OutputError(f"--out {out} holds the run folder of another command ({MANIFEST}): navkit run would replace "
                          "files of it (timing.json); give another --out")
    lock = FolderLock(out)
    took_over = lock.acquire()
    try:
        if took_over is not None:
            print(took_over_text(out, took_over), file=sys.stderr)
        return _run_and_write(args, out)
    finally:
        lock.release()


def _run_and_write(args: argparse.Namespace, out: Path) -> int:
    """The episode of ``navkit run`` and its files, into ``out`` (locked by the caller)."""
    import numpy as np

    from navkit.experiments import build_planner, contact_sentence, episode_document, planner_label, with_sensors
    from navkit.figures import save_animation, save_trajectory
    from navkit.progress import Progress
    from navkit.runstore import atomic_write, atomic_write_text, remove_outputs
    from navkit.scenario import load_scenario
    from navkit.simulation import run_episode

    plugins = _plugins_from(args)
    scenario = with_sensors(load_scenario(args.scenario, plugins.registry), args.sensor, plugins.registry)
    planner = build_planner(args.planner, scenario, plugins.registry)
    label = planner_label(args.planner)
    seed = scenario.seed if args.seed is None else args.seed
    from navkit.budget import BudgetExceeded

    try:
        result = run_episode(scenario, planner, plugins.registry, seed=seed, plugins=plugins, planner_name=label,
                             progress=None if args.quiet else Progress("ticks", sys.stderr), budget=_budget(args))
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
    figure = atomic_write(out / "trajectory.png", lambda p: save_trajectory(p, scenario, [(title, trace, document["outcome"], contacts)]))
    written = [out / "episode.json", out / "timing.json", out / "trace.npz", figure]
    if args.gif:
        gif_title = f"{scenario.name}, {label}, seed {seed}"
        frames = None if args.quiet else Progress("GIF frames", sys.stderr)
        written.append(atomic_write(out / "trajectory.gif", lambda p: save_animation(
            p, scenario, trace, gif_title, contacts=contacts, outcome=document["outcome"], time_axis=planner.time_axis, progress=frames)))
    arrival = "" if document["arrival_time_s"] is None else f" at {document['arrival_time_s']:.1f} s"
    clearance = "no obstacle" if document["min_clearance_m"] is None else f"{document['min_clearance_m']:.3f} m"
    print(f"{scenario.name} / {label} / seed {seed}: {document['outcome']}{arrival}; path {document['path_length_m']:.2f} m, "
          f"min clearance {clearance}, planning median {result.timing['planning_median_ms']:.2f} ms")
    for contact in document["contacts"]:
        print(contact_sentence(contact))
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Paired trials: the table, results.json, timing.json, trials.csv and figures."""
    import time

    import navkit
    from navkit.composition import composition_digest
    from navkit.experiments import COMPARE_OUTPUTS, check_comparison
    from navkit.provenance import run_inputs
    from navkit.runstore import RunStore, file_digest, run_digest, task_digest, took_over_text
    from navkit.simulation import base_seed
    from navkit.scenario import resolve_scenario_source

    out = Path(args.out)
    registry = _plugins_from(args).registry
    # Everything checked before run.json is written: a run refused for a bad scenario leaves
    # no record that would make the fixed command "another command's".
    scenario, planners = check_comparison(args.scenario, args.planners, registry, args.sensor)
    base_seed(scenario, args.seed, args.trials)  # every trial's seed within what every output stores
    # What makes two runs the same: the arguments that change results, the content of
    # every file they name (presets and shipped scenarios resolved to theirs), of every
    # file their components read (recordings) and the code of the plugins that provide them.
    identity = {
        "command": "compare", "navkit": navkit.__version__,
        "scenario": args.scenario, "scenario_sha256": file_digest(resolve_scenario_source(args.scenario, registry)),
        "planners": list(args.planners), "planners_sha256": [composition_digest(p) for p in args.planners],
        "trials": args.trials, "seed": args.seed, "sensors": list(args.sensor or []),
        "external_plugins": not args.no_external_plugins,
        **run_inputs([scenario], [p.composition for p in planners], registry),
    }
    run = run_digest(identity)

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


def _compare_and_write(args: argparse.Namespace, checked: Any, store: Any, out: Path, started: float) -> int:
    """The comparison, its outputs and figures, and the run marked complete."""
    import time

    from navkit.experiments import build_planner, compare, progress_bar, trial_table, write_comparison, with_sensors
    from navkit.figures import save_trajectory, save_trial_chart
    from navkit.runstore import atomic_write, remove_outputs
    from navkit.scenario import load_scenario
    from navkit.simulation import generate_obstacle_motion, run_episode, trial_seed

    bar = None if args.quiet else progress_bar(sys.stderr)
    comparison = compare(
        args.scenario, args.planners, trials=args.trials, seed=args.seed, jobs=args.jobs,
        load_external=False if args.no_external_plugins else None,
        progress=bar, sensors=args.sensor, store=store, budget=_budget(args), episode_progress=None if bar is None else bar.episode,
        checked=checked,
    )
    registry = checked[0]
    wall = time.perf_counter() - started
    comparison.timing["wall_time_s"] = wall
    comparison.timing["jobs"] = args.jobs
    print(trial_table(comparison))
    written = write_comparison(comparison, out)
    written.append(atomic_write(out / "trials.png", lambda p: save_trial_chart(p, comparison.results, comparison.labels)))
    # Trajectories of one trial, every planner on the same obstacle motion.
    scenario = with_sensors(load_scenario(args.scenario, registry), args.sensor, registry)
    trial = min(args.plot_trial, args.trials)
    seed = trial_seed(comparison.results["seed"], trial)
    motion = generate_obstacle_motion(scenario, registry, seed)
    panels = []
    for source, label in zip(args.planners, comparison.labels):
        result = run_episode(scenario, build_planner(source, scenario, registry), registry, seed=seed, motion=motion,
                             planner_name=label, budget=_budget(args))
        panels.append((f"{label}, trial {trial}: {result.metrics['outcome']}", result.trace.arrays(), result.metrics["outcome"],
                       result.metrics["contacts"]))
    remove_outputs(out, ["trajectories_trial*.png"])  # another --plot-trial's figure never stays
    written.append(atomic_write(out / f"trajectories_trial{trial}.png", lambda p: save_trajectory(p, scenario, panels)))
    store.complete()
    print(f"\nwall time {wall:.1f} s with --jobs {args.jobs}")
    for path in written:
        print(f"wrote {path}")
    return 0


def _budget(args: argparse.Namespace) -> Any:
    """The episodes' wall-clock budgets of --tick-timeout and --episode-timeout (None for neither)."""
    from navkit.budget import Budget

    if args.tick_timeout is None and args.episode_timeout is None:
        return None
    return Budget(tick_s=args.tick_timeout, episode_s=args.episode_timeout)


def _over_budget(exc: Exception, saved: str, out: Path) -> Exception:
    """The one-line error of a run stopped by a wall-clock budget: the budget's message, what
    was saved where, and how to resume."""
    from navkit.budget import BudgetExceeded

    return BudgetExceeded(f"{exc}; {saved} saved in {out}; to resume, run the same command again "
                          "(a budget is not part of the run: raise it, or leave it out)")


def _interrupted(stop: BaseException, saved: str, out: Path) -> Exception:
    """The one-line error of a run stopped by a signal: what was saved where, how to
    resume, and the exit status (130 for SIGINT, 143 for SIGTERM)."""
    from navkit.runstore import RunInterrupted

    if not isinstance(stop, SignalStop):  # raised by code while navkit's handler held SIGINT, not by Ctrl-C
        return RunInterrupted(f"stopped by a KeyboardInterrupt that no signal raised (a plugin's code?): {saved} saved in "
                              f"{out}; run the same command again to resume", 2)
    return RunInterrupted(f"interrupted by {stop.name}: {saved} saved in {out}; run the same command again to resume",
                          stop.status)


def _write_failed(exc: Exception, saved: str, out: Path) -> Exception:
    """The one-line error of a run that could not write a file (a full disk): which file and
    why, what is saved where, and that the same command resumes once it can write."""
    from navkit.runstore import WriteFailed

    return WriteFailed(f"{exc}; {saved} saved in {out}: make room and run the same command again to resume")


@contextlib.contextmanager
def _stops_as_errors(saved: Callable[[], str], out: Path) -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM stop the run cleanly (:class:`_signals_as_interrupts`),
    and whatever stops a run into ``out`` becomes its one-line error, saying what is saved
    (``saved()``: "3 of 8 trials") and how to resume: a signal (or a KeyboardInterrupt no
    signal raised), a worker process lost more often than the pool restarts, a file that
    could not be written, a wall-clock budget run out."""
    from navkit.budget import BudgetExceeded
    from navkit.experiments import WorkerLost
    from navkit.runstore import WriteFailed

    try:
        with _signals_as_interrupts():
            yield
    except KeyboardInterrupt as stop:
        raise _interrupted(stop, saved(), out) from None
    except WorkerLost as exc:
        raise WorkerLost(f"{exc}; {saved()} saved in {out}; run the same command again to resume") from None
    except WriteFailed as exc:
        raise _write_failed(exc, saved(), out) from None
    except BudgetExceeded as exc:
        raise _over_budget(exc, saved(), out) from None


class _signals_as_interrupts:
    """Within the block, SIGINT and SIGTERM raise :class:`navkit.errors.SignalStop` (exit
    130 and 143); the previous handlers come back afterwards."""

    def __enter__(self) -> None:
        import signal

        self._previous = {s: signal.signal(s, stop_on_signal) for s in (signal.SIGINT, signal.SIGTERM)}

    def __exit__(self, *exc: object) -> None:
        import signal

        for s, previous in self._previous.items():
            signal.signal(s, previous)


def cmd_sweep(args: argparse.Namespace) -> int:
    """A parameter sweep into a run folder (streamed, resumable), then its report; or, with
    --report, the report of a folder."""
    from navkit.sweep import load_sweep_spec, write_report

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
        raise NavkitError(f"--jobs sets the local pool or the LocalCluster's workers; the cluster at {args.scheduler} has its own")
    from navkit.experiments import default_jobs
    from navkit.progress import Progress

    registry = _plugins_from(args).registry
    # Every point built: a refused value stops here. A large design says how far it is.
    spec = load_sweep_spec(args.spec, registry, progress=None if args.quiet else Progress("points checked", sys.stderr, silent_for_s=2.0))
    out = Path(args.out) if args.out is not None else Path("out") / "sweep" / Path(args.spec).stem
    jobs = args.jobs if args.jobs is not None else default_jobs()
    where = f"the Dask scheduler at {args.scheduler}" if args.scheduler not in (None, "local") else (
        f"a Dask LocalCluster of {jobs} workers" if args.scheduler == "local" else f"{jobs} local process{'es' if jobs > 1 else ''}")
    announce = (f"{spec.source}: {len(spec.points())} points x {spec.trials} trials x {len(spec.planners)} "
                f"planner{'s' if len(spec.planners) > 1 else ''} = {spec.episode_count()} episodes, on {where}, into {out}")
    from navkit.sweep import run_sweep

    from navkit.runstore import saved_units
    from navkit.sweep import EPISODE_LOG

    bar = None if args.quiet else Progress("episodes", sys.stderr)
    with _stops_as_errors(lambda: f"{saved_units(out / EPISODE_LOG, 'episode')} of {spec.episode_count()} episodes", out):
        run = run_sweep(
            spec, out, registry, jobs=jobs, scheduler=args.scheduler, load_external=False if args.no_external_plugins else None,
            overwrite=args.overwrite, progress=bar, announce=announce, budget=_budget(args),
            episode_progress=None if bar is None else bar.episode,
        )
    rate = f", {run.ran / run.wall_time_s:.2f} episodes/s" if run.ran and run.wall_time_s > 0 else ""
    print((out / "summary.md").read_text(), end="")
    print(f"\n{run.episodes} episodes ({run.resumed} resumed, {run.ran} run in {run.wall_time_s:.1f} s{rate}); "
          f"{run.errors} ended in an error (the 'error' column)")
    for path in run.written:
        print(f"wrote {path}")
    return 0


def cmd_predict_eval(args: argparse.Namespace) -> int:
    """ADE/FDE of predictors against the true future."""
    with _document_stdout(args.json) as document_out:
        return _predict_eval(args, document_out)


def _predict_eval(args: argparse.Namespace, document_out: Any) -> int:
    from navkit.composition import parse_component_spec
    from navkit.experiments import with_sensors
    from navkit.prediction_eval import evaluate_predictors
    from navkit.scenario import load_scenario

    registry = _plugins_from(args).registry
    scenario = with_sensors(load_scenario(args.scenario, registry), args.sensor, registry)
    specs = [parse_component_spec(text, "predictor", registry, "--predictors") for text in args.predictors]
    from navkit.progress import Progress

    if args.out is not None and not Path(args.out).resolve().parent.is_dir():
        raise NavkitError(f"--out {args.out}: cannot write: no such directory {str(Path(args.out).parent)!r}")
    if args.out is not None:
        from navkit.runstore import check_file_outside_run_folders

        check_file_outside_run_folders(Path(args.out), "--out")
    scores = evaluate_predictors(
        scenario, registry, specs, trials=args.trials, seed=args.seed, horizon_s=args.horizon_s, step_s=args.step_s,
        warmup_ticks=args.warmup_ticks, progress=None if args.quiet else Progress("ticks", sys.stderr),
    )
    if args.json or args.out is not None:
        document = {
            "scenario": scenario.name, "scenario_source": args.scenario, "trials": args.trials,
            "seed": scenario.seed if args.seed is None else args.seed, "horizon_s": args.horizon_s,
            "step_s": args.step_s or scenario.control_period_s, "sensors": [s.label for s in scenario.sensors],
            "predictors": [s.as_dict() for s in scores],
        }
        if args.out is not None:
            from navkit.runstore import atomic_write_text

            atomic_write_text(Path(args.out), json.dumps(document, indent=2) + "\n")
        if args.json:
            print(json.dumps(document, indent=2), file=document_out)
            # standard output is the document: the outcome line goes to standard error
            print(f"wrote {args.out}" if args.out is not None else "wrote nothing: give --out FILE to keep the scores", file=sys.stderr)
            return 0
    sensors = " -> ".join(s.label for s in scenario.sensors)
    print(f"{scenario.name}: {args.trials} trials, horizon {args.horizon_s:g} s, sensors {sensors}")
    width = max(9, *(len(s.predictor) for s in scores))
    print(f"{'predictor'.ljust(width)}  {'ADE [m]':>8}  {'FDE [m]':>8}  {'samples':>8}")
    for s in scores:
        print(f"{s.predictor.ljust(width)}  {s.ade_m:8.3f}  {s.fde_m:8.3f}  {s.samples:8d}")
    print(f"wrote {args.out}" if args.out is not None else "wrote nothing: give --out FILE to keep the scores")
    return 0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, found {value}")
    return value


def _whole_number(least: int, most: int | None = None, why: str = ""):
    """An argparse type: a whole number >= ``least`` (and <= ``most``, ``why`` saying why)."""

    def read(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, found {text!r}") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {least}, found {value}")
        if most is not None and value > most:
            raise argparse.ArgumentTypeError(f"expected a whole number of at most {most}{why}, found {value}")
        return value

    return read


#: The most trials one compare or predict-eval runs: every trial's episodes are kept in
#: memory for results.json (a few kB each per planner).
MAX_TRIALS = 100_000

_positive_int = _whole_number(1)
_count = _whole_number(0)
_trials = _whole_number(1, MAX_TRIALS, " (every trial's episodes are held in memory; split a larger run over seeds)")

def _seed(text: str) -> int:
    """An argparse type: a seed in [0, navkit.scenario.MAX_SEED] (navkit.scenario.seed_range_problem)."""
    from navkit.scenario import seed_range_problem

    value = _count(text)
    problem = seed_range_problem(value)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return value


def _budget_arguments(parser: argparse.ArgumentParser) -> None:
    """--tick-timeout and --episode-timeout (navkit.budget; docs/sweeps.md, "Time budgets")."""
    parser.add_argument(
        "--tick-timeout", type=_positive_float, default=None, metavar="SECONDS",
        help="stop the run when one tick of an episode takes longer than SECONDS of wall-clock time, naming the slowest "
             "component (default: no limit; never changes a result; a component that never returns is stopped too, "
             "except on Dask, where the check comes when the tick ends)",
    )
    parser.add_argument(
        "--episode-timeout", type=_positive_float, default=None, metavar="SECONDS",
        help="stop the run when one episode takes longer than SECONDS of wall-clock time, naming the component that "
             "took the most of it (default: no limit; as --tick-timeout)",
    )


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--no-external-plugins", action="store_true",
        help=f"load only navkit's built-in plugins (same as {DISABLE_EXTERNAL_ENV}=1)",
    )
    parser = argparse.ArgumentParser(prog="navkit", description="Local robot navigation among moving obstacles.")
    parser.add_argument("--version", action="version", version=f"navkit {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("plugins", parents=[common], help="list every registered component and where it came from")
    p.add_argument("--json", action="store_true", help="print JSON for machines, with every component's parameters")
    p.set_defaults(func=cmd_plugins)

    k = sub.add_parser("check-plugin", parents=[common], help="run the conformance suite on every component a plugin registers")
    k.add_argument("target", metavar="DIST_OR_MODULE", help="an installed distribution (navkit-example-plugin) or a module (navkit_example_plugin.cost_terms)")
    k.set_defaults(func=cmd_check_plugin)

    ps = sub.add_parser("presets", help="list the planner presets with their descriptions")
    ps.set_defaults(func=cmd_presets)

    sc = sub.add_parser("scenarios", parents=[common], help="list the scenarios with their descriptions")
    sc.set_defaults(func=cmd_scenarios)

    sh = sub.add_parser("show", parents=[common], help="print a preset or scenario fully resolved, as TOML")
    sh.add_argument("what", choices=["preset", "scenario"], help="preset (a composition) or scenario")
    sh.add_argument("name", metavar="NAME|FILE", help="a shipped name or a file")
    sh.set_defaults(func=cmd_show)

    r = sub.add_parser("run", parents=[common], help="run one episode and write its metrics, trace and figure")
    r.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    r.add_argument("--planner", required=True, metavar="NAME|FILE", help="a preset name or a composition file")
    r.add_argument("--seed", type=_seed, default=None, help="the episode's seed (default: the scenario's)")
    r.add_argument("--out", default="out/run", metavar="DIR", help="output folder (default: out/run)")
    r.add_argument("--gif", action="store_true", help="also write trajectory.gif")
    r.add_argument("--sensor", nargs="+", metavar="SPEC", help="sensor chain replacing the scenario's: name or name:key=value,...")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    _budget_arguments(r)
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("compare", parents=[common], help="paired trials of several planners on one scenario")
    c.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    c.add_argument("--planners", nargs="+", required=True, metavar="NAME|FILE", help="preset names or composition files")
    c.add_argument("--trials", type=_trials, default=20, help=f"paired trials (default: 20, as the paper); at most {MAX_TRIALS}")
    c.add_argument("--seed", type=_seed, default=None, help="base seed: trial i uses seed + i - 1 (default: the scenario's)")
    c.add_argument("--jobs", type=_positive_int, default=1, help="worker processes (default: 1)")
    c.add_argument("--out", default="out/compare", metavar="DIR", help="output folder (default: out/compare)")
    c.add_argument("--plot-trial", type=_positive_int, default=1, metavar="N", help="trial whose trajectories are plotted (default: 1)")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.add_argument("--sensor", nargs="+", metavar="SPEC", help="sensor chain replacing the scenario's: name or name:key=value,...")
    c.add_argument("--overwrite", action="store_true",
                   help="replace what --out holds from another command (default: refuse; the same command resumes)")
    _budget_arguments(c)
    c.set_defaults(func=cmd_compare)

    e = sub.add_parser("predict-eval", parents=[common], help="ADE/FDE of predictors against the true future")
    e.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    e.add_argument("--predictors", nargs="+", required=True, metavar="SPEC", help="predictors: name or name:key=value,...")
    e.add_argument("--sensor", nargs="+", metavar="SPEC", help="sensor chain replacing the scenario's")
    e.add_argument("--trials", type=_trials, default=5, help=f"trials (default: 5); at most {MAX_TRIALS}")
    e.add_argument("--seed", type=_seed, default=None, help="base seed (default: the scenario's)")
    e.add_argument("--horizon-s", type=_positive_float, default=2.0, help="prediction horizon [s] (default: 2.0)")
    e.add_argument("--step-s", type=_positive_float, default=None, help="spacing of the horizon's instants [s] (default: the control period)")
    e.add_argument("--warmup-ticks", type=_count, default=2, help="ticks an obstacle must have been observed on, the current one included, before it is scored (default: 2)")
    e.add_argument("--json", action="store_true", help="print JSON for machines")
    e.add_argument("--out", default=None, metavar="FILE", help="also write the JSON document to FILE")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=cmd_predict_eval)

    w = sub.add_parser("sweep", parents=[common], help="episodes over axes of parameter values, locally or on Dask (resumable)")
    w.add_argument("spec", nargs="?", metavar="SPEC.toml", help="a sweep spec (docs/sweeps.md)")
    w.add_argument("--jobs", type=_positive_int, default=None,
                   help="local worker processes, or the LocalCluster's workers with --scheduler local (default: every core)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS|local",
                   help="run on Dask (navkit[dask]): 'local' starts a LocalCluster on loopback, an address (tcp://host:8786) uses a running one")
    w.add_argument("--out", default=None, metavar="DIR", help="run folder (default: out/sweep/<the spec's name>)")
    w.add_argument("--overwrite", action="store_true",
                   help="replace what --out holds from another sweep (default: refuse; the same sweep resumes)")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.add_argument("--report", default=None, metavar="DIR", help="write and print the report of the sweep folder DIR, and run nothing")
    _budget_arguments(w)
    w.set_defaults(func=cmd_sweep)

    b = sub.add_parser("benchmark", parents=[common], help="median and p95 time of one planning tick")
    b.add_argument("--presets", nargs="+", default=["conventional", "enhanced"], metavar="PLANNER",
                   help="preset names or composition files (default: conventional enhanced)")
    b.add_argument("--obstacles", type=_count, nargs="+", default=[12], metavar="N", help="obstacle counts (default: 12)")
    b.add_argument("--ticks", type=_positive_int, default=500, help="timed ticks per configuration (default: 500)")
    b.add_argument("--seed", type=_seed, default=0, help="seed of the random tick states (default: 0)")
    b.add_argument("--arena-m", type=_positive_float, nargs="+", default=[8.0], metavar="M",
                   help="obstacles are placed uniformly in [-M, M]^2 m, each case once per M (default: 8)")
    b.add_argument("--candidates", type=_positive_int, nargs="+", default=None, metavar="K",
                   help="run each composition with about K candidates: dwa_grid resized (11:21 aspect), mppi_sampler samples = K")
    b.add_argument("--json", default=None, metavar="FILE", help="also write the report as JSON to FILE (docs/benchmarks.md)")
    b.add_argument("--kernel", choices=["numpy", "numba"], default=None,
                   help="nearest-obstacle kernel (default: NAVKIT_KERNEL, else numba where navkit[fast] is installed, else numpy)")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.set_defaults(func=cmd_benchmark)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    import signal
    import threading

    # navkit's own SIGINT handler for the whole command: Ctrl-C raises SignalStop, so a bare
    # KeyboardInterrupt is known to be a plugin's raise (navkit.errors.is_stop).
    ours = threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    previous = signal.signal(signal.SIGINT, stop_on_signal) if ours else None
    try:
        return _main(argv)
    finally:
        if ours:
            signal.signal(signal.SIGINT, previous)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except NavkitError as exc:
        from navkit.runstore import RunInterrupted

        if isinstance(exc, RunInterrupted):
            print(f"navkit: {exc}", file=sys.stderr)
            return exc.status
        print(f"navkit: error: {exc}", file=sys.stderr)
        return 2
    except SignalStop as stop:  # outside the parts that turn signals into a clean stop
        print("navkit: interrupted", file=sys.stderr)
        return stop.status
    except KeyboardInterrupt:  # no signal raised it: code did, a plugin's most likely
        print("navkit: error: a KeyboardInterrupt was raised, and no signal did (no Ctrl-C reached navkit): "
              "a plugin's code, most likely", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (navkit plugins | head): stop quietly, as Unix tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # the machine's, not navkit's: a file navkit could not read or write
        where = f": {exc.filename}" if exc.filename else ""
        print(f"navkit: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
