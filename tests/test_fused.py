"""The dwa selector's fused evaluation (navkit.plugin.fused, navkit_builtins.fused_dwa): a
composition of built-in constraints and cost terms, measured in one compiled pass, gives
the bits of the components' own evaluate and cost; anything it does not know is left to
the per-component path, and so is every tick it does not apply to."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from reference_tick import random_context, wide_controls

import navkit
from conftest import require_extra
from navkit import kernels
from navkit.plugin import fuses
from navkit.plugin.context import FINAL_PAIRS_FROM_OBSTACLES
from navkit_builtins.constraints import CollisionConstraint, ContingencyConstraint, PredictedCollisionConstraint
from navkit_builtins.cost_terms import (
    ClearanceCost,
    CountCost,
    FutureClearanceCost,
    GoalDistanceCost,
    HeadingCost,
    RiskCost,
    RiskRule,
    VelocityCost,
)
from navkit_builtins.fused_dwa import fused_dwa
from navkit_builtins.selectors import DWASelector, MPPISelector
from navkit_builtins.static_map import StaticClearanceCost, StaticCollisionConstraint

pytestmark = pytest.mark.usefixtures("restore_kernel")

#: Compositions the fused pass knows, each (constraints, cost terms): the presets' and
#: every parameter that changes what the pass measures.
COMPOSITIONS = {
    "enhanced": (
        [PredictedCollisionConstraint()],
        [
            HeadingCost(arrival_radius_m=0.2),
            GoalDistanceCost(),
            ClearanceCost(),
            FutureClearanceCost(),
            RiskCost(),
            CountCost(),
        ],
    ),
    "conventional": (
        [CollisionConstraint(margin_m=0.3)],
        [HeadingCost(arrival_radius_m=0.2), VelocityCost(), ClearanceCost()],
    ),
    "widened": (
        [PredictedCollisionConstraint(growth=1.0, growth_max_m=1.0, inflation_sigmas=2.0, margin_m=0.05)],
        [
            HeadingCost(),
            GoalDistanceCost(measure="final"),
            VelocityCost(),
            ClearanceCost(look_ahead_s=0.55, steps="final", gain=3.0),
            FutureClearanceCost(growth=0.5, growth_max_m=0.7, inflation_sigmas=1.0, distance="centre"),
            RiskCost(table="paper_literal", betas=(0.3, 0.1, 2.0, 0.0, 1.0)),
            CountCost(cone_rad=math.pi / 4, max_distance_m=3.0),
        ],
    ),
    "unswept": (
        [CollisionConstraint(between_steps=False), PredictedCollisionConstraint(between_steps=False, margin_m=0.1)],
        [
            ClearanceCost(distance="centre", look_ahead_s=1.0),
            FutureClearanceCost(steps="final"),
            RiskCost(
                table="custom",
                rules=(
                    RiskRule(math.pi / 3, 2.0, max_distance_dsafe=4.0),
                    RiskRule(math.pi, 0.5, min_distance_dsafe=4.0),
                ),
            ),
            RiskCost(),
            CountCost(),
            CountCost(cone_rad=math.pi, max_distance_m=1.5),
        ],
    ),
    "two sweeps": (
        [CollisionConstraint(), PredictedCollisionConstraint()],
        [FutureClearanceCost(growth=1.0), ClearanceCost()],
    ),
}


def _bits(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    return a.view(np.uint64) if a.dtype == float else a


def _per_component(make, constraints, terms):
    context = make()  # a fresh context: nothing cached from the fused pass
    results = [c.evaluate(context) for c in constraints]
    raw = np.array([t.cost(context) for t in terms], dtype=float).reshape(len(terms), -1)
    return results, raw


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 999),
    n=st.integers(1, FINAL_PAIRS_FROM_OBSTACLES - 1),
    covariance=st.booleans(),
    wide=st.booleans(),
    spread_m=st.sampled_from([1.0, 3.0, 8.0]),
)
def test_the_fused_pass_gives_the_components_own_bits(seed, n, covariance, wide, spread_m):
    require_extra("numba", "fast")
    kernels.use_kernel("numba")

    # The presets' grid (up to 264 candidates x 20 steps) fuses up to 15 obstacles; 60 wide
    # sequences up to FINAL_PAIRS_FROM_OBSTACLES - 1.
    obstacles = n if wide else min(n, 15)

    def make():
        rng = np.random.default_rng(seed)
        controls = wide_controls(rng, k=60) if wide else None
        return random_context(rng, obstacles, covariance=covariance, spread_m=spread_m, controls=controls)

    for name, (constraints, terms) in COMPOSITIONS.items():
        fused = fused_dwa(constraints, terms)
        assert fused is not None, name
        context = make()
        assert fuses(context)
        results, raw = fused.evaluate(context)
        expected_results, expected_raw = _per_component(make, constraints, terms)
        np.testing.assert_array_equal(_bits(raw), _bits(expected_raw), err_msg=name)
        for got, expected in zip(results, expected_results, strict=True):
            np.testing.assert_array_equal(got.admissible, expected.admissible, err_msg=name)
            np.testing.assert_array_equal(_bits(got.violation_time_s), _bits(expected.violation_time_s), err_msg=name)
            np.testing.assert_array_equal(got.obstacle_id, expected.obstacle_id, err_msg=name)


def test_ties_go_to_the_first_row_as_in_the_components():
    # Every obstacle twice, at the same place with the same radius: every distance a tie.
    require_extra("numba", "fast")
    kernels.use_kernel("numba")
    rng = np.random.default_rng(7)
    base = random_context(rng, 6, covariance=False, spread_m=1.5)
    positions = np.repeat(base.obstacles.positions, 2, axis=0)
    predicted = np.repeat(base.prediction.positions, 2, axis=0)

    def make():
        return navkit.testing.make_context(
            state=base.state,
            goal=base.goal,
            obstacle_positions=positions,
            predicted_positions=predicted,
            obstacle_radii=0.3,
            obstacle_ids=list(range(100, 112)),
        )

    constraints, terms = COMPOSITIONS["two sweeps"]
    results, _ = fused_dwa(constraints, terms).evaluate(make())
    expected, _ = _per_component(make, constraints, terms)
    assert any((~r.admissible).any() for r in expected)  # the test reads some rows
    for got, want in zip(results, expected, strict=True):
        np.testing.assert_array_equal(got.obstacle_id, want.obstacle_id)
        assert set(want.obstacle_id[~want.admissible] - 100) <= set(range(0, 12, 2))  # the first of each pair


@dataclass(frozen=True)
class _OwnHeading(HeadingCost):
    """A subclass, which may change any rule: not fused."""


@pytest.mark.parametrize(
    "constraints, terms",
    [
        ([PredictedCollisionConstraint(), ContingencyConstraint()], [HeadingCost()]),
        ([PredictedCollisionConstraint()], [_OwnHeading()]),
    ],
    ids=["contingency", "subclass"],
)
def test_a_component_the_pass_does_not_know_is_not_fused(constraints, terms):
    assert fused_dwa(constraints, terms) is None
    assert DWASelector().fuse(constraints, terms) is None


def test_only_the_built_in_selectors_themselves_fuse():
    constraints, terms = COMPOSITIONS["enhanced"]

    @dataclass(frozen=True)
    class OwnDWA(DWASelector):
        pass

    @dataclass(frozen=True)
    class OwnMPPI(MPPISelector):
        pass

    assert DWASelector().fuse(constraints, terms) is not None
    assert MPPISelector().fuse(constraints, terms) is not None
    assert OwnDWA().fuse(constraints, terms) is None
    assert OwnMPPI().fuse(constraints, terms) is None
    assert navkit.plugin.Selector.fuse(OwnDWA(), constraints, terms) is None  # the default: no fused evaluation


def _tick(planner, n):
    rng = np.random.default_rng(3)
    state = navkit.RobotState(0.0, 0.0, 0.2, 0.8, 0.1)
    positions = rng.uniform(-4, 4, (n, 2))
    planner.stage_clock = lambda: 0
    planner.reset()
    planner.plan(state, (5.0, 1.0), navkit.observations(positions, 0.2, 0.0))
    return planner.plan(state, (5.0, 1.0), navkit.observations(positions + 0.05, 0.2, 0.1))


def test_the_planner_fuses_small_ticks_only_with_declared_checks_and_the_compiled_kernel():
    require_extra("numba", "fast")
    kernels.use_kernel("numba")
    declared = navkit.build_local_planner("enhanced", checks="declared")
    _tick(declared, 12)
    assert "fused" in declared.stage_times and "cost_term:risk" not in declared.stage_times
    _tick(declared, FINAL_PAIRS_FROM_OBSTACLES)  # beyond the fused pass: component by component
    assert "cost_term:risk" in declared.stage_times
    _tick(declared, 0)
    assert "cost_term:risk" in declared.stage_times
    full = navkit.build_local_planner("enhanced", checks="full")
    _tick(full, 12)
    assert "fused" not in full.stage_times  # never asked: the two paths stay comparable
    kernels.use_kernel("numpy")
    _tick(declared, 12)
    assert "cost_term:risk" in declared.stage_times
    assert declared.stage_component("fused").startswith("selector 'dwa' (plugin 'navkit.selectors')'s fused evaluation")


def test_a_third_party_fused_evaluation_is_checked_and_blamed(monkeypatch):
    # A selector that is not declared light has what its fused evaluation returns checked.
    require_extra("numba", "fast")
    kernels.use_kernel("numba")

    class Wrong:
        def evaluate(self, context):
            return [], np.zeros((6, context.candidates.shape[0]))

    planner = navkit.build_local_planner("enhanced", checks="declared")
    planner._fused = Wrong()
    object.__setattr__(planner._selector, "light", False)
    with pytest.raises(
        navkit.PluginError,
        match=r"selector 'dwa' \(plugin 'navkit\.selectors'\) at t=0\.\d+ s: "
        r"fused evaluation: 0 constraint results for 1 constraints",
    ):
        _tick(planner, 12)


def test_the_mppi_selector_fuses_too_and_decides_the_same(tmp_path):
    require_extra("numba", "fast")
    kernels.use_kernel("numba")
    small = tmp_path / "small_mppi.toml"
    small.write_text('extends = "enhanced_mppi"\n\n[trajectories]\nsamples = 150\n')
    declared = navkit.build_local_planner(small, checks="declared")
    full = navkit.build_local_planner(small, checks="full")
    for n in (3, 12):
        decisions = [_tick(planner, n) for planner in (declared, full)]
        assert "fused" in declared.stage_times and "cost_term:risk" not in declared.stage_times
        assert decisions[0].command == decisions[1].command
        np.testing.assert_array_equal(decisions[0].explanation.raw_costs, decisions[1].explanation.raw_costs)
        np.testing.assert_array_equal(decisions[0].explanation.total_cost, decisions[1].explanation.total_cost)


@pytest.mark.parametrize("seed", range(3))
def test_the_static_map_is_called_as_it_is_within_the_fused_evaluation(seed):
    # enhanced_map's composition: the static map's components keep their own code, in
    # composition order, among the fused ones; a wall across the robot's way rejects some.
    require_extra("numba", "fast")
    kernels.use_kernel("numba")
    constraints = [PredictedCollisionConstraint(), StaticCollisionConstraint(margin_m=0.05)]
    terms = [*COMPOSITIONS["enhanced"][1], StaticClearanceCost()]
    wall = shapely.box(1.0, -3.0, 1.3, 3.0)

    def make():
        rng = np.random.default_rng(seed)
        base = random_context(rng, 8, covariance=False, spread_m=3.0)
        return navkit.testing.make_context(
            state=navkit.RobotState(0.0, 0.0, 0.0, 1.0, 0.0),
            goal=(6.0, 1.0),
            obstacle_positions=base.obstacles.positions,
            predicted_positions=base.prediction.positions,
            obstacle_radii=base.obstacles.radii,
            static_geometry=wall,
        )

    fused = fused_dwa(constraints, terms)
    assert fused is not None
    results, raw = fused.evaluate(make())
    expected_results, expected_raw = _per_component(make, constraints, terms)
    assert (~expected_results[1].admissible).any()  # the wall rejects some
    np.testing.assert_array_equal(_bits(raw), _bits(expected_raw))
    for got, want in zip(results, expected_results, strict=True):
        np.testing.assert_array_equal(got.admissible, want.admissible)
        np.testing.assert_array_equal(_bits(got.violation_time_s), _bits(want.violation_time_s))
        np.testing.assert_array_equal(got.obstacle_id, want.obstacle_id)
