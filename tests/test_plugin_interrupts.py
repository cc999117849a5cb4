"""A KeyboardInterrupt that a plugin's code raises is the plugin's, named as such; a Ctrl-C is
still the user's (issue 21).

The rule (navkit.errors.is_stop): a SIGINT reaching navkit's command line raises
SignalStop, so a bare KeyboardInterrupt there can only be code's; so is one in a pool's
worker (SIGINT ignored) or in a Dask worker's task thread (no signal lands outside the main
thread). Before, a plugin's KeyboardInterrupt was reported as "interrupted by SIGINT", with
1,100 lines of worker tracebacks on Dask, and a real Ctrl-C during a serial comparison, landing
inside a cost term, was blamed on that cost term.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import navkit
from conftest import SHORT_ROOM, require_extra
from navkit.errors import PluginError, SignalStop, is_stop, plugin_call, stop_on_signal
from navkit.testing import install_distribution

DIST = "navkit-rogue"
MODULE = "navkit_rogue_plugin"

#: A cost term that raises KeyboardInterrupt on its third call (the third tick), and one that
#: sleeps 0.2 s a call (to be interrupted by a real signal while it runs).
SOURCE = '''
import time
from dataclasses import dataclass

import navkit
from navkit.plugin.components import CostTerm

CALLS = [0]


@dataclass(frozen=True)
class Interrupting(CostTerm):
    """Raises KeyboardInterrupt on its third call."""

    name = "interrupting"
    unit = "1"

    def cost(self, context):
        CALLS[0] += 1
        if CALLS[0] == 3:
            raise KeyboardInterrupt("from the plugin")
        return context.candidates[:, 0] * 0.0


@dataclass(frozen=True)
class Sleepy(CostTerm):
    """Sleeps 0.2 s a call."""

    name = "sleepy"
    unit = "1"

    def cost(self, context):
        time.sleep(0.2)
        return context.candidates[:, 0] * 0.0


@navkit.hookimpl
def register_cost_terms():
    return [Interrupting, Sleepy]
'''


@pytest.fixture
def world(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, Path]:
    """The rogue plugin installed in tmp_path/site (on sys.path and PYTHONPATH), a short
    scenario, and compositions using each of its cost terms."""
    site = tmp_path / "site"
    site.mkdir()
    install_distribution(site, DIST, "0.1", {"rogue": MODULE}, {f"{MODULE}.py": SOURCE})
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.delenv("NAVKIT_DISABLE_EXTERNAL_PLUGINS", raising=False)
    (tmp_path / "short.toml").write_text(SHORT_ROOM)
    files = {"site": site, "scenario": tmp_path / "short.toml"}
    for term in ("interrupting", "sleepy"):
        path = tmp_path / f"{term}.toml"
        path.write_text(f'extends = "enhanced"\n[[cost_terms]]\nname = "{term}"\nweight = 1.0\n')
        files[term] = path
    yield files
    sys.modules.pop(MODULE, None)


def navkit_command(*argv: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "navkit", *argv], capture_output=True, text=True, timeout=300, **kwargs
    )


# --- the rule --------------------------------------------------------------------------------


@pytest.fixture
def pythons_own_sigint_handler():
    """SIGINT held by Python's default handler, as in a user's script (a pytest-xdist worker
    ignores SIGINT, which is a pool worker's case, not a script's)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_only_navkits_handler_tells_a_signal_from_code(pythons_own_sigint_handler):
    raised = KeyboardInterrupt("by code")
    assert is_stop(SignalStop("SIGINT", 130))  # a signal, wherever it is seen
    assert is_stop(raised)  # Python's own handler holds SIGINT: it cannot be told, the user's
    previous = signal.signal(signal.SIGINT, stop_on_signal)
    try:
        assert not is_stop(raised)  # navkit's handler would have raised SignalStop
    finally:
        signal.signal(signal.SIGINT, previous)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        assert not is_stop(raised)  # a pool's worker: no SIGINT reaches it
    finally:
        signal.signal(signal.SIGINT, previous)
    import threading

    seen = []
    thread = threading.Thread(target=lambda: seen.append(is_stop(raised)))
    thread.start()
    thread.join()
    assert seen == [False]  # no signal lands outside the main thread (a Dask task)
    assert not is_stop(ValueError("no interrupt at all"))


def test_a_signal_stop_is_a_keyboard_interrupt_with_the_signals_exit_status():
    with pytest.raises(SignalStop) as info:
        stop_on_signal(signal.SIGTERM, None)
    assert isinstance(info.value, KeyboardInterrupt)
    assert (info.value.name, info.value.status) == ("SIGTERM", 128 + 15)


def test_in_a_script_of_the_users_a_keyboard_interrupt_stays_the_users(world, pythons_own_sigint_handler):
    """navkit used as a library, Python's own handler on SIGINT: the interrupt goes on."""
    registry = navkit.load_plugins().registry
    from navkit.assembly.composition import load_composition

    planner = navkit.LocalPlanner(
        load_composition(str(world["interrupting"]), registry), registry, navkit.RobotLimits(), 0.1
    )
    state = navkit.RobotState(0.0, 0.0, 0.0)
    with pytest.raises(KeyboardInterrupt) as info:
        for tick in range(3):
            planner.plan(state, (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.15, time_s=0.1 * tick))
    assert not isinstance(info.value, PluginError)


# --- on the command line -----------------------------------------------------------------------


