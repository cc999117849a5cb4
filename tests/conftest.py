"""Shared fixtures. Plots use a non-interactive backend; plugins load fresh per test;
property tests are derandomized (see below)."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from hypothesis import settings  # noqa: E402

import navkit  # noqa: E402

# Property tests draw the same examples on every run (a result depends on the change, not
# on the draw); NAVKIT_HYPOTHESIS_PROFILE=explore draws new ones each run, to search.
settings.register_profile("deterministic", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("NAVKIT_HYPOTHESIS_PROFILE", "deterministic"))


@pytest.fixture
def plugins() -> navkit.Plugins:
    """Every installed plugin, loaded into a fresh manager."""
    return navkit.load_plugins()


@pytest.fixture
def registry(plugins: navkit.Plugins) -> navkit.ComponentRegistry:
    return plugins.registry


def require_extra(module: str, extra: str):
    """Import ``module`` for a test of an optional extra; a missing one fails the test with a
    message naming the extra (CI installs every extra, so nothing goes untested)."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        pytest.fail(f'this test needs {module}, the optional extra navkit[{extra}]: pip install "navkit[{extra}]"')
