"""Exact pruning: obstacles that cannot be the nearest at any step, and (candidate,
obstacle) pairs that no risk rule or count cone can match, are left out of a tick's
computation without changing one bit of what it decides.

The exact closest approach of a step is computed only where it may be the least over
obstacles, and predicted positions that are the current ones (a static predictor's) are
measured once: neither changes a bit either.

Each test compares the pruned computation with the straightforward one over full arrays
(tests/reference_tick.py) on random ticks: obstacles near and far, the presets' grid and
wide random control sequences, with and without a covariance. Other tests check that the
pruning does leave obstacles out, so that the equalities are not met by pruning nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference_tick import (
    SETTINGS,
    full,
    random_context,
    reference_count,
    reference_first_contact,
    reference_risk,
    wide_controls,
)

import navkit
import navkit.kernels
import navkit.plugin.context
from navkit.kernels import centre_distance, sweep_block
from navkit.plugin.context import FINAL_PAIRS_FROM_OBSTACLES
from navkit_builtins.constraints import CollisionConstraint, PredictedCollisionConstraint
from navkit_builtins.cost_terms import (
    ClearanceCost,
    CountCost,
    FutureClearanceCost,
    RiskCost,
    RiskRule,
    exponential_proximity,
)


@pytest.fixture(autouse=True, params=["numpy", "numba"])
def always_prune(request, monkeypatch):
    """Prune whatever the tick's size (the planner skips it on small ticks, where it costs
    more than it saves), with each kernel."""
    if request.param == "numba" and not navkit.kernels.numba_available():
        pytest.fail('this test needs numba, the optional extra navkit[fast]: pip install ".[fast]" (from the checkout)')
    before = navkit.kernels.selected_kernel()
    navkit.kernels.use_kernel(request.param)
    monkeypatch.setattr(navkit.plugin.context, "PRUNE_FROM_ELEMENTS", {"numpy": 0, "numba": 0})
    yield
    navkit.kernels.use_kernel(before)


def ticks(seed: int, n: int, count: int = 8):
    """Random ticks of n obstacles, alternating spreads of 4, 15 and 40 m, the presets' grid
    and wide control sequences, and covariance on every other tick."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        controls = wide_controls(rng) if i % 4 == 3 else None
        yield random_context(rng, n, covariance=i % 2 == 1, spread_m=(4.0, 15.0, 40.0)[i % 3], controls=controls)


@pytest.mark.parametrize("n", [1, 12, 60, 400])
def test_the_nearest_distance_and_row_are_those_of_the_full_arrays(n):
    for context in ticks(200 + n, n):
        for setting in SETTINGS:
            nearest, rows = context.nearest_obstacle(**setting, rows=True)
            expected, d = full(context, **setting)
            assert np.array_equal(nearest, expected), setting
            assert np.array_equal(rows, np.argmin(d, axis=2)), setting


@pytest.mark.parametrize("n", [12, 400])
def test_verdicts_violation_times_obstacle_ids_and_clearance_costs_are_unchanged(n):
    for context in ticks(300 + n, n):
        for between in (True, False):
            got = CollisionConstraint(margin_m=0.3, between_steps=between).evaluate(context)
            nearest, d = full(context, "current", between_steps=between)
            want = reference_first_contact(nearest, d, 0.3, context)
            for field in ("admissible", "violation_time_s", "obstacle_id"):
                assert np.array_equal(getattr(got, field), getattr(want, field), equal_nan=True), field
        for kwargs in ({}, {"growth": 1.0}, {"inflation_sigmas": 2.0, "growth": 0.5, "growth_max_m": 0.7}):
            got = PredictedCollisionConstraint(**kwargs).evaluate(context)
            nearest, d = full(context, "predicted", between_steps=True, **kwargs)
            want = reference_first_contact(nearest, d, 0.0, context)
            for field in ("admissible", "violation_time_s", "obstacle_id"):
                assert np.array_equal(getattr(got, field), getattr(want, field), equal_nan=True), field
        per_step = full(context, "current")[0]
        assert np.array_equal(
            ClearanceCost().cost(context), exponential_proximity(per_step.min(axis=1), context.d_safe, 5.0)
        )
        per_step = full(context, "predicted", growth=1.0)[0]
        assert np.array_equal(
            FutureClearanceCost(growth=1.0).cost(context),
            exponential_proximity(per_step.min(axis=1), context.d_safe, 5.0),
        )


