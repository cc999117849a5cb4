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
