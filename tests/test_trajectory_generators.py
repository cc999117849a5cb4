"""Trajectory generators: dwa_grid, dwa_resolution, mppi_sampler, the two integrations,
the checks the local planner makes on what a generator returns, and the [trajectories]
table of a composition."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import navkit
from navkit.assembly.composition import composition_from_table
from navkit.errors import ConfigError, PluginError
from navkit.plugin.components import TrajectoryBatch, TrajectoryGenerator, TrajectoryRequest
from navkit.plugin.rollout import rollout, rollout_controls, rollout_time_axis
from navkit.plugin.window import DynamicWindow
from navkit_builtins.trajectory_generators import DWAGrid, DWAResolution, MPPISampler, resolution_axis

AXIS = rollout_time_axis(2.0, 0.1)


def request(state=None, limits=None, previous=None, previous_time=None, now=1.0, axis=AXIS, period=0.1):
    return TrajectoryRequest(
        now,
        state or navkit.RobotState(0.0, 0.0, 0.0),
        limits or navkit.RobotLimits(),
        period,
        axis,
        previous,
        previous_time,
    )


# --- the bounds every generator keeps (hypothesis) ------------------------------------------

limits_strategy = st.builds(
    navkit.RobotLimits,
    radius_m=st.just(0.1),
    v_min=st.floats(-1.0, 0.0),
    v_max=st.floats(0.2, 2.0),
    omega_max=st.floats(0.2, 2.0),
    linear_acceleration=st.floats(0.2, 3.0),
    angular_acceleration=st.floats(0.2, 5.0),
)

GENERATORS = {
    "dwa_grid": lambda: DWAGrid(linear_samples=5, angular_samples=7),
    "dwa_grid_turn_first": lambda: DWAGrid(linear_samples=4, angular_samples=5, integration="turn_then_move"),
    "dwa_resolution": lambda: DWAResolution(linear_resolution=0.05, angular_resolution=0.1, endpoint=False),
    "mppi_sampler": lambda: MPPISampler(samples=40, sigma_v=0.5, sigma_omega=0.8),
}


@pytest.mark.parametrize("name", sorted(GENERATORS))
@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(
    limits=limits_strategy,
    v=st.floats(-1.5, 2.5),
    omega=st.floats(-2.5, 2.5),
    previous=st.none() | st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=20, max_size=20),
    elapsed_steps=st.integers(0, 25),
    period=st.sampled_from([0.05, 0.1, 0.25]),
)
def test_every_command_is_within_the_limits_and_the_acceleration_bounds(
    name, limits, v, omega, previous, elapsed_steps, period
):
    generator = GENERATORS[name]()
    generator.reset(3)
    now = 5.0
    prev = None if previous is None else np.array(previous, dtype=float)
    batch = generator.generate(
        request(
            navkit.RobotState(0.0, 0.0, 0.4, v, omega),
            limits,
            prev,
            None if prev is None else now - period * elapsed_steps,
            now,
            period=period,
        )
    )
    controls = batch.controls
    tol = 1e-9
    # The first command is reachable within one control period; later steps of 0.1 s.
    window = DynamicWindow.reachable(navkit.RobotState(0.0, 0.0, 0.4, v, omega), limits, period)
    assert np.all(np.isfinite(controls)) and np.all(np.isfinite(batch.trajectories))
    # Within the robot's limits at every step.
    assert np.all(controls[..., 0] >= limits.v_min - tol) and np.all(controls[..., 0] <= limits.v_max + tol)
    assert np.all(np.abs(controls[..., 1]) <= limits.omega_max + tol)
    first = batch.commands
    assert np.array_equal(first, controls[:, 0])
    assert np.all(first[:, 0] >= window.v_low - tol) and np.all(first[:, 0] <= window.v_high + tol)
    assert np.all(first[:, 1] >= window.omega_low - tol) and np.all(first[:, 1] <= window.omega_high + tol)
    # Every later step changes v by at most a * dt and omega by at most alpha * dt.
    change = np.abs(np.diff(controls, axis=1))
    assert np.all(change[..., 0] <= limits.linear_acceleration * 0.1 + tol)
    assert np.all(change[..., 1] <= limits.angular_acceleration * 0.1 + tol)


# --- dwa_resolution: a grid worked out by hand ----------------------------------------------


def test_resolution_axis_ends_included_and_excluded():
    # 0.2 to 0.5 in steps of 0.1: 0.2, 0.3, 0.4 and, with the end, 0.5.
    assert resolution_axis(0.2, 0.5, 0.1, endpoint=True) == pytest.approx([0.2, 0.3, 0.4, 0.5], abs=1e-12)
    assert resolution_axis(0.2, 0.5, 0.1, endpoint=False) == pytest.approx([0.2, 0.3, 0.4], abs=1e-12)
    # -0.3 to 0.3 in steps of 0.25: -0.3, -0.05, 0.2, and the end 0.3 only when included.
    assert resolution_axis(-0.3, 0.3, 0.25, endpoint=True) == pytest.approx([-0.3, -0.05, 0.2, 0.3], abs=1e-12)
    assert resolution_axis(-0.3, 0.3, 0.25, endpoint=False) == pytest.approx([-0.3, -0.05, 0.2], abs=1e-12)
    # A window of one point is that point either way.
    assert resolution_axis(1.5, 1.5, 0.1, endpoint=False).tolist() == [1.5]
    assert resolution_axis(1.5, 1.5, 0.1, endpoint=True).tolist() == [1.5]


@pytest.mark.parametrize(
    ("endpoint", "v_axis", "w_axis"),
    [
        (True, [0.2, 0.3, 0.4, 0.5], [-0.3, -0.05, 0.2, 0.3]),
        # numpy.arange's own set: the window's lower edge is 0.35 - 1.5 x 0.1 =
        # 0.19999999999999996 in floating point, so arange takes ceil((0.5 - 0.19999999999999996)
        # / 0.1) = ceil(3.0000000000000004) = 4 speeds, the last 0.49999999999999994, a hair
        # below the upper edge; the turn rates, ceil(0.6000000000000001 / 0.25) = 3.
        (False, [0.2, 0.3, 0.4, 0.5], [-0.3, -0.05, 0.2]),
    ],
)
def test_dwa_resolution_samples_the_window_by_hand(endpoint, v_axis, w_axis):
    # At v = 0.35 m/s, omega = 0 with 1.5 m/s^2 and 3 rad/s^2 over 0.1 s the window is
    # [0.2, 0.5] m/s x [-0.3, 0.3] rad/s.
    state = navkit.RobotState(0.0, 0.0, 0.0, 0.35, 0.0)
    batch = DWAResolution(linear_resolution=0.1, angular_resolution=0.25, endpoint=endpoint).generate(request(state))
    expected = [(v, w) for v in v_axis for w in w_axis]  # rows by v, then omega
    np.testing.assert_allclose(batch.commands, expected, rtol=0, atol=1e-12)
    assert (batch.window.v_low, batch.window.v_high) == pytest.approx((0.2, 0.5))
    # Each candidate holds its command over the horizon.
    assert np.array_equal(batch.controls, np.broadcast_to(batch.commands[:, None, :], (len(expected), 20, 2)))


def test_dwa_resolution_refuses_a_resolution_that_would_give_too_many_candidates(tmp_path):
    table = _table({"name": "dwa_resolution", "linear_resolution": 0.0001, "angular_resolution": 0.0001})
    composition = composition_from_table(table, navkit.load_plugins().registry, source="fine.toml")
    with pytest.raises(ConfigError, match=r"fine.toml: trajectories: .*dwa_resolution.* at most 20000"):
        navkit.LocalPlanner(composition, navkit.load_plugins().registry, navkit.RobotLimits(), 0.1)


# --- the two integrations: a short arc by hand ----------------------------------------------

QUARTER = math.pi / 2
# Two steps of 0.5 s at 1 m/s turning at pi/2 rad/s, from the origin facing +x.
MOVE_THEN_TURN = [(0.5, 0.0, math.pi / 4), (0.5 + 0.5 * math.cos(math.pi / 4), 0.5 * math.sin(math.pi / 4), QUARTER)]
TURN_THEN_MOVE = [
    (0.5 * math.cos(math.pi / 4), 0.5 * math.sin(math.pi / 4), math.pi / 4),
    (0.5 * math.cos(math.pi / 4), 0.5 * math.sin(math.pi / 4) + 0.5, QUARTER),
]


@pytest.mark.parametrize(
    ("integration", "expected"), [("move_then_turn", MOVE_THEN_TURN), ("turn_then_move", TURN_THEN_MOVE)]
)
def test_integrations_give_the_hand_derived_poses_of_an_arc(integration, expected):
    axis = rollout_time_axis(1.0, 0.5)
    state = navkit.RobotState(0.0, 0.0, 0.0)
    constant = rollout(state, np.array([[1.0, QUARTER]]), axis, integration)
    stepped = rollout_controls(state, np.array([[[1.0, QUARTER], [1.0, QUARTER]]]), axis, integration)
    np.testing.assert_allclose(constant[0], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(stepped[0], expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("integration", ["move_then_turn", "turn_then_move"])
def test_changing_controls_follow_each_step(integration):
    # Step 1: 1 m/s at +pi/2 rad/s for 0.5 s; step 2: 0.5 m/s at -pi/2 rad/s for 0.5 s.
    axis = rollout_time_axis(1.0, 0.5)
    poses = rollout_controls(
        navkit.RobotState(0.0, 0.0, 0.0), np.array([[[1.0, QUARTER], [0.5, -QUARTER]]]), axis, integration
    )[0]
    c = math.cos(math.pi / 4)
    if integration == "move_then_turn":
        # Move along 0, turn to pi/4; move 0.25 m along pi/4, turn back to 0.
        expected = [(0.5, 0.0, math.pi / 4), (0.5 + 0.25 * c, 0.25 * c, 0.0)]
    else:
        # Turn to pi/4, move 0.5 m; turn back to 0, move 0.25 m along +x.
        expected = [(0.5 * c, 0.5 * c, math.pi / 4), (0.5 * c + 0.25, 0.5 * c, 0.0)]
    np.testing.assert_allclose(poses, expected, rtol=0, atol=1e-12)


def test_turn_then_move_reaches_the_generators_candidates():
    state = navkit.RobotState(1.0, 2.0, 0.5, 0.6, 0.4)
    batch = DWAGrid(linear_samples=3, angular_samples=3, integration="turn_then_move").generate(request(state))
    assert np.allclose(batch.trajectories, rollout(state, batch.commands, AXIS, "turn_then_move"))
    assert not np.allclose(batch.trajectories, rollout(state, batch.commands, AXIS, "move_then_turn"))


def test_reversing_and_turning_in_place_are_candidates_when_the_limits_allow():
    limits = navkit.RobotLimits(v_min=-0.5)
    batch = DWAGrid(linear_samples=3, angular_samples=3).generate(request(navkit.RobotState(0.0, 0.0, 0.0), limits))
    v, omega = batch.commands[:, 0], batch.commands[:, 1]
    assert v.min() == pytest.approx(-0.15)  # 1.5 m/s^2 over 0.1 s, backwards
    backwards = np.flatnonzero((v < 0) & (omega == 0))[0]
    assert batch.trajectories[backwards, -1, 0] == pytest.approx(-0.15 * 2.0)  # 2 s in reverse along -x
    spinning = np.flatnonzero((v == 0) & (omega != 0))
    assert spinning.size == 2  # at rest, +-0.3 rad/s on the spot
    assert np.allclose(batch.trajectories[spinning, :, :2], 0.0)


# --- mppi_sampler -------------------------------------------------------------------------


def test_mppi_sampler_is_seeded_and_warm_started_from_the_shifted_previous_solution():
    previous = np.column_stack([np.linspace(0.5, 0.9, 20), np.zeros(20)])
    state = navkit.RobotState(0.0, 0.0, 0.0, 0.5, 0.0)
    a, b = MPPISampler(samples=30, seed=4), MPPISampler(samples=30, seed=4)
    a.reset(9)
    b.reset(9)
    first = a.generate(request(state, previous=previous, previous_time=0.9, now=1.0))
    assert np.array_equal(
        first.controls, b.generate(request(state, previous=previous, previous_time=0.9, now=1.0)).controls
    )
    # Sample 0 is the previous solution moved one step on, its last row repeated, made
    # feasible: from 0.5 m/s the ramp 0.52, 0.54, ... is within 1.5 m/s^2.
    shifted = np.concatenate([previous[1:], previous[-1:]])
    np.testing.assert_allclose(first.controls[0], shifted.tolist(), rtol=0, atol=1e-12)
    # Another seed, other samples; the same seed after a reset, the same samples again.
    b.reset(10)
    assert not np.array_equal(
        first.controls, b.generate(request(state, previous=previous, previous_time=0.9, now=1.0)).controls
    )
    a.reset(9)
    assert np.array_equal(
        first.controls, a.generate(request(state, previous=previous, previous_time=0.9, now=1.0)).controls
    )


def test_mppi_sampler_holds_the_current_velocity_without_a_previous_solution():
    state = navkit.RobotState(0.0, 0.0, 0.0, 0.7, -0.2)
    batch = MPPISampler(samples=5, sigma_v=0.3).generate(request(state))
    assert np.allclose(batch.controls[0], [0.7, -0.2])
    assert batch.controls[1:].std(axis=0)[:, 0].mean() > 0.05  # the others are spread


# --- what the local planner checks ----------------------------------------------------------


class _Faulty(TrajectoryGenerator):
    """A generator that breaks one rule, chosen by ``fault``."""

    name = "faulty"

    def __init__(self, fault: str = "window") -> None:
        self.fault = fault

    def generate(self, request):
        window = DynamicWindow.reachable(request.state, request.limits, request.control_period_s)
        h = request.time_axis.shape[0]
        commands = np.array([[window.v_high, 0.0], [window.v_low, 0.0]])
        controls = np.repeat(commands[:, None, :], h, axis=1).copy()
        if self.fault == "window":
            commands = commands + [[0.5, 0.0], [0.0, 0.0]]
            controls[:, 0] = commands
        elif self.fault == "acceleration":
            controls[0, 5:, 0] = 0.0 if window.v_high > 0.5 else 1.0
        elif self.fault == "shape":
            controls = controls[:, :-1]
        elif self.fault == "nan_later":
            controls[0, 5:, 0] = np.nan  # the first row stays equal to the commands
        elif self.fault == "float32":
            commands, controls = commands.astype(np.float32), controls.astype(np.float32)
        elif self.fault == "narrow":
            window = DynamicWindow(window.v_high, window.v_high, 0.0, 0.0)  # "braking" would speed up
            commands = np.array([[window.v_high, 0.0]])
            controls = np.repeat(commands[:, None, :], h, axis=1).copy()
        trajectories = rollout_controls(
            request.state,
            controls if self.fault != "shape" else np.repeat(commands[:, None, :], h, axis=1),
            request.time_axis,
        )
        if self.fault == "float32":
            trajectories = trajectories.astype(np.float32)
        elif self.fault == "teleport":
            trajectories = np.zeros_like(trajectories)  # the robot is at (0.5, 0): step 0 jumps 0.5 m
        return TrajectoryBatch(commands, controls, trajectories, window)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("window", "outside its window"),
        ("acceleration", "more than the acceleration limits allow"),
        ("shape", r"controls has shape \(2, 19, 2\)"),
        ("float32", r"commands has shape \(2, 2\) and dtype float32; expected float64"),
        (
            "teleport",
            r"trajectory 0 moves 0.5 m and turns 0 rad in step 0 \(0.1 s\): more than the robot's limits allow",
        ),
    ],
)
def test_a_generator_that_breaks_the_bounds_is_named(fault, message):
    registry = navkit.ComponentRegistry()
    for info in navkit.load_plugins().registry:
        registry.add(info.kind, info.target, info.plugin, info.distribution)
    registry.add(
        "trajectory_generator",
        type("Faulty", (_Faulty,), {"__init__": lambda self: _Faulty.__init__(self, fault)}),
        "test-plugin",
        None,
    )
    table = _table({"name": "faulty"})
    planner = navkit.LocalPlanner(composition_from_table(table, registry), registry, navkit.RobotLimits(), 0.1)
    with pytest.raises(
        PluginError, match=rf"trajectory generator 'faulty' \(plugin 'test-plugin'\) at t=0.000 s: .*{message}"
    ):
        planner.plan(
            navkit.RobotState(0.5, 0.0, 0.0, 0.5, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.1, 0.0)
        )


def _faulty_planner(fault: str, checks: str):
    registry = navkit.ComponentRegistry()
    for info in navkit.load_plugins().registry:
        registry.add(info.kind, info.target, info.plugin, info.distribution)
    attrs = {"__init__": lambda self: _Faulty.__init__(self, fault), "per_tick_checks": checks}
    registry.add("trajectory_generator", type("Faulty", (_Faulty,), attrs), "test-plugin", None)
    # The mode that honours the declaration (the suite itself runs with NAVKIT_CHECKS=full).
    return navkit.LocalPlanner(
        composition_from_table(_table({"name": "faulty"}), registry),
        registry,
        navkit.RobotLimits(),
        0.1,
        checks="declared",
    )


def test_a_light_generator_is_still_checked_for_shapes_finiteness_and_its_window():
    # per_tick_checks = "light" leaves the step geometry and the acceleration bounds to the
    # conformance suite, but never what the rest of the tick relies on.
    state, goal, none = (
        navkit.RobotState(0.5, 0.0, 0.0, 0.5, 0.0),
        (5.0, 0.0),
        navkit.observations(np.zeros((0, 2)), 0.1, 0.0),
    )
    for fault, message in (
        ("window", "outside its window"),
        ("shape", r"controls has shape \(2, 19, 2\)"),
        ("float32", "dtype float32"),
        ("nan_later", "controls holds non-finite values"),
        ("narrow", None),
    ):
        planner = _faulty_planner(fault, "light")
        if message is None:
            planner.plan(state, goal, none)  # a narrowed window within the reachable one is allowed
            continue
        with pytest.raises(PluginError, match=message):
            planner.plan(state, goal, none)
    # What "light" does not check, "full" does, on the same batches.
    for fault in ("acceleration", "teleport"):
        _faulty_planner(fault, "light").plan(state, goal, none)
        with pytest.raises(PluginError):
            _faulty_planner(fault, "full").plan(state, goal, none)


def test_an_unknown_per_tick_checks_is_refused_naming_the_generator():
    with pytest.raises(
        PluginError,
        match=(
            r"trajectory generator 'faulty' \(plugin 'test-plugin'\) declares per_tick_checks = 'none'; "
            r"expected 'full' or 'light'"
        ),
    ):
        _faulty_planner("window", "none")


def test_the_built_in_generators_declare_light_checks_and_pass_the_suite_that_allows_it():
    from navkit.testing.conformance import (
        check_trajectory_generator_moves_as_commanded,
        check_trajectory_generator_stays_within_limits,
    )

    for generator in (DWAGrid(), DWAResolution(), MPPISampler(samples=50)):
        assert vars(type(generator)).get("per_tick_checks") == "light"  # declared on its own class
        check_trajectory_generator_stays_within_limits(generator)
        check_trajectory_generator_moves_as_commanded(generator)


def test_braking_uses_the_reachable_window_whatever_window_a_generator_gives():
    # A generator that offers only the window's top speed, as a one-point window: with an
    # obstacle dead ahead nothing is admissible and the planner brakes. It must slow down
    # (0.5 - 1.5 x 0.1 = 0.35 m/s), not keep to the generator's window (0.65 m/s).
    registry = navkit.ComponentRegistry()
    for info in navkit.load_plugins().registry:
        registry.add(info.kind, info.target, info.plugin, info.distribution)
    registry.add(
        "trajectory_generator",
        type("Narrow", (_Faulty,), {"__init__": lambda self: _Faulty.__init__(self, "narrow")}),
        "test-plugin",
        None,
    )
    table = _table({"name": "faulty"}, constraints=[{"name": "collision"}])
    table["selector"] = {"name": "dwa", "fallback": "brake"}
    planner = navkit.LocalPlanner(composition_from_table(table, registry), registry, navkit.RobotLimits(), 0.1)
    decision = planner.plan(
        navkit.RobotState(0.0, 0.0, 0.0, 0.5, 0.0), (5.0, 0.0), navkit.observations([[0.6, 0.0]], 0.3, 0.0)
    )
    assert decision.braking and decision.command == pytest.approx((0.35, 0.0))
    assert (decision.window.v_low, decision.window.v_high) == pytest.approx((0.35, 0.65))


# --- the [trajectories] table ---------------------------------------------------------------


def _table(trajectories: dict | None = None, **extra) -> dict:
    table = {
        "predictor": {"name": "static"},
        "selector": {"name": "dwa"},
        "cost_terms": [{"name": "heading", "weight": 1.0}, {"name": "velocity", "weight": 1.0}],
        **extra,
    }
    if trajectories is not None:
        table["trajectories"] = trajectories
    return table


def test_a_composition_without_trajectories_uses_dwa_grid_on_a_two_second_axis():
    composition = composition_from_table(_table(), navkit.load_plugins().registry)
    assert composition.trajectories.name == "dwa_grid" and composition.trajectories.params == {}
    assert (composition.rollout.horizon_s, composition.rollout.step_s) == (2.0, 0.1)


def test_the_time_axis_and_the_generators_parameters_share_the_table():
    table = _table({"name": "mppi_sampler", "horizon_s": 2.8, "step_s": 0.1, "samples": 64, "sigma_v": 0.1})
    composition = composition_from_table(table, navkit.load_plugins().registry)
    assert composition.trajectories.params == {"samples": 64, "sigma_v": 0.1}
    planner = navkit.LocalPlanner(composition, navkit.load_plugins().registry, navkit.RobotLimits(), 0.1)
    assert planner.time_axis.shape == (28,)
    decision = planner.plan(
        navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.1, 0.0)
    )
    assert decision.explanation.controls.shape == (64, 28, 2)


def test_an_old_window_and_rollout_table_is_refused_with_what_to_write():
    table = _table(window={"linear_samples": 7, "angular_samples": 9}, rollout={"horizon_s": 3.0})
    with pytest.raises(ConfigError) as error:
        composition_from_table(table, navkit.load_plugins().registry, source="old.toml")
    message = str(error.value)
    assert message.startswith("old.toml: window: [window] and [rollout] are no longer read")
    assert '[trajectories] name = "dwa_grid"; horizon_s = 3.0; linear_samples = 7; angular_samples = 9' in message


def test_an_unknown_generator_lists_the_valid_names():
    with pytest.raises(
        ConfigError,
        match=r"trajectories.name: unknown trajectory generator 'dwa_gird'.*dwa_grid, dwa_resolution, mppi_sampler",
    ):
        composition_from_table(_table({"name": "dwa_gird"}), navkit.load_plugins().registry, source="x.toml")


def test_a_generator_parameter_error_names_the_key():
    with pytest.raises(ConfigError, match=r"x.toml: trajectories.integration: .*move_then_turn"):
        composition_from_table(
            _table({"name": "dwa_grid", "integration": "sideways"}), navkit.load_plugins().registry, source="x.toml"
        )


# --- a composition that could not be written before ----------------------------------------

REFERENCE_DWA = Path(__file__).resolve().parent.parent / "docs" / "planners" / "reference_dwa.toml"


def test_the_reference_dwa_sampling_is_numpy_arange_and_never_drives_exactly_straight():
    # At rest, goal straight ahead, nothing around: the window is [0, 0.15] m/s x
    # [-0.3, 0.3] rad/s (1.5 m/s^2 and 3 rad/s^2 over 0.1 s), in floating point
    # [0, 0.15000000000000002] x [-0.30000000000000004, 0.30000000000000004]. arange every
    # 0.01 m/s takes ceil(15.000000000000002) = 16 speeds, 0 to 0.15: the top speed is a
    # candidate, as in the common Python DWA, because the upper edge lies a hair above it.
    # Every 0.1 deg/s from the lower edge, ceil(0.6000000000000001 / r) = 344 turn rates,
    # and none is 0: the nearest is n = ceil(0.3 / r) = 172 steps up.
    r = math.radians(0.1)
    n = math.ceil(0.3 / r)
    planner = navkit.build_local_planner(REFERENCE_DWA)
    decision = planner.plan(
        navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.1, 0.0)
    )
    assert decision.explanation.candidates.shape[0] == 16 * 344
    # Fastest speed and least turning are both on the best candidate: heading and velocity agree.
    assert decision.command == pytest.approx((0.15, -0.3 + n * r), abs=1e-12)
    assert decision.command[1] != 0.0
    # The grid generator of the shipped presets adds omega = 0 and drives straight.
    grid = navkit.build_local_planner("conventional").plan(
        navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.1, 0.0)
    )
    assert grid.command == pytest.approx((0.15, 0.0))


@settings(max_examples=300, deadline=None)
@given(
    low=st.floats(-3.0, 3.0),
    width=st.floats(0.0, 4.0),
    step=st.floats(1e-3, 1.0),
)
def test_without_the_endpoint_an_axis_is_numpy_arange_bit_for_bit(low, width, step):
    high = low + width
    expected = np.arange(low, high, step)
    got = resolution_axis(low, high, step, endpoint=False)
    if expected.size:
        assert got.tobytes() == expected.tobytes()
    else:  # a window narrower than rounding, or of one point: that point, so a tick has a candidate
        assert got.tolist() == [low]


@settings(max_examples=60, deadline=None)
@given(
    v=st.floats(-0.5, 1.5),
    omega=st.floats(-2.0, 2.0),
    linear_resolution=st.floats(0.005, 0.2),
    angular_resolution=st.floats(0.005, 0.5),
)
def test_without_the_endpoint_the_candidates_are_the_product_of_the_windows_aranges(
    v, omega, linear_resolution, angular_resolution
):
    state = navkit.RobotState(0.0, 0.0, 0.0, v, omega)
    generator = DWAResolution(
        linear_resolution=linear_resolution, angular_resolution=angular_resolution, endpoint=False
    )
    batch = generator.generate(request(state))
    w = batch.window
    speeds = np.arange(w.v_low, w.v_high, linear_resolution)
    turns = np.arange(w.omega_low, w.omega_high, angular_resolution)
    speeds = speeds if speeds.size else np.array([w.v_low])
    turns = turns if turns.size else np.array([w.omega_low])
    expected = np.stack(np.meshgrid(speeds, turns, indexing="ij"), axis=-1).reshape(-1, 2)  # rows by v, then omega
    assert batch.commands.tobytes() == expected.tobytes()


def test_a_previous_solution_half_a_step_old_is_interpolated_between_step_middles():
    # Rows 0, 1, 2, ... m/s held over 0.1 s steps, made 0.05 s ago: the new step h is centred
    # 0.05 s after the old step h's centre, halfway to step h + 1's: h + 0.5 m/s, the last held.
    previous = np.column_stack([np.arange(20.0), np.zeros(20)])
    shifted = request(previous=previous, previous_time=0.95, now=1.0).shifted_previous()
    np.testing.assert_allclose(shifted[:, 0], [*(np.arange(19.0) + 0.5), 19.0], rtol=0, atol=1e-9)
    # A whole step old: the rows move up by exactly one, the last repeated.
    one_step = request(previous=previous, previous_time=0.9, now=1.0).shifted_previous()
    assert one_step[:, 0].tolist() == [*range(1, 20), 19]


def test_a_grid_that_could_exceed_the_candidate_bound_is_refused_when_loaded():
    # 100 x 198 = 19 800 samples, but with the current v and omega and omega = 0 added up to
    # 101 x 200 = 20 200 candidates: more than 20 000, refused before any tick.
    with pytest.raises(ConfigError, match=r"x.toml: trajectories: .*\(100 \+ 1\) x \(198 \+ 2\) = 20200"):
        composition_from_table(
            _table({"name": "dwa_grid", "linear_samples": 100, "angular_samples": 198}),
            navkit.load_plugins().registry,
            source="x.toml",
        )


def test_a_trajectories_table_without_a_name_is_dwa_grid():
    composition = composition_from_table(_table({"horizon_s": 3.0}), navkit.load_plugins().registry)
    assert composition.trajectories.name == "dwa_grid" and composition.rollout.horizon_s == 3.0


def test_old_tables_beside_a_trajectories_table_are_refused_without_guessing_a_merge():
    table = _table({"name": "mppi_sampler", "horizon_s": 2.0}, window={"linear_samples": 7}, rollout={"horizon_s": 3.0})
    with pytest.raises(
        ConfigError, match=r"this file has a \[trajectories\] table too: .* remove \[window\] and \[rollout\]"
    ):
        composition_from_table(table, navkit.load_plugins().registry, source="both.toml")