RISK_TERMS = [
    RiskCost(),
    RiskCost(table="paper_literal"),
    # Bands on both sides, a rule that sees everything, and one that sees nothing but the
    # far side of a narrow cone.
    RiskCost(
        table="custom",
        rules=(
            RiskRule(0.05, 2.0, max_distance_dsafe=40.0, min_distance_dsafe=5.0),
            RiskRule(math.pi / 4, 0.7, max_distance_dsafe=2.0),
            RiskRule(math.pi, 0.3, min_distance_dsafe=60.0),
        ),
    ),
]


@pytest.mark.parametrize("n", [3, FINAL_PAIRS_FROM_OBSTACLES - 1, FINAL_PAIRS_FROM_OBSTACLES, 400])
def test_risk_and_count_costs_are_those_of_the_full_arrays(n):
    for context in ticks(400 + n, n):
        for term in RISK_TERMS:
            assert np.array_equal(term.cost(context), reference_risk(context, term.active_rules))
        for cone, reach in ((math.pi / 9, math.inf), (math.pi / 3, 3.0), (0.02, 50.0)):
            assert np.array_equal(
                CountCost(cone_rad=cone, max_distance_m=reach).cost(context), reference_count(context, cone, reach)
            )


def test_far_obstacles_are_left_out():
    # 400 obstacles over [-40, 40]^2 m around a robot whose 2 s rollouts on the presets'
    # grid stay within about 3 m of it: the nearest obstacle is about 2 m away (0.0625
    # obstacles per square metre), so only obstacles within about 7 m of the rollouts can
    # be the nearest, 150 of 6400 square metres or about 2 %; risk's cones (30 and 15
    # degrees either side of the final headings) cover about a tenth of the bearings.
    rng = np.random.default_rng(7)
    kept, pairs = [], []
    for _ in range(6):
        context = random_context(rng, 400, covariance=False, spread_m=40.0)
        kept.append(len(context.obstacles_that_may_be_nearest("predicted", between_steps=True)) / 400)
        rules = [(b, lo * context.d_safe, hi * context.d_safe) for b, lo, hi, _ in RiskCost().active_rules]
        pairs.append(len(context.final_pairs(rules)[0]) / (context.candidates.shape[0] * 400))
    assert max(kept) < 0.1, kept
    assert max(pairs) < 0.25, pairs


def test_an_obstacle_that_is_nearest_somewhere_is_kept_however_far():
    # One obstacle alone is the nearest everywhere, however far; two at the same distance
    # are both kept (a tie is never broken by pruning).
    rng = np.random.default_rng(0)
    for far in (30.0, 300.0):
        context = random_context(rng, 0, covariance=False)
        context = navkit.testing.make_context(
            state=context.state, obstacle_positions=[[far, 0.0], [-far, 0.0]], goal=(6.0, 1.0)
        )
        assert context.obstacles_that_may_be_nearest("current").tolist() == [0, 1]
        here = context.state.position
        twin = navkit.testing.make_context(
            state=context.state, obstacle_positions=[here + (far, 0.0), here + (far, 0.0)]
        )
        _, rows = twin.nearest_obstacle("current", rows=True)
        assert twin.obstacles_that_may_be_nearest("current").tolist() == [0, 1] and np.all(rows == 0)


def still_context(rng: np.random.Generator, n: int, spread_m: float) -> navkit.TickContext:
    """A random tick whose prediction holds every obstacle where it is now, as the
    ``static`` predictor's does."""
    base = random_context(rng, n, covariance=False, spread_m=spread_m)
    return navkit.testing.make_context(
        state=base.state, obstacle_positions=base.obstacles.positions, obstacle_radii=base.obstacles.radii
    )


UNWIDENED = [s for s in SETTINGS if s["positions"] == "predicted" and not {"inflation_sigmas", "growth"} & s.keys()]


