"""The README's example runs and says what it claims."""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_example_plans_a_tick_and_rejects_straight_ahead(capsys):
    (example,) = _python_blocks()
    namespace: dict = {}
    exec(compile(example, str(README), "exec"), namespace)
    decision = namespace["decision"]
    # The obstacle crosses y = 0 at x = 1 m at t = 1.1 s, where the robot's straight rollout
    # at 1 m/s is then: the comment in the README promises that rejection.
    assert not decision.explanation.admissible[namespace["straight"]]
    assert "predicted_collision" in capsys.readouterr().out


def test_readme_test_command_is_what_ci_runs():
    ci = (README.parent / ".ci" / "run").read_text()
    assert "test-command" in ci and "README.md" in ci
    assert "<!-- test-command" in README.read_text()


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
