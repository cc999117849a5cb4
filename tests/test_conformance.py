"""Every registered component passes the conformance suite of its kind."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import navkit
from navkit.testing.conformance import (
    check_cost_term_scores_each_candidate_on_its_own,
    checks_for,
    default_instances,
    parametrize_with_checks,
    run_checks,
)

BUILTINS = default_instances(list(navkit.load_plugins().registry))


@parametrize_with_checks(BUILTINS)
def test_builtin_component_conforms(component, check):
    check(component)


def test_every_builtin_is_checked():
    # Every registered component builds with its defaults and is checked, except replay,
    # which needs a recording (checked on one below).
    registered = {(i.kind, i.name) for i in navkit.load_plugins().registry if i.kind != "scenario"}
    checked = {(c.kind, c.name) for c in BUILTINS}
    assert registered - checked == {("motion_model", "replay")}
    assert checked <= registered


def test_replay_conforms_on_a_recording(tmp_path):
    from navkit_builtins.motion_models import Replay

    # Two pedestrians annotated every 0.4 s (frames 10 apart at 25 Hz) over the first 5 s.
    rows = [f"{10 * k} {p} {p + 0.1 * k} 0 {0.05 * k} 0.25 0 0.125" for k in range(13) for p in (1, 2)]
    (tmp_path / "two.txt").write_text("\n".join(rows))
    failures = [o for o in run_checks(Replay(file=str(tmp_path / "two.txt"))) if not o.passed]
    assert failures == []


@dataclasses.dataclass(frozen=True)
class _NormalisingCost(navkit.CostTerm):
    """Scores speed relative to the fastest candidate: breaks the batch-independence rule."""

    name = "normalising"

    def cost(self, context):
        v = context.candidates[:, 0]
        return v / v.max() + np.arange(len(v))  # depends on position in the batch


def test_suite_catches_a_cost_term_that_depends_on_candidate_order():
    with pytest.raises(AssertionError, match="depend on the other candidates"):
        check_cost_term_scores_each_candidate_on_its_own(_NormalisingCost())


def test_run_checks_reports_failures_without_pytest():
    outcomes = {o.check: o for o in run_checks(_NormalisingCost(), {"check_cost_term_scores_each_candidate_on_its_own": "known"})}
    broken = outcomes["check_cost_term_scores_each_candidate_on_its_own"]
    assert not broken.passed and broken.expected_failure == "known"
    assert outcomes["check_name_is_valid"].passed


def test_checks_are_chosen_by_kind():
    names = {c.__name__ for c in checks_for(_NormalisingCost())}
    assert "check_cost_term_is_deterministic" in names
    assert not any("predictor" in n for n in names)
    with pytest.raises(TypeError, match="not an instance of a navkit component kind"):
        checks_for(object())


def test_constant_acceleration_kalman_conforms():
    from navkit_builtins.predictors import KalmanPredictor

    failures = [o for o in run_checks(KalmanPredictor(dynamics="constant_acceleration")) if not o.passed]
    assert failures == []