@pytest.mark.parametrize("n", [12, 400])
def test_a_prediction_that_holds_still_is_measured_once_as_the_current_positions(n):
    rng = np.random.default_rng(500 + n)
    for spread in (4.0, 15.0):
        context = still_context(rng, n, spread)
        for setting in UNWIDENED:
            nearest, rows = context.nearest_obstacle(**setting, rows=True)
            expected, d = full(context, **setting)  # the predicted positions' own (K, H, N) arrays
            assert np.array_equal(nearest, expected) and np.array_equal(rows, np.argmin(d, axis=2)), setting
            current = context.nearest_obstacle(**{**setting, "positions": "current"}, rows=True)
            assert nearest is current[0] and rows is current[1], setting  # one pass, not two


def test_a_prediction_that_moves_by_one_ulp_is_measured_on_its_own():
    rng = np.random.default_rng(3)
    base = still_context(rng, 40, 4.0)
    predicted = np.array(base.prediction.positions)
    predicted[7, -1, 0] = np.nextafter(predicted[7, -1, 0], np.inf)
    context = navkit.testing.make_context(
        state=base.state,
        obstacle_positions=base.obstacles.positions,
        obstacle_radii=base.obstacles.radii,
        predicted_positions=predicted,
    )
    for setting in UNWIDENED:
        nearest, rows = context.nearest_obstacle(**setting, rows=True)
        expected, d = full(context, **setting)
        assert np.array_equal(nearest, expected) and np.array_equal(rows, np.argmin(d, axis=2)), setting
        assert nearest is not context.nearest_obstacle(**{**setting, "positions": "current"})[0], setting


def random_steps(
    rng: np.random.Generator,
    k: int,
    h: int,
    n: int,
    *,
    spread: float,
    robot_step: float,
    obstacle_step: float,
    twins: bool = False,
) -> tuple:
    """sweep_block's arguments for random rollouts (k, h) from a robot near the origin and
    n obstacle paths within ``spread`` [m] of it, each step a random one of up to
    ``robot_step`` and ``obstacle_step`` [m] (long steps cross, and come nearer between
    their ends than at either); ``twins``: obstacle 1 is obstacle 0 again, for ties.
    Returns (sampled, trajectories, here, now, path, contact, half_step)."""
    here = rng.uniform(-1, 1, 2)
    robot = here + np.cumsum(rng.uniform(-robot_step, robot_step, (k, h, 2)) / np.sqrt(2), axis=1)
    trajectories = np.concatenate([robot, np.zeros((k, h, 1))], axis=2)
    now = here + rng.uniform(-spread, spread, (n, 2))
    path = now[:, None, :] + np.cumsum(rng.uniform(-obstacle_step, obstacle_step, (n, h, 2)) / np.sqrt(2), axis=1)
    contact = rng.uniform(0.2, 0.6, n)
    if twins and n > 1:
        now[1], path[1], contact[1] = now[0], path[0], contact[0]
    steps = np.diff(np.concatenate([here[None, None, :].repeat(k, 0), robot], axis=1), axis=1)
    obstacle_steps = np.diff(np.concatenate([now[:, None, :], path], axis=1), axis=1)
    half_step = 0.5 * (np.hypot(*np.moveaxis(steps, -1, 0)).max() + np.hypot(*np.moveaxis(obstacle_steps, -1, 0)).max())
    sampled = centre_distance(trajectories, path[:, None, :, 0], path[:, None, :, 1]) - contact
    return sampled, trajectories, here, now, path, contact, half_step


