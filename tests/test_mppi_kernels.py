"""The compiled MPPI kernels (navkit.kernels.mppi, the optional extra navkit[fast]) give
the numpy path's float64 bits: mppi_sampler's control sequences and rollouts, the mppi
selector's control effort, and so whole planning ticks of the MPPI presets; and they are
loaded only where they are used."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import navkit
import navkit.kernels as kernels
from conftest import require_extra
from navkit.plugin import TrajectoryRequest
from navkit.plugin.rollout import rollout_time_axis
from navkit.testing import make_context
from navkit_builtins.selectors import control_effort
from navkit_builtins.trajectory_generators import MPPISampler

# Each test leaves the kernel selected as it found it (conftest.py).
pytestmark = pytest.mark.usefixtures("restore_kernel")


def bits(a: np.ndarray) -> np.ndarray:
    """The float64 bit patterns of ``a``: equal arrays of these are equal to the bit (a
    NaN equal to itself, -0.0 unequal to 0.0)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def generated(kernel: str, request: TrajectoryRequest, ticks: int = 1, **params):
    """A fresh sampler's batches for ``ticks`` ticks of ``request`` under ``kernel``."""
    kernels.use_kernel(kernel)
    sampler = MPPISampler(**params)
    sampler.reset(seed=7)
    return [sampler.generate(request) for _ in range(ticks)]


states = st.builds(
    navkit.RobotState,
    st.floats(-5.0, 5.0),
    st.floats(-5.0, 5.0),
    st.floats(-10.0, 10.0),
    st.floats(-0.5, 2.0),  # up to 0.5 m/s outside the default limits [0, 1.5]
    st.floats(-1.5, 1.5),  # and 0.5 rad/s outside |omega| <= 1
)


@settings(max_examples=60, deadline=None)
@given(
    state=states,
    horizon=st.sampled_from([(0.1, 0.1), (2.0, 0.1), (2.8, 0.05), (1.2, 0.3)]),
    samples=st.sampled_from([1, 2, 37, 300]),
    sigma=st.tuples(st.floats(0.01, 2.0), st.sampled_from([0.0, 0.3, 3.0])),
    keep_previous=st.booleans(),
    integration=st.sampled_from(["move_then_turn", "turn_then_move"]),
    previous=st.sampled_from([None, "shifted", "interpolated"]),
)
def test_the_compiled_sampler_gives_the_numpy_bits(
    state, horizon, samples, sigma, keep_previous, integration, previous
):
    require_extra("numba", "fast")
    axis = rollout_time_axis(*horizon)
    h = axis.shape[0]
    previous_controls = previous_time = None
    if previous is not None:
        # A previous solution beyond the limits in places (the sampler must clip it), made
        # one control period ago, or a third of one (interpolated rather than shifted).
        previous_controls = np.column_stack([np.linspace(-0.4, 1.9, h), np.linspace(1.4, -1.3, h)])
        previous_time = 1.0 - (0.1 if previous == "shifted" else 0.1 / 3)
    request = TrajectoryRequest(1.0, state, navkit.RobotLimits(), 0.1, axis, previous_controls, previous_time)
    params = dict(
        samples=samples, sigma_v=sigma[0], sigma_omega=sigma[1], keep_previous=keep_previous, integration=integration
    )
    expected = generated("numpy", request, ticks=2, **params)
    got = generated("numba", request, ticks=2, **params)
    for want, have in zip(expected, got, strict=True):  # the second tick: the stream continued alike
        for field in ("commands", "controls", "trajectories"):
            assert np.array_equal(bits(getattr(want, field)), bits(getattr(have, field))), field
        assert want.window == have.window


def test_the_compiled_sampler_keeps_numpys_sign_of_zero_at_a_limit():
    # At rest exactly at the lower speed limit, written 0.0 or -0.0, with no noise on omega:
    # sample 0 (the previous solution, no noise) commands v = 0.0 at every step, equal to
    # the bound. np.clip keeps a value equal to a scalar bound, so its zero keeps its sign,
    # and the kernel must do the same.
    require_extra("numba", "fast")
    axis = rollout_time_axis(1.0, 0.1)
    for v, omega, v_min in ((0.0, 0.0, -0.0), (0.0, -0.0, -0.0), (-0.0, 0.0, 0.0), (-0.0, -0.0, 0.0)):
        limits = navkit.RobotLimits(v_min=v_min)
        request = TrajectoryRequest(0.0, navkit.RobotState(0.0, 0.0, -0.0, v, omega), limits, 0.1, axis)
        params = dict(samples=5, sigma_v=0.2, sigma_omega=0.0)
        want, have = generated("numpy", request, **params)[0], generated("numba", request, **params)[0]
        assert np.array_equal(bits(want.controls), bits(have.controls))
        assert np.array_equal(bits(want.trajectories), bits(have.trajectories))


