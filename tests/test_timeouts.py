"""Wall-clock budgets (navkit.sim.budget; --tick-timeout, --episode-timeout): a tick or an episode
that takes longer than its budget stops the run with one line naming the part that took the
time, the tick, the episode and the budget; a component that never returns is stopped too
where the timer signal reaches (the main thread: serial runs and local worker processes);
the folder of a stopped run resumes; a budget never changes a result. Progress shows how far
into a long episode the run is."""

from __future__ import annotations

import inspect
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import navkit
import navkit.experiments.progress as progress_module
from navkit.assembly.composition import composition_from_table
from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
from navkit.cli.main import main
from navkit.errors import NavkitError
from navkit.experiments.compare import with_sensors
from navkit.experiments.progress import Progress
from navkit.experiments.runstore import TRIALS
from navkit.plugin.components import CostTerm, Sensor
from navkit.sim.budget import Budget, BudgetExceeded
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario
from navkit.testing import install_distribution
from navkit_builtins.trajectory_generators import DWAGrid

SCENARIOS = Path(navkit.__file__).resolve().parents[1] / "scenarios"

# --- components that take their time ---------------------------------------------------------


class FakeClock:
    """A budget's clock [s] in a test: time passes only where a component below says it
    takes some, so that what a tick took is known exactly, whatever the machine's load."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


_CLOCK: FakeClock | None = None


def take(seconds: float) -> None:
    """A component taking ``seconds``: on the test's clock if there is one, else asleep."""
    if _CLOCK is not None:
        _CLOCK.now += seconds
    else:
        time.sleep(seconds)


@pytest.fixture
def test_clock():
    """A :class:`FakeClock` the components below take their time on, for one test."""
    global _CLOCK
    _CLOCK = FakeClock()
    try:
        yield _CLOCK
    finally:
        _CLOCK = None


@dataclass(frozen=True)
class StallingGrid(DWAGrid):
    """dwa_grid, but in the episode of a seed in ``stall_seeds`` its tick at ``stall_at_s``
    [s] sleeps ``stall_s`` [s] first."""

    name = "stalling_grid"
    stall_seeds: tuple[int, ...] = ()
    stall_at_s: float = 1.0
    stall_s: float = 0.3

    def reset(self, seed=None):
        object.__setattr__(self, "_seed", seed)

    def generate(self, request):
        if getattr(self, "_seed", None) in self.stall_seeds and abs(request.now_s - self.stall_at_s) < 1e-9:
            take(self.stall_s)
        return super().generate(request)


@dataclass(frozen=True)
class Sleepy(CostTerm):
    """A cost of 0 that sleeps ``sleep_s`` [s] every tick."""

    name = "sleepy"
    sleep_s: float = 0.05

    def cost(self, context):
        take(self.sleep_s)
        return np.zeros(context.candidates.shape[0])


@dataclass(frozen=True)
class SlowSensor(Sensor):
    """Perfect sensing that sleeps ``sleep_s`` [s] every tick."""

    name = "slow_sensor"
    sleep_s: float = 0.3

    def sense(self, observations):
        take(self.sleep_s)
        return observations


class SlowObserver:
    """An observer whose tick hook sleeps 0.3 s."""

    @navkit.hookimpl
    def tick(self, now_s, state, decision):
        take(0.3)


@pytest.fixture
def local(registry) -> navkit.ComponentRegistry:
    """The installed components and the slow ones above, from plugin 'slowpoke'."""
    local = navkit.ComponentRegistry()
    for info in registry:
        local.add(info.kind, info.target, info.plugin, info.distribution)
    for kind, target in (("trajectory_generator", StallingGrid), ("cost_term", Sleepy), ("sensor", SlowSensor)):
        local.add(kind, target, "slowpoke", None)
    return local


def planner_of(registry, scenario, trajectories=None, cost_terms=()):
    table = {
        "trajectories": trajectories or {"name": "dwa_grid"},
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "constraints": [{"name": "collision"}],
        "cost_terms": [{"name": "heading", "weight": 0.5}, {"name": "velocity", "weight": 0.5}, *cost_terms],
    }
    composition = composition_from_table(table, registry)
    return navkit.LocalPlanner(
        composition, registry, scenario.robot.limits, scenario.control_period_s, scenario.static_geometry
    )


def no_timer_left() -> bool:
    return signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0) and signal.getsignal(signal.SIGALRM) in (
        signal.SIG_DFL,
        None,
    )


