"""The README's example runs, prints what the README says it prints, and makes the decision
the README describes; its install lines are the checkout's."""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

# The dynamic window of the README's tick, from the enhanced preset and RobotLimits' defaults
# (docs/configuration.md): speed 1 m/s, 1.5 m/s^2 and 3 rad/s^2 over the 0.1 s control period,
# 11 x 21 samples held for a 2 s horizon in 0.1 s steps; contact at 0.1 m + 0.15 m.
SPEEDS = np.linspace(1.0 - 0.15, 1.0 + 0.15, 11)  # [m/s]
TURN_RATES = np.linspace(-0.3, 0.3, 21)  # [rad/s]
STEP_S, STEPS = 0.1, 20
CONTACT_M = 0.1 + 0.15


def _readme() -> str:
    return README.read_text(encoding="utf-8")


def _plan_one_tick_section() -> str:
    text = _readme()
    return text[text.index("## Plan one tick") : text.index("Shipped scenarios (")]


def _example() -> tuple[str, str]:
    """The section's Python block and the text block that follows it (what it prints)."""
    (block,) = re.findall(r"```python\n(.*?)```", _readme(), flags=re.S)
    (printed,) = re.findall(r"It prints:\n\n```text\n(.*?)```", _plan_one_tick_section(), flags=re.S)
    return block, printed


def _run_example(capsys: pytest.CaptureFixture[str], replace: dict[str, str] | None = None) -> tuple[dict, str]:
    block, _ = _example()
    for old, new in (replace or {}).items():
        assert old in block, f"the README's example no longer contains {old!r}"
        block = block.replace(old, new)
    capsys.readouterr()
    namespace: dict = {}
    exec(compile(block, str(README), "exec"), namespace)
    return namespace, capsys.readouterr().out


def _clear_arcs(first_sighting: tuple[float, float], second_sighting: tuple[float, float]) -> np.ndarray:
    """(231,) whether each (v, omega) of the window, held from the origin heading +x, stays
    more than CONTACT_M from the obstacle moving on at the velocity of its two sightings
    (0.1 s apart), computed here from the paper's discrete unicycle (Eq. 14: move along the
    heading, then turn) and the closest approach of two points each moving straight during a
    step. Candidate order: speed-major, as the window lists them."""
    start, velocity = np.array(second_sighting), (np.array(second_sighting) - np.array(first_sighting)) / STEP_S
    clear = []
    for v in SPEEDS:
        for omega in TURN_RATES:
            robot, heading, obstacle, least = np.zeros(2), 0.0, start.copy(), np.inf
            for _ in range(STEPS):
                robot_next = robot + v * STEP_S * np.array([np.cos(heading), np.sin(heading)])
                heading += omega * STEP_S
                obstacle_next = obstacle + velocity * STEP_S
                gap, closing = robot - obstacle, (robot_next - obstacle_next) - (robot - obstacle)
                share = np.clip(-(gap @ closing) / (closing @ closing), 0.0, 1.0) if closing @ closing else 0.0
                least = min(least, float(np.linalg.norm(gap + share * closing)))
                robot, obstacle = robot_next, obstacle_next
            clear.append(least > CONTACT_M)
    return np.array(clear)


def test_readme_example_prints_what_the_readme_says(capsys):
    _, printed = _example()
    _, out = _run_example(capsys)
    assert out == printed


def test_readme_example_is_an_ordinary_decision_that_passes_behind_the_obstacle(capsys):
    namespace, _ = _run_example(capsys)
    decision, why = namespace["decision"], namespace["decision"].explanation
    assert np.allclose(why.candidates, [(v, omega) for v in SPEEDS for omega in TURN_RATES])
    clear = _clear_arcs((1.5, -1.3), (1.5, -1.2))
    assert 0 < clear.sum() < len(clear)
    assert np.array_equal(why.admissible, clear)
    assert f"{clear.sum()} of {len(clear)} admissible, no fallback" in _example()[1]
    assert decision.fallback == ""
    # Straight on at 1 m/s is rejected; the robot slows and turns right (omega < 0), towards
    # where the obstacle came from, so that it passes behind it.
    assert not why.admissible[namespace["straight"]]
    v, omega = decision.command
    assert v < 1.0 and omega < 0.0


def test_readme_fallback_variant_has_nothing_admissible_and_escapes(capsys):
    """The README says that with the obstacle 1 m ahead every arc touches it and the planner escapes."""
    section = _plan_one_tick_section()
    assert "`[[1.0, -1.1]]`, then\n`[[1.0, -1.0]]`" in section and "`0 of 231 admissible, escape`" in section
    assert not _clear_arcs((1.0, -1.1), (1.0, -1.0)).any()
    _, out = _run_example(capsys, {"[[1.5, -1.3]]": "[[1.0, -1.1]]", "[[1.5, -1.2]]": "[[1.0, -1.0]]"})
    assert out.splitlines()[1] == "0 of 231 admissible, escape"


def test_readme_test_command_is_what_ci_runs():
    ci = (README.parent / ".ci" / "run").read_text()
    assert "test-command" in ci and "README.md" in ci
    assert "<!-- test-command" in _readme()


def test_all_extra_is_every_extra_but_test_and_the_readme_names_it():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]
    (requirement,) = extras["all"]
    named = re.fullmatch(r"navkit\[([a-z,]+)\]", requirement)
    assert named, f"pyproject.toml, all: expected one navkit[...] requirement, found {requirement!r}"
    assert sorted(named.group(1).split(",")) == sorted(set(extras) - {"test", "all"})
    assert 'pip install ".[all]"' in _readme()


def test_readme_installs_from_the_checkout():
    """navkit is not on the package index: no install line asks it for navkit."""
    assert not re.findall(r"pip install [\"']?navkit\[", _readme())


def _test_command() -> str:
    """The line after the test-command marker's ```sh, found as .ci/run finds it."""
    after_marker = README.read_text().split("<!-- test-command", 1)[1]
    return re.search(r"^```sh\n(.*)\n", after_marker, flags=re.M).group(1)


def _pytest_arguments(command: str) -> list[str]:
    """The arguments of the ``python -m pytest`` step of a shell command line."""
    for step in command.split("&&"):
        words = shlex.split(step)
        if words[1:3] == ["-m", "pytest"]:
            return words[3:]
    raise AssertionError(f"no 'python -m pytest' step in {command!r}")


def test_the_test_command_runs_every_test_in_parallel_and_names_the_slowest():
    arguments = _pytest_arguments(_test_command())
    assert arguments[arguments.index("-n") + 1] == "auto"
    assert any(re.fullmatch(r"--durations=[1-9]\d*", a) for a in arguments), arguments
    assert "-m" not in arguments and "-k" not in arguments  # CI deselects nothing
    # -n is pytest-xdist's option: the extras the command installs must bring it.
    extras = tomllib.loads((README.parent / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    installed = re.search(r'pip install "\.\[([^\]]*)\]"', _test_command()).group(1).split(",")
    assert any(r.startswith("pytest-xdist") for extra in installed for r in extras[extra])


def test_the_fast_subset_leaves_out_a_declared_marker():
    (fast,) = [line for line in README.read_text().splitlines() if "pytest" in line and "not slow" in line]
    arguments = _pytest_arguments(fast)
    assert arguments[arguments.index("-m") + 1] == "not slow"
    declared = tomllib.loads((README.parent / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert any(m.startswith("slow:") for m in declared["markers"])
    assert "--strict-markers" in declared["addopts"]  # a misspelt marker on a test fails it
