"""Shared fixtures. Plots use a non-interactive backend; plugins load fresh per test."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

import navkit  # noqa: E402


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
