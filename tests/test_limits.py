"""Limits with a bound and a clear error, checked before any work (issue 21): trials on the
command line. (The extends chain's bound is in tests/test_composition_extends.py, equal
sweep axis values and a seed axis in tests/test_sweep.py.)"""

from __future__ import annotations

import pytest

from navkit.cli import main


def test_more_trials_than_memory_can_hold_are_refused_before_any_work(tmp_path, capsys):
    from navkit.cli import MAX_TRIALS

    with pytest.raises(SystemExit) as stopped:
        main(["compare", "case_ii", "--planners", "enhanced", "--trials", str(10 * MAX_TRIALS), "--out", str(tmp_path / "o")])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert f"at most {MAX_TRIALS}" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
