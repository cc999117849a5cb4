"""Properties of the planner over random ticks, for the paper's two presets, their MPPI
counterparts (enhanced_mppi also at Nav2's size) and enhanced_contingency (as shipped,
and guarding every obstacle's reachable disc: tests/enhanced_contingency_guard_all.toml):
commands stay in the dynamic window and the robot's limits, are never NaN, are
deterministic; costs stay in their ranges; a fallback runs exactly when nothing is
admissible."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import navkit

PRESETS = (
    "conventional",
    "enhanced",
    "conventional_mppi",
    "enhanced_mppi",
    pytest.param("enhanced_mppi_nav2", marks=pytest.mark.slow),  # 56 steps: about 2 s a test
)
# The contingency presets' ticks cost 0.05-0.5 s; guarding every obstacle's reachable disc
# is the slowest.
CONTINGENCY = (
    "enhanced_contingency",
    pytest.param(str(Path(__file__).with_name("enhanced_contingency_guard_all.toml")), marks=pytest.mark.slow),
)
LIMITS = navkit.RobotLimits()  # Table 1 of Hahn 2025: v in [0, 1.5] m/s, |omega| <= 1 rad/s
PERIOD = 0.1

SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])

coordinate = st.floats(-4.0, 4.0, allow_nan=False)
speed = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def ticks(draw: st.DrawFn) -> dict:
    """A robot state (within the limits or up to 0.5 outside them), a goal, and 0-15
    obstacles seen at two instants one control period apart (so velocities are known)."""
    state = navkit.RobotState(
        draw(coordinate),
        draw(coordinate),
        draw(st.floats(-math.pi, math.pi)),
        v=draw(st.floats(LIMITS.v_min - 0.5, LIMITS.v_max + 0.5)),
        omega=draw(st.floats(-LIMITS.omega_max - 0.5, LIMITS.omega_max + 0.5)),
    )
    goal = (draw(coordinate), draw(coordinate))
    n = draw(st.integers(0, 15))
    positions = np.array(
        draw(st.lists(st.tuples(coordinate, coordinate), min_size=n, max_size=n)), dtype=float
    ).reshape(n, 2)
    velocities = np.array(draw(st.lists(st.tuples(speed, speed), min_size=n, max_size=n)), dtype=float).reshape(n, 2)
    radius = draw(st.floats(0.05, 0.4))
    return {"state": state, "goal": goal, "before": positions - PERIOD * velocities, "now": positions, "radius": radius}


@pytest.fixture(scope="module")
def shared_registry() -> navkit.ComponentRegistry:
    return navkit.load_plugins().registry


def decide(preset: str, registry: navkit.ComponentRegistry, tick: dict) -> navkit.Decision:
    """A fresh planner of ``preset`` fed the tick's two observations; the second decision."""
    planner = navkit.build_local_planner(preset, registry=registry, limits=LIMITS, control_period_s=PERIOD)
    planner.plan(tick["state"], tick["goal"], navkit.observations(tick["before"], tick["radius"], time_s=0.0))
    return planner.plan(tick["state"], tick["goal"], navkit.observations(tick["now"], tick["radius"], time_s=PERIOD))


# --- the invariants, each written once ------------------------------------------------------


def command_lies_in_the_dynamic_window(decision: navkit.Decision) -> None:
    assert decision.window.contains(*decision.command)


def command_respects_the_robots_limits(decision: navkit.Decision) -> None:
    v, omega = decision.command
    assert LIMITS.v_min <= v <= LIMITS.v_max and abs(omega) <= LIMITS.omega_max


def command_is_finite(decision: navkit.Decision) -> None:
    assert np.isfinite(decision.command).all()


def heading_cost_lies_between_zero_and_pi(decision: navkit.Decision) -> None:
    # An absolute angle error wrapped to [-pi, pi) has magnitude in [0, pi].
    heading = decision.explanation.raw("heading")
    assert ((heading >= 0.0) & (heading <= math.pi)).all()


def falls_back_exactly_when_no_candidate_is_admissible(decision: navkit.Decision) -> None:
    nothing = not decision.explanation.admissible.any()
    assert (decision.fallback != "") == nothing
    # Every preset escapes (no static geometry here), so none brakes.
    assert not decision.braking


def chosen_candidate_is_admissible_unless_falling_back(decision: navkit.Decision) -> None:
    e = decision.explanation
    if decision.fallback:
        return
    if decision.index >= 0:
        assert bool(e.admissible[decision.index])
    else:  # mppi: a weighted average, within the range of the admissible candidates' commands
        chosen_from = e.candidates[e.admissible]
        assert np.all(np.asarray(decision.command) >= chosen_from.min(axis=0) - 1e-9)
        assert np.all(np.asarray(decision.command) <= chosen_from.max(axis=0) + 1e-9)


def normalised_costs_lie_in_the_unit_interval_on_admissible_candidates(decision: navkit.Decision) -> None:
    # min-max normalisation (every preset) maps each term onto [0, 1].
    e = decision.explanation
    normalised = e.normalised_costs[:, e.admissible]
    assert ((normalised >= 0.0) & (normalised <= 1.0)).all()


INVARIANTS = (
    command_lies_in_the_dynamic_window,
    command_respects_the_robots_limits,
    command_is_finite,
    heading_cost_lies_between_zero_and_pi,
    falls_back_exactly_when_no_candidate_is_admissible,
    chosen_candidate_is_admissible_unless_falling_back,
    normalised_costs_lie_in_the_unit_interval_on_admissible_candidates,
)


def keeps_every_invariant(decision: navkit.Decision) -> None:
    """Every invariant above on ``decision``; a failure names the invariant it broke."""
    for invariant in INVARIANTS:
        try:
            invariant(decision)
        except AssertionError as broken:
            raise AssertionError(f"{invariant.__name__}: {broken}") from broken


@pytest.mark.parametrize("preset", PRESETS + CONTINGENCY, ids=lambda p: Path(p).stem)
@SETTINGS
@given(tick=ticks())
def test_every_decision_keeps_every_invariant_and_repeats_itself(shared_registry, preset: str, tick: dict) -> None:
    """Every invariant above, and the bit-identical command of a second planner built the
    same way and fed the same observations, on one pair of decisions per example: each
    invariant gets its 80 examples, as it did in a test of its own, at a fraction of the
    ticks (one test per invariant decided each example again for every invariant)."""
    decision = decide(preset, shared_registry, tick)
    assert decide(preset, shared_registry, tick).command == decision.command, "a second planner decided otherwise"
    keeps_every_invariant(decision)
