"""The ``navkit`` command line's parser: its commands, their arguments and the types that
check each argument as it is read. It imports nothing heavy, so ``navkit --help`` and a
mistyped argument answer at once; each command names its function in
:mod:`navkit.cli.commands` (``command_function``), which :func:`navkit.cli.main.main`
loads only then.
"""

from __future__ import annotations

import argparse
from typing import Any

import navkit
from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
from navkit.plugin.contracts import CHECK_MODES, CHECKS_ENV
from navkit.sim.scenario import (
    seed_range_problem,
)


def version_text() -> str:

    return navkit.__version__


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


def _figure_trials(text: str) -> list[int] | str:
    """An argparse type: the trials whose trajectories compare draws, ``"1,3,5"`` (in that
    order) or ``"all"``; checked against ``--trials`` later (navkit.cli.commands.figure_trials)."""

    if text.strip() == "all":
        return "all"
    try:
        return [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected trial numbers separated by commas (e.g. 1,3,5) or all, found {text!r}"
        ) from None


def _seed(text: str) -> int:
    """An argparse type: a seed in [0, navkit.sim.scenario.MAX_SEED] (navkit.sim.scenario.seed_range_problem)."""

    value = _count(text)
    problem = seed_range_problem(value)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return value


def _budget_arguments(parser: argparse.ArgumentParser) -> None:
    """--tick-timeout and --episode-timeout (navkit.sim.budget; docs/sweeps.md, "Time budgets")."""
    parser.add_argument(
        "--tick-timeout",
        type=_positive_float,
        default=None,
        metavar="SECONDS",
        help="stop the run when one tick of an episode takes longer than SECONDS of wall-clock time, "
        "naming the slowest "
        "component (default: no limit; never changes a result; a component that never returns is stopped too, "
        "except on Dask, where the check comes when the tick ends)",
    )
    parser.add_argument(
        "--episode-timeout",
        type=_positive_float,
        default=None,
        metavar="SECONDS",
        help="stop the run when one episode takes longer than SECONDS of wall-clock time, naming the component that "
        "took the most of it (default: no limit; as --tick-timeout)",
    )


def _jobs_argument(parser: argparse.ArgumentParser, what: str) -> None:
    """``--jobs``, the same for every command that runs episodes in parallel (compare, sweep):
    None until the command resolves it (navkit.experiments.pool.default_jobs). Every core by
    default, since a result never depends on the number of processes."""
    parser.add_argument(
        "--jobs",
        type=_positive_int,
        default=None,
        help=f"{what} (default: every core this process may use; the results are the same for any --jobs)",
    )