def test_a_plugins_keyboard_interrupt_in_a_serial_comparison_is_named(world):
    done = navkit_command(
        "compare",
        str(world["scenario"]),
        "--planners",
        str(world["interrupting"]),
        "--trials",
        "2",
        "--jobs",
        "1",
        "--out",
        str(world["site"].parent / "out"),
        "--quiet",
    )
    assert done.returncode == 2, done.stderr
    err = done.stderr
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "cost term 'interrupting' (plugin 'rogue')" in err and "raised KeyboardInterrupt, and no signal did" in err
    assert "interrupted by SIGINT" not in err


@pytest.mark.slow
def test_a_plugins_keyboard_interrupt_in_a_pools_worker_is_named(world):
    done = navkit_command(
        "compare",
        str(world["scenario"]),
        "--planners",
        str(world["interrupting"]),
        "--trials",
        "2",
        "--jobs",
        "2",
        "--out",
        str(world["site"].parent / "out"),
        "--quiet",
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert "cost term 'interrupting' (plugin 'rogue')" in done.stderr and "no signal did" in done.stderr


def test_a_keyboard_interrupt_at_a_plugins_import_is_named(world):
    (world["site"] / f"{MODULE}.py").write_text('raise KeyboardInterrupt("at import")\n')
    done = navkit_command("plugins")
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr, done.stderr
    assert f'Error importing plugin "rogue" ({MODULE}, from distribution {DIST} 0.1)' in done.stderr
    assert "raised KeyboardInterrupt, and no signal did" in done.stderr


@pytest.mark.slow
def test_ctrl_c_while_a_component_runs_in_a_serial_comparison_is_the_users(world):
    """SIGINT landing inside a cost term (it sleeps 0.2 s of every tick): a clean stop with
    status 130, not an error blamed on the cost term."""
    out = world["site"].parent / "out"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "navkit",
            "compare",
            str(world["scenario"]),
            "--planners",
            str(world["sleepy"]),
            "--trials",
            "3",
            "--out",
            str(out),
            "--quiet",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not (out / "run.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # well into the first trial, nearly all of it spent inside the cost term
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("navkit: interrupted by SIGINT: 0 of 3 trials saved")
    assert "sleepy" not in err and "Traceback" not in err


@pytest.mark.slow
def test_a_plugins_keyboard_interrupt_on_dask_is_an_error_row_not_a_flood(world, tmp_path):
    require_extra("distributed", "dask")
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'scenario = "{world["scenario"]}"\nplanners = ["{world["interrupting"]}"]\n[trials]\nseed = 1\n'
        'count = 2\n[axes]\n"cost_terms.interrupting.weight" = [0.5, 2.0]\n'
    )
    out = tmp_path / "out"
    done = navkit_command("sweep", str(spec), "--out", str(out), "--scheduler", "local", "--jobs", "2", "--quiet")
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.splitlines()) < 20, done.stderr
    rows = [row for line in (out / "episodes.jsonl").read_text().splitlines() for row in json.loads(line)["rows"]]
    assert len(rows) == 6  # the base and two values, two trials each
    # The third call of the cost term in each worker process raises: every episode that made it
    # is an error row naming the plugin; none is reported as an interrupt.
    errors = [row["error"] for row in rows if row.get("error")]
    assert errors and all("cost term 'interrupting' (plugin 'rogue')" in e and "no signal did" in e for e in errors)


# --- the ticks of a pool's workers on the progress line (the sleepy cost term makes long episodes)


@pytest.mark.slow
def test_compare_with_worker_processes_shows_the_ticks_of_their_episodes(world, tmp_path, monkeypatch, capsys):
    """Before, with --jobs 2 the line stayed at "0/2 trials" while the workers ran."""
    import navkit.experiments.progress as progress_module
    from navkit.cli.main import main

    monkeypatch.setattr(progress_module, "EPISODE_SHOWN_AFTER_S", 0.0)  # every episode counts as long
    monkeypatch.setattr(progress_module, "LINE_EVERY_S", 0.0)  # a line at every call
    scenario = tmp_path / "brief.toml"
    scenario.write_text(SHORT_ROOM.replace("time_limit_s = 5.0", "time_limit_s = 1.5"))  # 15 ticks of 0.2 s or more
    status = main(
        [
            "compare",
            str(scenario),
            "--planners",
            str(world["sleepy"]),
            "--trials",
            "2",
            "--jobs",
            "2",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert status == 0
    captured = capsys.readouterr()
    shown = [line for line in captured.err.splitlines() if ": tick " in line]
    assert any(line.startswith("0/2 trials") and "sleepy: tick " in line and "/15" in line for line in shown), (
        captured.err
    )
    assert "tick" not in captured.out


def _signal_during_compiled_return():
    # What CPython raises when a signal handler's exception is pending as compiled code
    # (numba's dispatcher) hands back its result: a SystemError caused by the stop.
    try:
        raise SignalStop("SIGINT", 130)
    except SignalStop as stop:
        raise SystemError("CPUDispatcher(...) returned a result with an exception set") from stop


def _error_during_compiled_return():
    try:
        raise ValueError("the plugin's own")
    except ValueError as error:
        raise SystemError("CPUDispatcher(...) returned a result with an exception set") from error


def test_a_signal_that_lands_while_compiled_code_returns_is_the_stop_not_the_plugins_error():
    with pytest.raises(SignalStop) as stopped:
        plugin_call(
            "constraint 'predicted_collision' (plugin 'navkit')", "evaluate", 0.3, _signal_during_compiled_return
        )
    assert stopped.value.status == 130
    # A SystemError of any other cause is the plugin's, named as before.
    with pytest.raises(PluginError, match=r"constraint 'predicted_collision' \(plugin 'navkit'\) raised in evaluate"):
        plugin_call(
            "constraint 'predicted_collision' (plugin 'navkit')", "evaluate", 0.3, _error_during_compiled_return
        )
