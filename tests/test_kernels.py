"""The two implementations of the nearest-obstacle pass (navkit.kernels): numpy blocks and
the compiled numba loop of the optional extra navkit[fast] give the same float64 bits, and
choosing between them is explicit: an unknown name or a missing extra is an error that
says what to do, never a silent fall-back."""

from __future__ import annotations

import numpy as np
import pytest
from reference_tick import SETTINGS, random_context, wide_controls

import navkit.kernels as kernels
from conftest import require_extra

# Each test leaves the kernel selected as it found it (conftest.py).
pytestmark = pytest.mark.usefixtures("restore_kernel")


def contexts(seed: int, n: int):
    """Makers of six random ticks (each call builds the tick afresh, with empty caches):
    the presets' grid or wide control sequences, with and without covariance."""
    for i in range(6):

        def make(i=i):
            rng = np.random.default_rng([seed, i])
            controls = wide_controls(rng) if i % 3 == 2 else None
            return random_context(rng, n, covariance=i % 2 == 1, spread_m=6.0, controls=controls)

        yield make


@pytest.mark.parametrize("n", [1, 12, 150])
def test_the_compiled_kernel_gives_the_numpy_bits(n):
    require_extra("numba", "fast")
    for make in contexts(50 + n, n):
        for setting in SETTINGS:
            results = {}
            for name in kernels.KERNELS:
                kernels.use_kernel(name)
                context = make()  # a fresh context: nothing cached from the other kernel
                results[name] = context.nearest_obstacle(**setting, rows=True)
            assert np.array_equal(results["numpy"][0], results["numba"][0]), setting
            assert np.array_equal(results["numpy"][1], results["numba"][1]), setting


def test_the_kernels_agree_on_the_sampled_minimum_they_keep_on_the_way():
    require_extra("numba", "fast")
    context = random_context(np.random.default_rng(3), 40, covariance=False)
    path = context.prediction.positions
    args = (
        context.trajectories,
        context.state.position,
        context.obstacles.positions,
        path,
        context.contact_distance,
        [],
    )
    kwargs = dict(surface=True, between_steps=True, half_step=0.1, rows=True, sampled=True)
    kernels.use_kernel("numpy")
    expected = kernels.nearest_pass(*args, **kwargs)
    kernels.use_kernel("numba")
    got = kernels.nearest_pass(*args, **kwargs)
    for a, b in zip(expected, got, strict=True):
        assert np.array_equal(a, b)
    assert np.array_equal(got[2], context.distance_to_predicted.min(axis=2))


def test_the_compiled_kernel_is_the_default_where_numba_is_installed(monkeypatch):
    require_extra("numba", "fast")
    monkeypatch.delenv("NAVKIT_KERNEL", raising=False)
    assert kernels.use_kernel(None) == "numba"
    monkeypatch.setenv("NAVKIT_KERNEL", "numpy")
    assert kernels.use_kernel(None) == "numpy"
    monkeypatch.delenv("NAVKIT_KERNEL")
    monkeypatch.setattr(kernels, "numba_available", lambda: False)
    assert kernels.use_kernel(None) == "numpy"


def test_an_unknown_kernel_is_refused_with_the_valid_names(monkeypatch):
    with pytest.raises(ValueError, match="kernel 'fortran' is unknown; valid kernels: numpy, numba"):
        kernels.use_kernel("fortran")
    monkeypatch.setenv("NAVKIT_KERNEL", "cuda")
    with pytest.raises(ValueError, match="NAVKIT_KERNEL='cuda' is unknown; valid kernels: numpy, numba"):
        kernels.use_kernel(None)


def test_asking_for_numba_without_it_names_the_extra(monkeypatch):
    monkeypatch.setattr(kernels, "numba_available", lambda: False)
    with pytest.raises(
        ImportError,
        match=r'needs numba, the optional extra navkit\[fast\]: pip install "\.\[fast\]" \(from the checkout\)',
    ):
        kernels.use_kernel("numba")
    monkeypatch.setenv("NAVKIT_KERNEL", "numba")
    with pytest.raises(ImportError, match=r"NAVKIT_KERNEL='numba' needs numba"):
        kernels.use_kernel(None)


def test_the_kernels_agree_with_more_widening_terms_and_on_ties():
    # Three widening terms (the compiled kernel's general case) and every obstacle twice,
    # so that every least distance is a tie: the same bits and the same first rows.
    require_extra("numba", "fast")
    rng = np.random.default_rng(11)
    context = random_context(rng, 8, covariance=False, spread_m=1.5)
    h = context.time_axis.shape[0]
    now = np.repeat(context.obstacles.positions, 2, axis=0)
    path = np.repeat(context.prediction.positions, 2, axis=0)
    contact = np.full(16, 0.5)
    terms = [np.repeat(rng.uniform(0, 0.2, (h, 8)), 2, axis=1) for _ in range(3)]
    for terms_used in (terms, terms[:2], []):
        for between_steps in (True, False):
            args = (context.trajectories, context.state.position, now, path, contact, terms_used)
            kwargs = dict(surface=True, between_steps=between_steps, half_step=0.3, rows=True, sampled=between_steps)
            results = {}
            for name in kernels.KERNELS:
                kernels.use_kernel(name)
                results[name] = kernels.nearest_pass(*args, **kwargs)
            for a, b in zip(results["numpy"], results["numba"], strict=True):
                np.testing.assert_array_equal(a, b)
            assert np.all(results["numba"][1] % 2 == 0)  # the first of each tied pair


@pytest.mark.parametrize("seed", range(4))
def test_the_kernels_agree_on_the_closest_approach_to_a_point(seed):
    # numba takes hypot only where it may be the least: the same least as numpy's over all,
    # on rollouts that pass through the point, run away from it or circle it.
    require_extra("numba", "fast")
    rng = np.random.default_rng(seed)
    context = random_context(rng, 1, covariance=False, controls=wide_controls(rng) if seed % 2 else None)
    trajectories = context.trajectories
    for point in (rng.uniform(-6, 6, 2), trajectories[3, 7, :2], np.array([1e6, -1e6])):
        kernels.use_kernel("numpy")
        expected = kernels.closest_approach(trajectories, point)
        np.testing.assert_array_equal(
            expected, np.hypot(trajectories[:, :, 0] - point[0], trajectories[:, :, 1] - point[1]).min(axis=1)
        )
        kernels.use_kernel("numba")
        np.testing.assert_array_equal(
            kernels.closest_approach(trajectories, point).view(np.uint64), expected.view(np.uint64)
        )