def _default_folder_help(command: str, named: str) -> str:
    """The help of ``--out`` for a command that writes a run folder (navkit.experiments.runstore.default_run_folder)."""
    return (
        f"output folder (default: out/{command}-<the {named}'s name>-<8 hex digits of what defines the run>: "
        "another run lands in another folder, the same run in the same one)"
    )


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--no-external-plugins",
        action="store_true",
        help=f"load only navkit's built-in plugins (same as {DISABLE_EXTERNAL_ENV}=1)",
    )
    parser = argparse.ArgumentParser(prog="navkit", description="Local robot navigation among moving obstacles.")
    parser.add_argument("--version", action="version", version=f"navkit {version_text()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_listings(sub, common)
    _add_run(sub, common)
    _add_compare(sub, common)
    _add_predict_eval(sub, common)
    _add_sweep(sub, common)
    _add_benchmark(sub, common)
    return parser


def _checks_argument(parser: argparse.ArgumentParser) -> None:
    """``--checks``: how every planner the command builds checks its components each tick."""
    parser.add_argument(
        "--checks",
        choices=CHECK_MODES,
        default=None,
        help=(
            "per-tick checks of the planners' components: 'declared' checks a component that declares it passes "
            "the conformance suite (every built-in) for types, shapes and finiteness only, 'full' checks every "
            f"rule of every component (default: {CHECKS_ENV}, else declared)"
        ),
    )


def _add_listings(sub: Any, common: argparse.ArgumentParser) -> None:
    """The commands that list and show: plugins, check-plugin, presets, scenarios, show."""
    p = sub.add_parser("plugins", parents=[common], help="list every registered component and where it came from")
    p.add_argument("--json", action="store_true", help="print JSON for machines, with every component's parameters")
    p.set_defaults(command_function="cmd_plugins")

    k = sub.add_parser(
        "check-plugin", parents=[common], help="run the conformance suite on every component a plugin registers"
    )
    k.add_argument(
        "target",
        metavar="DIST_OR_MODULE",
        help="an installed distribution (navkit-example-plugin) or a module (navkit_example_plugin.cost_terms)",
    )
    k.set_defaults(command_function="cmd_check_plugin")

    ps = sub.add_parser("presets", help="list the planner presets with their descriptions")
    ps.set_defaults(command_function="cmd_presets")

    sc = sub.add_parser("scenarios", parents=[common], help="list the scenarios with their descriptions")
    sc.set_defaults(command_function="cmd_scenarios")

    sh = sub.add_parser("show", parents=[common], help="print a preset or scenario fully resolved, as TOML")
    sh.add_argument("what", choices=["preset", "scenario"], help="preset (a composition) or scenario")
    sh.add_argument("name", metavar="NAME|FILE", help="a shipped name or a file")
    sh.set_defaults(command_function="cmd_show")


def _add_run(sub: Any, common: argparse.ArgumentParser) -> None:
    """``navkit run``: one episode."""
    r = sub.add_parser("run", parents=[common], help="run one episode and write its metrics, trace and figure")
    r.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    r.add_argument("--planner", required=True, metavar="NAME|FILE", help="a preset name or a composition file")
    r.add_argument("--seed", type=_seed, default=None, help="the episode's seed (default: the scenario's)")
    r.add_argument("--out", default=None, metavar="DIR", help=_default_folder_help("run", "scenario"))
    r.add_argument("--gif", action="store_true", help="also write trajectory.gif")
    r.add_argument(
        "--sensor", nargs="+", metavar="SPEC", help="sensor chain replacing the scenario's: name or name:key=value,..."
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    _budget_arguments(r)
    _checks_argument(r)
    r.set_defaults(command_function="cmd_run")


def _add_compare(sub: Any, common: argparse.ArgumentParser) -> None:
    """``navkit compare``: paired trials of several planners."""
    c = sub.add_parser("compare", parents=[common], help="paired trials of several planners on one scenario")
    c.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    c.add_argument(
        "--planners", nargs="+", required=True, metavar="NAME|FILE", help="preset names or composition files"
    )
    c.add_argument(
        "--trials", type=_trials, default=20, help=f"paired trials (default: 20, as the paper); at most {MAX_TRIALS}"
    )
    c.add_argument(
        "--seed", type=_seed, default=None, help="base seed: trial i uses seed + i - 1 (default: the scenario's)"
    )
    _jobs_argument(c, "worker processes")
    c.add_argument("--out", default=None, metavar="DIR", help=_default_folder_help("compare", "scenario"))
    c.add_argument(
        "--figure-trials",
        type=_figure_trials,
        default=[1],
        metavar="N,N,...|all",
        help="trials whose trajectories are drawn, comma-separated (1,3,5) or all; one trajectories_trial<N>.png each "
        "(default: 1)",
    )
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.add_argument(
        "--sensor", nargs="+", metavar="SPEC", help="sensor chain replacing the scenario's: name or name:key=value,..."
    )
    c.add_argument(
        "--overwrite",
        action="store_true",
        help="replace what --out holds from another command (default: refuse; the same command resumes)",
    )
    _budget_arguments(c)
    _checks_argument(c)
    c.set_defaults(command_function="cmd_compare")


def _add_predict_eval(sub: Any, common: argparse.ArgumentParser) -> None:
    """``navkit predict-eval``: ADE/FDE of predictors."""
    e = sub.add_parser("predict-eval", parents=[common], help="ADE/FDE of predictors against the true future")
    e.add_argument("scenario", metavar="SCENARIO", help="a shipped scenario's name or a scenario file")
    e.add_argument(
        "--predictors", nargs="+", required=True, metavar="SPEC", help="predictors: name or name:key=value,..."
    )
    e.add_argument("--sensor", nargs="+", metavar="SPEC", help="sensor chain replacing the scenario's")
    e.add_argument("--trials", type=_trials, default=5, help=f"trials (default: 5); at most {MAX_TRIALS}")
    e.add_argument("--seed", type=_seed, default=None, help="base seed (default: the scenario's)")
    e.add_argument("--horizon-s", type=_positive_float, default=2.0, help="prediction horizon [s] (default: 2.0)")
    e.add_argument(
        "--step-s",
        type=_positive_float,
        default=None,
        help="spacing of the horizon's instants [s] (default: the control period)",
    )
    e.add_argument(
        "--warmup-ticks",
        type=_count,
        default=2,
        help="ticks an obstacle must have been observed on, the current one included, before it is scored (default: 2)",
    )
    e.add_argument("--json", action="store_true", help="print JSON for machines")
    e.add_argument("--out", default=None, metavar="FILE", help="also write the JSON document to FILE")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(command_function="cmd_predict_eval")


def _add_sweep(sub: Any, common: argparse.ArgumentParser) -> None:
    """``navkit sweep``: episodes over axes of parameter values."""
    w = sub.add_parser(
        "sweep", parents=[common], help="episodes over axes of parameter values, locally or on Dask (resumable)"
    )
    w.add_argument("spec", nargs="?", metavar="SPEC.toml", help="a sweep spec (docs/sweeps.md)")
    _jobs_argument(w, "local worker processes, or the LocalCluster's workers with --scheduler local")
    w.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS|local",
        help="run on Dask (navkit[dask]): 'local' starts a LocalCluster on loopback, an address (tcp://host:8786) "
        "uses a running one",
    )
    w.add_argument("--out", default=None, metavar="DIR", help=_default_folder_help("sweep", "spec"))
    w.add_argument(
        "--overwrite",
        action="store_true",
        help="replace what --out holds from another sweep (default: refuse; the same sweep resumes)",
    )
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.add_argument(
        "--report",
        default=None,
        metavar="DIR",
        help="write and print the report of the sweep folder DIR, and run nothing",
    )
    _budget_arguments(w)
    _checks_argument(w)
    w.set_defaults(command_function="cmd_sweep")


def _add_benchmark(sub: Any, common: argparse.ArgumentParser) -> None:
    """``navkit benchmark``: the time of one planning tick."""
    b = sub.add_parser("benchmark", parents=[common], help="median and p95 time of one planning tick")
    b.add_argument(
        "--presets",
        nargs="+",
        default=["conventional", "enhanced"],
        metavar="PLANNER",
        help="preset names or composition files (default: conventional enhanced)",
    )
    b.add_argument(
        "--obstacles", type=_count, nargs="+", default=[12], metavar="N", help="obstacle counts (default: 12)"
    )
    b.add_argument("--ticks", type=_positive_int, default=500, help="timed ticks per configuration (default: 500)")
    b.add_argument("--seed", type=_seed, default=0, help="seed of the random tick states (default: 0)")
    b.add_argument(
        "--arena-m",
        type=_positive_float,
        nargs="+",
        default=[8.0],
        metavar="M",
        help="obstacles are placed uniformly in [-M, M]^2 m, each case once per M (default: 8)",
    )
    b.add_argument(
        "--candidates",
        type=_positive_int,
        nargs="+",
        default=None,
        metavar="K",
        help="run each composition with about K candidates: dwa_grid resized (11:21 aspect), mppi_sampler samples = K",
    )
    b.add_argument(
        "--json", default=None, metavar="FILE", help="also write the report as JSON to FILE (docs/benchmarks.md)"
    )
    b.add_argument(
        "--kernel",
        choices=["numpy", "numba"],
        default=None,
        help="nearest-obstacle and MPPI kernels "
        "(default: NAVKIT_KERNEL, else numba where navkit[fast] is installed, else numpy)",
    )
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    _checks_argument(b)
    b.set_defaults(command_function="cmd_benchmark")
