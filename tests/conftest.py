"""Shared fixtures. Plots use a non-interactive backend; plugins load fresh per test;
property tests are derandomized (see below)."""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from pathlib import Path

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


#: A small, quick world for tests that run whole commands (tests/short_room.toml): a 6 m room,
#: the robot from (1, 1) to (5, 5), two obstacles walking at 0.4 m/s and turning every second,
#: 5 s at 0.1 s.
SHORT_ROOM_FILE = Path(__file__).parent / "short_room.toml"
SHORT_ROOM = SHORT_ROOM_FILE.read_text()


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


def build_once(tmp_path_factory: pytest.TempPathFactory, name: str, build: Callable[[Path], None]) -> Path:
    """A folder ``build`` fills once per test session, however many pytest-xdist workers ask
    for it: the first to take the lock builds, the others wait and read the same folder (the
    pattern of pytest-xdist's "making session-scoped fixtures execute only once"). For
    reference runs that several tests compare against; a test must not change the folder."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER") is not None:
        root = root.parent  # the session's folder, above every worker's own
    folder, built = root / f"shared-{name}", root / f"shared-{name}.built"
    with open(root / f"shared-{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not built.exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            build(folder)
            built.touch()
    return folder
