"""docs/examples/navkit-example-plugin, built and installed into a scratch virtual
environment, passes its own tests and navkit check-plugin: the example cannot rot.

Offline and quick: the scratch environment has no pip of its own; a .pth file adds this
environment's site-packages (navkit's editable install included, through its own .pth
files), and pip builds the wheel with this environment's setuptools, without build
isolation or an index.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest

from navkit.assembly.loading import DISABLE_EXTERNAL_ENV

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "docs" / "examples" / "navkit-example-plugin"

pytestmark = pytest.mark.slow


def _can_build_wheels() -> bool:
    """setuptools builds wheels itself from 70.1; before, it needs the wheel package."""
    version = tuple(int(part) for part in re.findall(r"\d+", importlib.metadata.version("setuptools"))[:2])
    return version >= (70, 1) or importlib.util.find_spec("wheel") is not None


def _run(*command: object, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != DISABLE_EXTERNAL_ENV}
    return subprocess.run([str(c) for c in command], capture_output=True, text=True, cwd=cwd, env=env, timeout=300)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(scratch interpreter, the package's copy) with the package installed."""
    if importlib.util.find_spec("setuptools") is None or not _can_build_wheels():
        pytest.fail(
            "building the example package needs setuptools >= 70.1, or setuptools and wheel, "
            "in navkit's environment: pip install wheel"
        )
    root = tmp_path_factory.mktemp("example-package")
    package = root / PACKAGE.name  # the build writes build/ and *.egg-info beside the sources: never in docs/
    shutil.copytree(PACKAGE, package, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
    venv = root / "venv"
    made = _run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=root)
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    purelib = _run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=root).stdout.strip()
    parent = sysconfig.get_paths()["purelib"]
    (Path(purelib) / "navkit_parent.pth").write_text(f"import site; site.addsitedir({parent!r})\n")
    install = _run(python, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index", package, cwd=root)
    assert install.returncode == 0, install.stdout + install.stderr
    return python, package


def test_the_example_package_passes_its_own_tests(installed):
    python, package = installed
    started = time.perf_counter()
    result = _run(python, "-m", "pytest", package / "tests", "-p", "no:cacheprovider", "-q", cwd=package.parent)
    elapsed = time.perf_counter() - started
    assert result.returncode == 0, result.stdout + result.stderr
    # 7 behavioural tests and 13 from parametrize_with_checks (6 cost-term checks, 7
    # predictor checks), then the same 13 checks from the opt-in pytest plugin.
    assert re.search(r"^33 passed in ", result.stdout, re.MULTILINE), result.stdout
    print(f"example package: 33 tests passed in a scratch environment in {elapsed:.1f} s")


def test_the_pytest_plugin_names_its_tests_after_the_component_and_check(installed):
    python, package = installed
    result = _run(
        python, "-m", "pytest", package / "tests", "-p", "no:cacheprovider", "-q", "--collect-only", cwd=package.parent
    )
    ids = [line for line in result.stdout.splitlines() if line.startswith("navkit-example-plugin::")]
    assert len(ids) == 13
    assert (
        "navkit-example-plugin::test_navkit_conformance[cost_term-smooth_turning-check_cost_term_is_deterministic]"
        in ids
    )
    assert (
        "navkit-example-plugin::test_navkit_conformance[predictor-damped_velocity-check_predictor_reset_forgets_tracks]"
        in ids
    )


def test_check_plugin_passes_the_installed_example_and_lists_both_components(installed):
    python, package = installed
    result = _run(python, "-m", "navkit", "check-plugin", "navkit-example-plugin", cwd=package.parent)
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[:3] == [
        "distribution navkit-example-plugin 0.1.0: 2 plugins",
        "  example_cost_terms = navkit_example_plugin.cost_terms: cost_term smooth_turning",
        "  example_predictors = navkit_example_plugin.predictors: predictor damped_velocity",
    ]
    assert lines[-1] == "13 passed, 0 failed, 0 expected failures"