@settings(max_examples=60, deadline=None)
@given(
    k=st.sampled_from([1, 3, 250]),
    h=st.sampled_from([1, 2, 7, 8, 9, 20, 56, 129, 300]),
    seed=st.integers(0, 999),
    step_s=st.sampled_from([0.05, 0.1, 0.3]),
)
def test_the_compiled_control_effort_gives_the_numpy_bits(k, h, seed, step_s):
    # Every H around numpy's unrolled and pairwise summation blocks (8, 128) and beyond.
    require_extra("numba", "fast")
    rng = np.random.default_rng(seed)
    h = rollout_time_axis(h * step_s, step_s).shape[0]
    controls = np.stack([rng.uniform(-0.5, 2.0, (k, h)), rng.uniform(-1.5, 1.5, (k, h))], axis=-1)
    axis = dict(horizon_s=h * step_s, step_s=step_s)
    state = navkit.RobotState(0.0, 0.0, 0.0, float(rng.uniform(0, 1.5)), float(rng.uniform(-1, 1)))
    context = make_context(state=state, controls=controls, **axis)
    results = {}
    for name in kernels.KERNELS:
        kernels.use_kernel(name)
        results[name] = control_effort(context)
    assert np.array_equal(bits(results["numpy"]), bits(results["numba"]))
    # And it is the effort it says: a sequence that holds the current velocity has none.
    held = np.broadcast_to([state.v, state.omega], (1, h, 2))
    assert control_effort(make_context(state=state, controls=held, **axis)) == [0.0]


@pytest.mark.parametrize("preset", ["enhanced_mppi", "enhanced_mppi_nav2", "conventional_mppi"])
def test_the_mppi_presets_plan_the_same_bits_with_either_kernel(preset):
    # Twelve ticks among moving obstacles, each kernel's planner from the same seed: every
    # command, every sample's total cost and every solution are equal to the bit.
    require_extra("numba", "fast")
    rng = np.random.default_rng(11)
    start = rng.uniform(-3.0, 3.0, (6, 2)) + [3.0, 0.0]
    velocity = rng.uniform(-0.8, 0.8, (6, 2))
    runs = {}
    for name in kernels.KERNELS:
        kernels.use_kernel(name)
        planner = navkit.build_local_planner(preset)
        planner.reset(seed=4)
        state = navkit.RobotState(0.0, 0.0, 0.1, 0.3, 0.0)
        run = []
        for tick in range(12):
            now = 0.1 * tick
            decision = planner.plan(state, (8.0, 1.0), navkit.observations(start + now * velocity, 0.3, time_s=now))
            run.append((decision.command, bits(decision.explanation.total_cost), bits(decision.explanation.solution)))
            v, omega = decision.command
            state = navkit.RobotState(
                state.x + 0.1 * v * math.cos(state.theta),
                state.y + 0.1 * v * math.sin(state.theta),
                state.theta + 0.1 * omega,
                v,
                omega,
            )
        runs[name] = run
    for want, have in zip(runs["numpy"], runs["numba"], strict=True):
        assert want[0] == have[0]
        assert np.array_equal(want[1], have[1]) and np.array_equal(want[2], have[2])


def test_the_compiled_kernels_are_loaded_only_where_used():
    # A DWA tick never loads the MPPI kernels, even with numba selected; an MPPI tick under
    # the numpy kernel never loads them either; one under numba does.
    script = """
import sys, numpy as np, navkit, navkit.kernels as kernels
def tick(preset):
    planner = navkit.build_local_planner(preset)
    seen = navkit.observations(np.array([[2.0, 0.5]]), 0.3, time_s=0.0)
    planner.plan(navkit.RobotState(0, 0, 0, 0.3, 0), (5.0, 0.0), seen)
kernels.use_kernel("numba"); tick("enhanced"); print("mppi" if "navkit.kernels.mppi" in sys.modules else "-")
kernels.use_kernel("numpy"); tick("enhanced_mppi"); print("mppi" if "navkit.kernels.mppi" in sys.modules else "-")
kernels.use_kernel("numba"); tick("enhanced_mppi"); print("mppi" if "navkit.kernels.mppi" in sys.modules else "-")
"""
    require_extra("numba", "fast")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["-", "-", "mppi"]