def lesser_ends(sampled: np.ndarray, here: np.ndarray, now: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """(K, H, N) the lesser surface distance of each step's two ends: the start (the robot
    ``here`` and the obstacles ``now``) or the step before, and its own (``sampled``)."""
    start = np.hypot(*(here - now).T) - contact
    k, _, n = sampled.shape
    return np.minimum(np.concatenate([np.broadcast_to(start, (k, 1, n)), sampled[:, :-1]], 1), sampled)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(0, 999),
    k=st.integers(1, 8),
    h=st.integers(1, 8),
    n=st.integers(1, 40),
    spread=st.sampled_from([0.5, 1.5, 4.0]),
    robot_step=st.sampled_from([0.1, 0.3, 1.0]),
    obstacle_step=st.sampled_from([0.0, 0.2, 1.0]),
    twins=st.booleans(),
    widening=st.integers(0, 2),
)
def test_the_least_swept_distance_and_its_row_do_not_depend_on_which_approaches_are_exact(
    seed, k, h, n, spread, robot_step, obstacle_step, twins, widening, monkeypatch
):
    # Random rollouts and obstacle paths that take random steps (up to robot_step and
    # obstacle_step metres: long steps cross, and come nearer between their ends than at
    # either), twin obstacles for ties, 0-2 widening terms: the least over obstacles of the
    # swept distances less the widening, and its first row, are the same bits whether
    # every approach below SWEEP_EXACT_BELOW_M is exact or only those that may be the least
    # (bounded however few there are).
    monkeypatch.setattr(navkit.kernels, "LEAST_ONLY_FROM_APPROACHES_PER_STEP", -1)
    rng = np.random.default_rng(seed)
    sampled, trajectories, here, now, path, contact, half_step = random_steps(
        rng, k, h, n, spread=spread, robot_step=robot_step, obstacle_step=obstacle_step, twins=twins
    )
    terms = [rng.uniform(0.0, 0.5, (h, n)) for _ in range(widening)]
    every = sweep_block(sampled, trajectories, here, now, path, contact, half_step)
    least = sweep_block(sampled, trajectories, here, now, path, contact, half_step, least_only=terms)
    for term in terms:
        every, least = every - term, least - term
    assert np.array_equal(least.min(axis=2), every.min(axis=2))
    assert np.array_equal(np.argmin(least, axis=2), np.argmin(every, axis=2))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=st.integers(0, 999),
    k=st.integers(1, 30),
    h=st.integers(1, 8),
    n=st.integers(1, 30),
    exact_below_m=st.sampled_from([0.0, 0.3, 1.0, 5.0]),
    contiguous=st.booleans(),
)
def test_every_approach_computed_at_once_has_the_bits_of_each_computed_alone(
    seed, k, h, n, exact_below_m, contiguous, monkeypatch
):
    # sweep_block computes the exact approaches of a block all at once (obstacle-major)
    # where most of its steps need one, one by one where few do: the same operations on the
    # same values, so the same bits, whichever layout the sampled distances have.
    sampled, trajectories, here, now, path, contact, half_step = random_steps(
        np.random.default_rng(seed), k, h, n, spread=2.0, robot_step=0.5, obstacle_step=0.4
    )
    if contiguous:
        sampled = np.ascontiguousarray(sampled)
    results = []
    for dense_from in (0.0, 2.0):  # every block at once; every block one by one
        monkeypatch.setattr(navkit.kernels, "DENSE_APPROACHES_FROM", dense_from)
        results.append(sweep_block(sampled, trajectories, here, now, path, contact, half_step, exact_below_m))
    at_once, alone = results
    assert at_once.view(np.int64).tolist() == alone.view(np.int64).tolist()
    assert (
        at_once <= lesser_ends(sampled, here, now, contact) + 1e-12
    ).all()  # never farther than the nearer end (but for rounding)


def test_approaches_that_cannot_be_the_least_are_not_computed():
    # 400 obstacles within 4 m of the robot (6 a square metre): at each step tens of them
    # pass within a metre, where every approach is computed exactly, and several come
    # nearer between the step's ends than at either; but only the nearest few can be the
    # least, and the others keep the lesser of the two ends.
    context = random_context(np.random.default_rng(5), 400, covariance=False, spread_m=4.0)
    path = context.prediction.positions
    sampled = context.distance_to_predicted
    here, now, contact = context.state.position, context.obstacles.positions, context.contact_distance
    args = (sampled, context.trajectories, here, now, path, contact, context._half_step(path))
    every, least = sweep_block(*args), sweep_block(*args, least_only=[])
    ends = lesser_ends(sampled, here, now, contact)
    closer = every != ends  # where an exact approach comes out nearer than either end
    assert closer.sum() > 5 * context.candidates.shape[0] * 20  # more than 5 a step
    assert np.count_nonzero(least != ends) < 0.1 * closer.sum()
    assert np.array_equal(least[least != ends], every[least != ends])


