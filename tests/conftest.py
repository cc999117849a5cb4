"""Shared fixtures. Plots use a non-interactive backend; plugins load fresh per test;
property tests are derandomized (see below)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# The suite checks every rule of every component on every tick, built-ins included (the
# default for users, "declared", checks a built-in's output only for types, shapes and
# finiteness); tests of the "declared" mode say so (tests/test_checks.py).
os.environ.setdefault("NAVKIT_CHECKS", "full")

from hypothesis import settings  # noqa: E402

import navkit  # noqa: E402

# Property tests draw the same examples on every run (a result depends on the change, not
# on the draw); NAVKIT_HYPOTHESIS_PROFILE=explore draws new ones each run, to search.
settings.register_profile("deterministic", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("NAVKIT_HYPOTHESIS_PROFILE", "deterministic"))


#: A small, quick world for tests that run whole commands: a 6 m room, the robot from (1, 1)
#: to (5, 5), two obstacles walking at 0.4 m/s and turning every second, 5 s at 0.1 s.
SHORT_ROOM = """
name = "short_room"
seed = 0
control_period_s = 0.1
time_limit_s = 5.0
[arena]
x = [0.0, 6.0]
y = [0.0, 6.0]
[robot]
start = [1.0, 1.0]
goal = [5.0, 5.0]
v_max = 1.0
[[obstacles]]
count = 2
radius_m = 0.15
spawn = { x = [2.0, 4.0], y = [2.0, 4.0] }
min_start_gap_m = 0.5
motion = { name = "random_heading", speed_m_s = 0.4, heading_period_s = 1.0 }
"""


@pytest.fixture
def plugins() -> navkit.Plugins:
    """Every installed plugin, loaded into a fresh manager."""
    return navkit.load_plugins()


@pytest.fixture
def registry(plugins: navkit.Plugins) -> navkit.ComponentRegistry:
    return plugins.registry


@pytest.fixture
def restore_kernel():
    """Put back the kernel selected before the test (navkit.kernels.use_kernel), for tests
    that select one."""
    from navkit import kernels

    before = kernels.selected_kernel()
    yield
    kernels.use_kernel(before)


def require_extra(module: str, extra: str):
    """Import ``module`` for a test of an optional extra; a missing one fails the test with a
    message naming the extra (CI installs every extra, so nothing goes untested)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        pytest.fail(
            f"this test needs {module}, the optional extra navkit[{extra}]: "
            f'pip install ".[{extra}]" (from the checkout)'
        )
