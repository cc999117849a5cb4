"""The blocked nearest-obstacle pass (TickContext.nearest_obstacle) gives, bit for bit,
what the straightforward computation over full (K, H, N) arrays gives: the least distances
and the nearest rows, and through them every built-in constraint's verdicts, violation
times and obstacle ids and every cost term's raw costs, over random ticks whose candidate
batches span several blocks."""

from __future__ import annotations

import numpy as np
import pytest
from reference_tick import SETTINGS, full, random_context, reference_first_contact

from navkit.testing import make_context
from navkit_builtins.constraints import CollisionConstraint, PredictedCollisionConstraint
from navkit_builtins.cost_terms import ClearanceCost, FutureClearanceCost, exponential_proximity


@pytest.fixture(autouse=True)
def small_blocks(monkeypatch):
    # Blocks of 2^13 elements, so that 12 obstacles already span several blocks.
    monkeypatch.setattr("navkit.plugin.context._BLOCK_ELEMENTS", 1 << 13)


@pytest.mark.parametrize("n", [0, 1, 12, 150])
def test_the_blocked_minimum_and_nearest_row_equal_the_full_arrays(n):
    rng = np.random.default_rng(100 + n)
    for tick in range(12):
        context = random_context(rng, n, covariance=tick % 2 == 1)
        k, h = context.candidates.shape[0], context.time_axis.shape[0]
        if n >= 12:
            assert k * h * n > 2**13  # spans several blocks of 2^13 (the test sets the block size)
        for setting in SETTINGS:
            nearest, rows = context.nearest_obstacle(**setting, rows=True)
            expected, d = full(context, **setting)
            assert np.array_equal(nearest, expected), setting
            if n:
                assert np.array_equal(rows, np.argmin(d, axis=2)), setting


@pytest.mark.parametrize("n", [1, 12, 150])
def test_constraints_and_clearance_terms_decide_as_the_full_arrays_do(n):
    rng = np.random.default_rng(7 + n)
    margins = (0.0, 0.3)
    for tick in range(10):
        context = random_context(rng, n, covariance=tick % 3 == 0)
        for margin in margins:
            for between in (True, False):
                got = CollisionConstraint(margin_m=margin, between_steps=between).evaluate(context)
                nearest, d = full(context, "current", between_steps=between)
                want = reference_first_contact(nearest, d, margin, context)
                for field in ("admissible", "violation_time_s", "obstacle_id"):
                    assert np.array_equal(
                        getattr(got, field), getattr(want, field), equal_nan=field == "violation_time_s"
                    ), field
            for kwargs in ({}, {"growth": 1.0}, {"inflation_sigmas": 2.0, "growth": 0.5, "growth_max_m": 0.7}):
                got = PredictedCollisionConstraint(margin_m=margin, **kwargs).evaluate(context)
                nearest, d = full(context, "predicted", between_steps=True, **kwargs)
                want = reference_first_contact(nearest, d, margin, context)
                for field in ("admissible", "violation_time_s", "obstacle_id"):
                    assert np.array_equal(
                        getattr(got, field), getattr(want, field), equal_nan=field == "violation_time_s"
                    ), field
        for measure in ("surface", "centre"):
            per_step = full(context, "current", measure=measure)[0]
            assert np.array_equal(
                ClearanceCost(distance=measure).cost(context),
                exponential_proximity(per_step.min(axis=1), context.d_safe, 5.0),
            )
            for kwargs in ({}, {"growth": 1.0}, {"inflation_sigmas": 1.0}):
                per_step = full(context, "predicted", measure=measure, **kwargs)[0]
                expected = exponential_proximity(per_step.min(axis=1), context.d_safe, 5.0)
                assert np.array_equal(FutureClearanceCost(distance=measure, **kwargs).cost(context), expected)


def test_a_between_steps_pass_caches_the_sampled_minimum_it_passes_through():
    context = random_context(np.random.default_rng(5), 40, covariance=False)
    swept, rows = context.nearest_obstacle("predicted", between_steps=True, growth=1.0, rows=True)
    sampled, none = context.nearest_obstacle("predicted")
    assert none is None and np.array_equal(sampled, context.distance_to_predicted.min(axis=2))
    assert np.array_equal(
        swept, context.widen_prediction(context.sweep_distance_to_predicted, 0.0, 1.0, 1.0).min(axis=2)
    )


def test_the_escape_fallback_ranks_by_the_same_room_as_the_full_sweep():
    rng = np.random.default_rng(3)
    context = random_context(rng, 30, covariance=False)
    room = context.nearest_obstacle("predicted", between_steps=True)[0].min(axis=1)
    assert np.array_equal(room, context.sweep_distance_to_predicted.min(axis=(1, 2)))


def test_bad_arguments_are_refused():
    context = make_context(obstacle_positions=[[1.0, 0.0]])
    with pytest.raises(ValueError, match="between_steps needs measure='surface'"):
        context.nearest_obstacle("current", measure="centre", between_steps=True)
    with pytest.raises(ValueError, match="widening needs positions='predicted'"):
        context.nearest_obstacle("current", growth=1.0)
    with pytest.raises(ValueError, match="expected current\\|predicted"):
        context.nearest_obstacle("future")