PRESETS = [
    "conventional",
    "conventional_map",
    "conventional_mppi",
    "enhanced",
    "enhanced_contingency",
    "enhanced_map",
    "enhanced_mppi",
    "enhanced_mppi_contingency",
    pytest.param("enhanced_mppi_nav2", marks=pytest.mark.slow),
    "enhanced_safe",
]


def test_the_whole_tick_test_covers_every_preset_that_measures_distances():
    from navkit.assembly.composition import preset_names

    listed = {p if isinstance(p, str) else p.values[0] for p in PRESETS}
    assert listed == set(preset_names()) - {"orca", "social_force"}


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.slow
def test_whole_ticks_decide_as_without_pruning(preset, registry, monkeypatch):
    """Commands, admissible sets, violation times, obstacle ids and raw costs of whole ticks
    through LocalPlanner.plan, with pruning and with pruning switched off."""

    def unpruned(self, positions, **kwargs):
        return np.arange(len(self.obstacles))

    def every_approach(*args, least_only=None, **kwargs):
        return sweep_block(*args, **kwargs)

    def run(pruned: bool) -> list:
        rng = np.random.default_rng(11)
        planner = navkit.build_local_planner(preset, registry=registry)
        out = []
        with monkeypatch.context() as patch:
            if not pruned:
                patch.setattr(navkit.plugin.context.TickContext, "obstacles_that_may_be_nearest", unpruned)
                patch.setattr(navkit.plugin.context, "FINAL_PAIRS_FROM_OBSTACLES", 10**9)
                patch.setattr(navkit.kernels, "sweep_block", every_approach)
                patch.setattr(
                    navkit.plugin.context.TickContext, "_prediction_holds_still", property(lambda self: False)
                )
            for i in range(16):
                n = (12, 150)[i % 2]
                planner.reset(seed=i)
                state = navkit.RobotState(
                    *rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi), rng.uniform(0, 1.5), rng.uniform(-1, 1)
                )
                start = state.position + rng.uniform(-(4.0, 25.0)[i % 2], (4.0, 25.0)[i % 2], (n, 2))
                velocity = rng.uniform(-0.74, 0.74, (n, 2))
                planner.plan(state, (10.0, 10.0), navkit.observations(start, 0.15, time_s=0.0))
                decision = planner.plan(
                    state, (10.0, 10.0), navkit.observations(start + 0.1 * velocity, 0.15, time_s=0.1)
                )
                e = decision.explanation
                out.append(
                    (
                        decision.command,
                        e.admissible.copy(),
                        e.violation_time_s.copy(),
                        e.obstacle_id.copy(),
                        e.raw_costs.copy(),
                        e.rejected_by.copy(),
                    )
                )
        return out

    for got, want in zip(run(True), run(False), strict=True):
        assert got[0] == want[0]
        for a, b in zip(got[1:], want[1:], strict=True):
            assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def test_bounds_that_prove_nothing_keep_every_obstacle():
    # Non-finite controls (which the local planner refuses, but a context built by hand can
    # hold) make the half-step bound NaN: pruning must then keep everything, and the pass
    # still equals the full arrays.
    rng = np.random.default_rng(2)
    controls = wide_controls(rng)
    controls[:, 5:, 0] = np.nan
    base = random_context(rng, 60, covariance=False, controls=wide_controls(rng))
    context = navkit.TickContext(
        **{
            **{
                f: getattr(base, f)
                for f in (
                    "now_s",
                    "state",
                    "limits",
                    "goal",
                    "candidates",
                    "time_axis",
                    "trajectories",
                    "obstacles",
                    "prediction",
                    "window",
                )
            },
            "controls": controls,
        }
    )
    assert context.obstacles_that_may_be_nearest("predicted", between_steps=True).size == 0
    context.nearest_obstacle("predicted")  # the sampled pass first, so the swept one prunes alone
    nearest, rows = context.nearest_obstacle("predicted", between_steps=True, rows=True)
    expected, d = full(context, "predicted", between_steps=True)
    assert (
        np.isfinite(nearest).all() and np.array_equal(nearest, expected) and np.array_equal(rows, np.argmin(d, axis=2))
    )
