"""The ``dwa`` planner: normalise, weight, sum, take the least; a fallback when nothing is admissible."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navkit.plugin.explanation import CandidateEvaluation
from navkit.plugin.robot import RobotState
from navkit.testing import make_context
from navkit_builtins.selectors import DWASelector

# Three candidates (v, omega); their order is the row order of the raw costs below.
CANDIDATES = [[0.5, 0.0], [1.0, 0.2], [1.5, -0.3]]


def evaluation(raw, weights, admissible=None, names=None):
    raw = np.asarray(raw, dtype=float)
    admissible = np.ones(raw.shape[1], dtype=bool) if admissible is None else np.asarray(admissible, dtype=bool)
    names = names or tuple(f"term{i}" for i in range(raw.shape[0]))
    return CandidateEvaluation(tuple(names), np.asarray(weights, dtype=float), raw, admissible)


def select(
    raw, weights, admissible=None, candidates=CANDIDATES, normalisation="minmax", fallback="escape", **context_kwargs
):
    ctx = make_context(candidates=candidates, **context_kwargs)
    return DWASelector(normalisation=normalisation, fallback=fallback).select(ctx, evaluation(raw, weights, admissible))


# --- min-max normalisation --------------------------------------------------------------


def test_minmax_rescales_each_term_to_zero_one():
    sel = select([[0.0, 2.0, 4.0], [3.0, 1.0, 2.0]], [1.0, 1.0])
    # (c - min) / (max - min): term0 (0, 2, 4) -> (0, 0.5, 1); term1 (3, 1, 2) -> (1, 0, 0.5).
    np.testing.assert_allclose(sel.normalised_costs, [[0.0, 0.5, 1.0], [1.0, 0.0, 0.5]], atol=1e-15)


def test_minmax_term_constant_over_candidates_contributes_zero():
    sel = select([[1.0, 3.0, 2.0], [7.0, 7.0, 7.0]], [1.0, 100.0])
    # term1 has no span: normalised to 0, whatever its weight; totals are term0's (0, 1, 0.5).
    np.testing.assert_array_equal(sel.normalised_costs[1], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(sel.total_cost, [0.0, 1.0, 0.5], atol=1e-15)


def test_minmax_spans_only_the_admissible_candidates():
    sel = select([[0.0, 2.0, 100.0], [5.0, 5.0, -50.0]], [1.0, 1.0], admissible=[True, True, False])
    # Over candidates 0 and 1 only: term0 (0, 2) -> (0, 1); term1 (5, 5) is constant -> 0.
    # The inadmissible candidate's extreme costs change nothing and it gets NaN.
    np.testing.assert_allclose(sel.normalised_costs[:, :2], [[0.0, 1.0], [0.0, 0.0]], atol=1e-15)
    assert np.isnan(sel.normalised_costs[:, 2]).all()


def test_minmax_term_constant_over_admissible_candidates_only_contributes_zero():
    sel = select([[0.0, 1.0, 0.5], [2.0, 9.0, 2.0]], [1.0, 1.0], admissible=[True, False, True])
    # term1 equals 2 on both admissible candidates: 0 there, although candidate 1 differs.
    np.testing.assert_array_equal(sel.normalised_costs[1, [0, 2]], [0.0, 0.0])


# --- weighted sum and argmin -------------------------------------------------------------


def test_total_is_the_weighted_sum_of_normalised_terms():
    sel = select([[0.0, 2.0, 4.0], [3.0, 1.0, 2.0]], [0.4, 0.6])
    # 0.4 (0, 0.5, 1) + 0.6 (1, 0, 0.5) = (0.6, 0.2, 0.7).
    np.testing.assert_allclose(sel.total_cost, [0.6, 0.2, 0.7], atol=1e-15)


def test_selects_the_candidate_of_least_total_cost():
    sel = select([[0.0, 2.0, 4.0], [3.0, 1.0, 2.0]], [0.4, 0.6])
    # Totals (0.6, 0.2, 0.7): candidate 1, command (1.0, 0.2).
    assert sel.index == 1
    assert sel.command == (1.0, 0.2)
    assert sel.braking is False


def test_weights_change_the_choice():
    sel = select([[0.0, 2.0, 4.0], [3.0, 1.0, 2.0]], [0.9, 0.1])
    # 0.9 (0, 0.5, 1) + 0.1 (1, 0, 0.5) = (0.1, 0.45, 0.95): now candidate 0.
    assert sel.index == 0


def test_never_selects_an_inadmissible_candidate():
    sel = select([[0.0, 5.0, 10.0]], [1.0], admissible=[False, True, True])
    # The cheapest, candidate 0, is inadmissible; among 1 and 2, candidate 1 is cheaper.
    assert sel.index == 1
    assert math.isnan(sel.total_cost[0])


def test_none_normalisation_sums_raw_costs():
    sel = select([[0.0, 2.0, 4.0], [3.0, 1.0, 2.0]], [0.4, 0.6], normalisation="none")
    # 0.4 (0, 2, 4) + 0.6 (3, 1, 2) = (1.8, 1.4, 2.8); candidate 1 is least.
    np.testing.assert_allclose(sel.total_cost, [1.8, 1.4, 2.8], atol=1e-12)
    np.testing.assert_allclose(sel.normalised_costs, [[0.0, 2.0, 4.0], [3.0, 1.0, 2.0]], atol=0)
    assert sel.index == 1


def test_none_normalisation_lets_a_large_scale_term_dominate():
    # Raw term1 spans 0..100 and outweighs term0 (0..1) although both weigh 1.
    raw = [[0.0, 1.0, 0.5], [100.0, 0.0, 50.0]]
    assert select(raw, [1.0, 1.0], normalisation="none").index == 1  # totals (100, 1, 50.5)
    # Min-max puts them on one scale: totals (1, 1, 1); the tie goes to the faster candidate 2.
    assert select(raw, [1.0, 1.0]).index == 2


@settings(max_examples=60, deadline=None)
@given(
    raw=st.lists(st.lists(st.floats(-1e3, 1e3), min_size=5, max_size=5), min_size=1, max_size=4),
    weights=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
    admissible=st.lists(st.booleans(), min_size=5, max_size=5).filter(any),
)
def test_minmax_normalised_costs_lie_in_zero_one_and_choice_is_least(raw, weights, admissible):
    candidates = [[0.1 * i, 0.0] for i in range(5)]
    t = len(raw)
    sel = select(raw, weights[:t], admissible=admissible, candidates=candidates)
    mask = np.asarray(admissible)
    norm = sel.normalised_costs[:, mask]
    assert np.all((norm >= 0.0) & (norm <= 1.0))
    assert mask[sel.index]
    assert sel.total_cost[sel.index] == np.nanmin(sel.total_cost)


# --- tie-breaking ------------------------------------------------------------------------


def test_tie_goes_to_the_faster_candidate():
    sel = select([[1.0, 1.0, 1.0]], [1.0], candidates=[[1.0, 0.0], [1.5, 0.5], [0.5, 0.0]])
    # All totals equal (constant term -> 0): 1.5 m/s is the fastest.
    assert sel.index == 1


def test_tie_at_equal_speed_goes_to_the_least_turning():
    sel = select([[1.0, 1.0, 1.0]], [1.0], candidates=[[1.5, 0.6], [1.5, -0.2], [1.5, 0.4]])
    # Same speed: |omega| 0.2 is the least.
    assert sel.index == 1


def test_tie_at_equal_speed_and_turn_magnitude_goes_to_the_first():
    sel = select([[1.0, 1.0, 1.0]], [1.0], candidates=[[1.0, 0.3], [1.0, -0.3], [1.0, 0.3]])
    # Nothing separates them: candidate order decides.
    assert sel.index == 0


def test_tie_break_only_applies_among_candidates_of_equal_total():
    sel = select([[0.0, 1.0, 0.0]], [1.0], candidates=[[0.5, 0.8], [1.5, 0.0], [0.5, 0.1]])
    # The fast, straight candidate 1 costs more; of the tied 0 and 2, candidate 2 turns less.
    assert sel.index == 2


def test_tie_break_ignores_faster_inadmissible_candidates():
    sel = select(
        [[1.0, 1.0, 1.0]], [1.0], admissible=[True, False, True], candidates=[[1.0, 0.0], [1.5, 0.0], [0.5, 0.0]]
    )
    # 1.5 m/s is inadmissible; of the rest, 1.0 m/s is faster.
    assert sel.index == 0


# --- braking (fallback = "brake") ----------------------------------------------------------


def braking_selection():
    state = RobotState(0.0, 0.0, 0.0, v=1.0, omega=0.5)
    return select([[0.0, 1.0, 2.0]], [1.0], admissible=[False, False, False], state=state, fallback="brake"), state


def test_brakes_when_nothing_is_admissible():
    sel, _ = braking_selection()
    assert sel.braking is True
    assert sel.index == -1
    assert sel.fallback == "brake" and "braking" in sel.fallback_reason


def test_braking_command_is_the_window_brake():
    sel, state = braking_selection()
    # From v = 1.0, omega = 0.5 in 0.1 s: 1.0 - 1.5 * 0.1 = 0.85 m/s; 0.5 - 3 * 0.1 = 0.2 rad/s.
    assert sel.command == pytest.approx((0.85, 0.2), abs=1e-12)


def test_braking_totals_and_normalised_costs_are_nan():
    sel, _ = braking_selection()
    assert sel.total_cost.shape == (3,) and np.isnan(sel.total_cost).all()
    assert sel.normalised_costs.shape == (1, 3) and np.isnan(sel.normalised_costs).all()


# --- normalisation floor ------------------------------------------------------------------


def test_span_floor_keeps_a_negligible_spread_from_being_stretched_to_full_weight():
    # Term 0 spreads by 1e-9 (two far-away clearance costs); with floor 1 its normalised
    # values are (c - min) / 1, i.e. 0 and 1e-9, not 0 and 1.
    raw = np.array([[1e-9, 0.0, 0.5e-9], [0.0, 1.0, 0.5]])
    ev = CandidateEvaluation(
        ("clearance", "heading"), np.array([1.0, 1.0]), raw, np.ones(3, bool), np.array([1.0, 0.0])
    )
    sel = DWASelector().select(make_context(candidates=CANDIDATES[:3]), ev)
    np.testing.assert_allclose(sel.normalised_costs[0], [1e-9, 0.0, 0.5e-9], rtol=1e-12)
    # Heading decides: candidate 0 has heading 0 and only a negligible clearance penalty.
    assert sel.index == 0


def test_span_floor_below_the_spread_is_plain_minmax():
    raw = np.array([[2.0, 0.0, 1.0]])
    ev = CandidateEvaluation(("t",), np.array([1.0]), raw, np.ones(3, bool), np.array([0.5]))
    sel = DWASelector().select(make_context(candidates=CANDIDATES[:3]), ev)
    # Spread 2 exceeds the floor 0.5, so (c - 0) / 2.
    np.testing.assert_allclose(sel.normalised_costs[0], [1.0, 0.0, 0.5])
