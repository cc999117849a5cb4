"""The README's example runs and says what it claims."""

from __future__ import annotations

import re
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