# --- the values ---------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), True, "1"])
def test_a_budget_that_is_no_finite_positive_number_of_seconds_is_refused(value):
    with pytest.raises(
        NavkitError, match=r"Budget: tick_s \(--tick-timeout\): expected a finite number of seconds > 0"
    ):
        Budget(tick_s=value)
    with pytest.raises(NavkitError, match=r"Budget: episode_s \(--episode-timeout\)"):
        Budget(episode_s=value)
    assert not Budget().active and Budget(tick_s=0.5).active and Budget(episode_s=2).active


@pytest.mark.parametrize("flag", ["--tick-timeout", "--episode-timeout"])
@pytest.mark.parametrize(
    "command",
    [
        ["run", "case_ii", "--planner", "enhanced"],
        ["compare", "case_ii", "--planners", "enhanced"],
        ["sweep", "spec.toml"],
    ],
)
@pytest.mark.parametrize("value", ["0", "-2", "nan", "inf", "soon"])
def test_the_command_line_refuses_a_budget_that_is_no_finite_positive_number(tmp_path, capsys, command, flag, value):
    with pytest.raises(SystemExit) as stop:
        main([*command, flag, value, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "Traceback" not in err
    assert f"argument {flag}: expected a " in err.splitlines()[-1]
    assert not (tmp_path / "out").exists()  # refused before any work


# --- the Python API -------------------------------------------------------------------------------


def test_a_generous_budget_changes_no_result_and_gives_the_planner_its_clock_back(registry):
    scenario = load_scenario("case_ii", registry)
    plain = run_episode(scenario, planner_of(registry, scenario), registry, seed=3, planner_name="p")
    planner = planner_of(registry, scenario)
    planner.stage_clock = own = iter(range(10**9)).__next__  # a clock of the caller's own, put back after
    budgeted = run_episode(
        scenario, planner, registry, seed=3, planner_name="p", budget=Budget(tick_s=60.0, episode_s=3600.0)
    )
    assert planner.stage_clock is own
    assert budgeted.metrics == plain.metrics
    for name, array in plain.trace.arrays().items():
        assert np.array_equal(budgeted.trace.arrays()[name], array, equal_nan=array.dtype.kind == "f"), name
    assert no_timer_left()


def test_a_component_that_does_not_return_is_stopped_at_the_tick_budget_and_named(local):
    scenario = load_scenario("case_ii", local)
    # 60 s asleep at t = 1.0 s: the timer signal stops it after 1 s (were the signal not to
    # work, the check at the end of the tick would say "took 60.0 s" instead). The wall clock:
    # the other ticks (a few ms each) stay far below the budget, however loaded the machine.
    planner = planner_of(
        local, scenario, {"name": "stalling_grid", "stall_seeds": [6], "stall_at_s": 1.0, "stall_s": 60.0}
    )
    with pytest.raises(BudgetExceeded) as info:
        run_episode(scenario, planner, local, seed=6, planner_name="stalling", record=False, budget=Budget(tick_s=1.0))
    message = str(info.value)
    assert message.startswith(
        "case_ii, planner 'stalling', seed 6: the tick at t=1.000 s ran past its budget of 1 s "
        "(--tick-timeout) and was stopped after "
    )
    assert "; the most of it: trajectory generator 'stalling_grid' (plugin 'slowpoke'), " in message
    assert no_timer_left()
    # The same planner runs the next episode in full: nothing of the stopped one is left.
    other = run_episode(
        scenario, planner, local, seed=5, planner_name="stalling", record=False, budget=Budget(tick_s=60.0)
    )
    assert other.metrics == run_episode(scenario, planner_of(local, scenario), local, seed=5, record=False).metrics


def test_off_the_main_thread_the_tick_is_checked_when_it_ends(local, test_clock):
    # On the test's clock only the stall takes time: the tick at 0.5 s took 0.3 s exactly.
    scenario = load_scenario("case_ii", local)
    planner = planner_of(
        local, scenario, {"name": "stalling_grid", "stall_seeds": [6], "stall_at_s": 0.5, "stall_s": 0.3}
    )
    caught = []

    def episode():
        try:
            run_episode(
                scenario,
                planner,
                local,
                seed=6,
                planner_name="stalling",
                record=False,
                budget=Budget(tick_s=0.1, clock=test_clock),
            )
        except BaseException as exc:  # noqa: BLE001 - handed to the test's thread
            caught.append(exc)

    worker = threading.Thread(target=episode)
    worker.start()
    worker.join()
    assert len(caught) == 1 and isinstance(caught[0], BudgetExceeded), caught
    message = str(caught[0])
    assert "the tick at t=0.500 s took 0.300 s, more than its budget of 0.1 s (--tick-timeout)" in message
    assert "; the most of it: trajectory generator 'stalling_grid' (plugin 'slowpoke'), 0.300 s" in message


def test_an_episode_over_its_budget_is_stopped_by_the_timer_naming_the_component_that_took_most_of_it(local):
    # 0.05 s asleep every tick: 1 s of budget lasts about 20 ticks of the 1200 the time limit allows.
    scenario = load_scenario("case_ii", local)
    planner = planner_of(local, scenario, cost_terms=[{"name": "sleepy", "weight": 1.0, "sleep_s": 0.05}])
    with pytest.raises(BudgetExceeded) as info:
        run_episode(scenario, planner, local, seed=6, planner_name="sleepy", record=False, budget=Budget(episode_s=1.0))
    message = str(info.value)
    assert "the episode ran past its budget of 1 s (--episode-timeout) and was stopped in the tick at t=" in message
    assert "; the most of it: cost term 'sleepy' (plugin 'slowpoke'), " in message
    assert no_timer_left()


def test_off_the_main_thread_an_episode_over_its_budget_is_checked_when_its_tick_ends(local, test_clock):
    # On the test's clock 0.25 s a tick: after 4 ticks exactly 1 s, within the budget; the
    # 5th (t = 0.4 s) ends at 1.25 s, over it.
    scenario = load_scenario("case_ii", local)
    planner = planner_of(local, scenario, cost_terms=[{"name": "sleepy", "weight": 1.0, "sleep_s": 0.25}])
    caught = []

    def episode():
        try:
            run_episode(
                scenario,
                planner,
                local,
                seed=6,
                planner_name="sleepy",
                record=False,
                budget=Budget(episode_s=1.0, clock=test_clock),
            )
        except BaseException as exc:  # noqa: BLE001
            caught.append(exc)

    worker = threading.Thread(target=episode)
    worker.start()
    worker.join()
    assert len(caught) == 1 and isinstance(caught[0], BudgetExceeded), caught
    message = str(caught[0])
    assert (
        "the episode took 1.250 s by the end of the tick at t=0.400 s (5 whole ticks), more than its budget of 1 s"
        in message
    )
    assert "; the most of it: cost term 'sleepy' (plugin 'slowpoke'), 1.250 s" in message


def test_a_slow_sensor_and_a_slow_observer_are_named(local, test_clock):
    # On the test's clock each takes 0.3 s of the first tick, over its budget of 0.1 s.
    scenario = with_sensors(load_scenario("case_ii", local), ["slow_sensor"], local)
    budget = Budget(tick_s=0.1, clock=test_clock)
    with pytest.raises(
        BudgetExceeded,
        match=r"the tick at t=0.000 s took 0.300 s, .* the most of it: sensor 'slow_sensor' "
        r"\(plugin 'slowpoke'\), 0.300 s",
    ):
        run_episode(scenario, planner_of(local, scenario), local, seed=1, record=False, budget=budget)
    plugins = navkit.load_plugins(load_external=False, plugins=[SlowObserver()])
    scenario = load_scenario("case_ii", local)
    with pytest.raises(
        BudgetExceeded, match=r"the most of it: the observers' tick hook \(plugin 'SlowObserver'\), 0.300 s"
    ):
        run_episode(scenario, planner_of(local, scenario), local, seed=1, record=False, plugins=plugins, budget=budget)
    assert no_timer_left()


# --- progress inside an episode --------------------------------------------------------------------


def test_progress_says_how_far_into_a_long_episode_it_is():
    clock = [0.0]
    out = io.StringIO()
    bar = Progress("episodes", out, clock=lambda: clock[0])
    bar(0, 2)  # the first line: 0 of 2
    assert out.getvalue() == "0/2 episodes\n"
    for tick in range(1, 20):  # 0.1 s a tick: 1.9 s, under EPISODE_SHOWN_AFTER_S (2 s) and LINE_EVERY_S (5 s)
        clock[0] += 0.1
        bar.episode("trial 1, enhanced", tick, 1200)
    assert out.getvalue() == "0/2 episodes\n"
    for tick in range(20, 61):  # to 6.0 s: past 5 s since the last line, and the episode past 2 s since it began
        clock[0] += 0.1
        bar.episode("trial 1, enhanced", tick, 1200)
    assert out.getvalue().splitlines()[1] == "0/2 episodes  trial 1, enhanced: tick 51/1200"  # at 5.1 s (0.1 s x 51)
    assert len(out.getvalue().splitlines()) == 2
    clock[0] += 10.0
    bar(1, 2)  # the unit finished: its episode is no longer shown
    assert out.getvalue().splitlines()[2].startswith("1/2 episodes  ") and "tick" not in out.getvalue().splitlines()[2]
    clock[0] += 10.0
    bar.episode("trial 2, enhanced", 1, 1200)  # a new episode: just begun, not shown
    assert len(out.getvalue().splitlines()) == 3


def test_progress_shows_an_episode_before_any_unit_has_finished():
    clock = [0.0]
    out = io.StringIO()
    bar = Progress("trials", out, clock=lambda: clock[0])
    bar.episode("trial 1, enhanced", 1, 300)
    clock[0] = 6.0
    bar.episode("trial 1, enhanced", 60, 300)
    assert out.getvalue() == "trial 1, enhanced: tick 60/300\n"


# --- the command line --------------------------------------------------------------------------------

# The same StallingGrid as above, as the module of an installed plugin (for the command line's
# own processes, which take their time on the wall clock).
STALLING_SOURCE = (
    "import time\nfrom dataclasses import dataclass\n\nimport navkit\n"
    "from navkit_builtins.trajectory_generators import DWAGrid\n\n\n"
    "def take(seconds):\n    time.sleep(seconds)\n\n\n"
    + inspect.getsource(StallingGrid)
    + "\n\n@navkit.hookimpl\ndef register_trajectory_generators():\n    return [StallingGrid]\n"
)


def composition_text(stall_s: float) -> str:
    return f"""
[trajectories]
name = "stalling_grid"
stall_seeds = [6]
stall_at_s = 1.0
stall_s = {stall_s}

[predictor]
name = "static"

[selector]
name = "dwa"

[[constraints]]
name = "collision"

[[cost_terms]]
name = "heading"
weight = 0.5

[[cost_terms]]
name = "velocity"
weight = 0.5
"""


@pytest.fixture
def stalling(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Distribution 'navkit-stalling 1.0' (entry point 'stalling') on sys.path; in the folder
    returned: stalling.toml (asleep 0.3 s at t = 1.0 s in seed 6's episodes), stuck.toml (asleep
    an hour there), and short.toml, Case II with a time limit of 3 s (30 ticks)."""
    site = tmp_path / "site"
    site.mkdir()
    install_distribution(
        site, "navkit-stalling", "1.0", {"stalling": "navkit_stalling"}, {"navkit_stalling.py": STALLING_SOURCE}
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    folder = tmp_path / "inputs"
    folder.mkdir()
    (folder / "stalling.toml").write_text(composition_text(0.3))
    (folder / "stuck.toml").write_text(composition_text(3600.0))
    text = (SCENARIOS / "case_ii.toml").read_text()
    (folder / "short.toml").write_text(
        text.replace('name = "case_ii"', 'name = "short"').replace("time_limit_s = 120.0", "time_limit_s = 3.0")
    )
    yield folder
    sys.modules.pop("navkit_stalling", None)


def compare_command(inputs: Path, out: Path, *extra: str) -> list[str]:
    return [
        "compare",
        str(inputs / "short.toml"),
        "--planners",
        "conventional",
        str(inputs / "stalling.toml"),
        "--trials",
        "3",
        "--seed",
        "5",
        "--out",
        str(out),
        "--quiet",
        "--jobs",  # serial unless extra says otherwise
        "1",
        *extra,
    ]


def one_line_error(capsys, argv) -> str:
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.slow
def test_a_generous_budget_gives_the_same_results_file(stalling, tmp_path, capsys):
    assert main(compare_command(stalling, tmp_path / "plain")) == 0
    assert main(compare_command(stalling, tmp_path / "budget", "--tick-timeout", "30", "--episode-timeout", "600")) == 0
    assert (tmp_path / "plain" / "results.json").read_bytes() == (tmp_path / "budget" / "results.json").read_bytes()


@pytest.mark.slow
def test_compare_stopped_by_the_tick_budget_names_the_trial_and_resumes(stalling, tmp_path, capsys):
    out, fresh = tmp_path / "stopped", tmp_path / "fresh"
    err = one_line_error(capsys, compare_command(stalling, out, "--tick-timeout", "0.1"))
    # Seeds 5, 6, 7: trial 1 is saved, trial 2's stalling planner (seed 6) is stopped at t = 1.0 s.
    assert err.startswith(
        "navkit: error: trial 2: short, planner 'stalling', seed 6: the tick at t=1.000 s ran past its "
        "budget of 0.1 s (--tick-timeout) and was stopped after "
    ), err
    assert "; the most of it: trajectory generator 'stalling_grid' (plugin 'stalling'), " in err
    assert err.rstrip().endswith(
        f"; 1 of 3 trials saved in {out}; to resume, run the same command again "
        "(a budget is not part of the run: raise it, or leave it out)"
    ), err
    assert len((out / TRIALS).read_text().splitlines()) == 1
    assert json.loads((out / "run.json").read_text())["state"] == "running"
    assert main(compare_command(stalling, out)) == 0  # no budget: the stall is 0.3 s
    assert "1 of 3 trials already saved" in capsys.readouterr().err
    assert main(compare_command(stalling, fresh)) == 0
    assert (out / "results.json").read_bytes() == (fresh / "results.json").read_bytes()


@pytest.mark.slow
def test_compare_with_two_worker_processes_is_stopped_by_the_budget_in_the_worker(stalling, tmp_path, capsys):
    out, fresh = tmp_path / "stopped", tmp_path / "fresh"
    err = one_line_error(capsys, compare_command(stalling, out, "--jobs", "2", "--tick-timeout", "0.1"))
    # A worker's episode runs in its main thread: the timer signal stops it there too.
    assert "trial 2: short, planner 'stalling', seed 6: the tick at t=1.000 s ran past its budget of 0.1 s" in err, err
    assert "trajectory generator 'stalling_grid' (plugin 'stalling')" in err
    saved = len((out / TRIALS).read_text().splitlines()) if (out / TRIALS).is_file() else 0
    assert f"; {saved} of 3 trials saved in {out}; to resume, run the same command again" in err
    assert main(compare_command(stalling, out, "--jobs", "2")) == 0
    assert main(compare_command(stalling, fresh)) == 0
    assert (out / "results.json").read_bytes() == (fresh / "results.json").read_bytes()


@pytest.mark.slow
def test_compare_stopped_by_the_episode_budget_names_the_component(stalling, tmp_path, capsys):
    err = one_line_error(capsys, compare_command(stalling, tmp_path / "out", "--episode-timeout", "0.2"))
    # Only seed 6's stalling episode has a 0.3 s stall; every other episode is 30 ticks of about 1 ms.
    assert (
        "trial 2: short, planner 'stalling', seed 6: the episode ran past its budget of 0.2 s (--episode-timeout)"
        in err
    ), err
    assert "the most of it: trajectory generator 'stalling_grid' (plugin 'stalling'), " in err


def sweep_error(capsys, argv) -> str:
    """The error line of a sweep that fails: after the line announcing the sweep, one line."""
    status = main(argv)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert status == 2 and "Traceback" not in err and len(lines) == 2 and "episodes, on " in lines[0], err
    return lines[1]


def sweep_spec(inputs: Path) -> Path:
    spec = inputs / "sweep.toml"
    spec.write_text(f'''
scenario = "{inputs / "short.toml"}"
planners = ["{inputs / "stalling.toml"}"]
[trials]
seed = 5
count = 2
[axes]
"cost_terms.heading.weight" = [0.5, 1.0]
''')
    return spec


@pytest.mark.slow
def test_sweep_stopped_by_the_tick_budget_names_the_episode_and_resumes(stalling, tmp_path, capsys):
    from navkit.experiments.sweep.report import EPISODE_LOG

    out, fresh = tmp_path / "stopped", tmp_path / "fresh"
    spec = sweep_spec(stalling)
    err = sweep_error(
        capsys, ["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet", "--tick-timeout", "0.1"]
    )
    # Points: the base and the two values; episodes in order: point 0 trial 1 (seed 5),
    # point 0 trial 2 (seed 6, stopped).
    assert err.startswith(
        "navkit: error: episode 1 (point 0, trial 2): short, planner 'stalling', seed 6: the tick at "
        "t=1.000 s ran past its budget of 0.1 s (--tick-timeout)"
    ), err
    assert f"; 1 of 6 episodes saved in {out}; to resume, run the same command again" in err
    assert len((out / EPISODE_LOG).read_text().splitlines()) == 1
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    assert main(["sweep", str(spec), "--out", str(fresh), "--jobs", "1", "--quiet"]) == 0

    def rows(folder):
        return [
            {k: v for k, v in json.loads(line)["rows"][0].items() if k != "_timing"}
            for line in sorted(
                (folder / EPISODE_LOG).read_text().splitlines(), key=lambda text: json.loads(text)["episode"]
            )
        ]

    assert rows(out) == rows(fresh)


@pytest.mark.slow
def test_sweep_on_dask_checks_the_budget_when_the_tick_ends(stalling, tmp_path, capsys, monkeypatch):
    from conftest import require_extra

    require_extra("distributed", "dask")
    out = tmp_path / "dask"
    spec = sweep_spec(stalling)
    # The worker processes must find the plugin too.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")]))
    err = sweep_error(
        capsys,
        [
            "sweep",
            str(spec),
            "--out",
            str(out),
            "--scheduler",
            "local",
            "--jobs",
            "1",
            "--quiet",
            "--tick-timeout",
            "0.1",
        ],
    )
    # In a Dask worker's thread no signal reaches the episode: the tick is measured when it ends.
    assert "short, planner 'stalling', seed 6: the tick at t=1.000 s took " in err, err
    assert "more than its budget of 0.1 s (--tick-timeout)" in err and "trajectory generator 'stalling_grid'" in err
    assert "to resume, run the same command again" in err


@pytest.mark.slow
def test_a_component_that_never_returns_is_stopped_in_a_real_run(stalling, tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path / "site"), os.environ.get("PYTHONPATH", "")]))
    env.pop(DISABLE_EXTERNAL_ENV, None)
    argv = [
        sys.executable,
        "-m",
        "navkit",
        "run",
        str(stalling / "short.toml"),
        "--planner",
        str(stalling / "stuck.toml"),
        "--seed",
        "6",
        "--out",
        str(out),
        "--quiet",
        "--tick-timeout",
        "0.2",
    ]
    done = subprocess.run(
        argv, capture_output=True, text=True, timeout=120, env=env
    )  # asleep for an hour without the budget
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert (
        "short, planner 'stuck', seed 6: the tick at t=1.000 s ran past its budget of 0.2 s (--tick-timeout)"
        in done.stderr
    )
    assert "trajectory generator 'stalling_grid' (plugin 'stalling')" in done.stderr
    assert done.stderr.rstrip().endswith(f"; nothing written to {out}")
    assert not (out / "episode.json").exists()


@pytest.mark.slow
def test_serial_compare_shows_the_ticks_of_the_episode_on_standard_error(stalling, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(progress_module, "EPISODE_SHOWN_AFTER_S", 0.0)  # every episode counts as long
    monkeypatch.setattr(progress_module, "LINE_EVERY_S", 0.0)  # a line at every call
    argv = [a for a in compare_command(stalling, tmp_path / "out") if a != "--quiet"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "trial 1, conventional: tick 1/30" in captured.err and "trial 3, stalling: tick 30/30" in captured.err
    assert "tick" not in captured.out


def test_the_time_spent_generating_the_motion_before_the_first_tick_counts_for_the_episode():
    """With a clock of our own (no wall clock): the obstacle motion takes 1.5 s before the
    first tick, the tick 0.01 s; the episode's budget of 1.2 s is exceeded at the end of the
    tick, and the part that took most of the 1.51 s is the motion's 1.5 s, not navkit's own
    work. (Before, the first tick forgot what came before it and blamed navkit's own work.)"""
    from navkit.sim.budget import Budget, BudgetExceeded, EpisodeWatch

    now = [0.0]

    def taking(seconds: float):
        def part() -> None:
            now[0] += seconds

        return part

    watch = EpisodeWatch(Budget(episode_s=1.2), "short, planner 'p', seed 1", clock=lambda: now[0])
    watch.call("the motion models generating the obstacle motion", taking(1.5))
    watch.begin_tick(0.0)
    now[0] += 0.01
    with pytest.raises(BudgetExceeded) as info:
        watch.end_tick()
    assert "the most of it: the motion models generating the obstacle motion, 1.500 s" in str(info.value)
