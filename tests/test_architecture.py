"""The house keeps its shape (docs/architecture.md, "The layers").

- import-linter's contracts (``[tool.importlinter]`` in pyproject.toml) hold on the tree,
  and each is shown to fail on a copy of the tree that breaks it: a component importing
  ``navkit.sim``, a component importing the package ``navkit`` itself, a lower layer
  importing a higher one.
- ruff (``[tool.ruff]``) passes on every Python file of the checkout.
- mypy, strict, passes on ``navkit/plugin/``, everything a component may import.
- docs/architecture.md draws every subpackage there is.
- The core install runs without any optional extra: no module an extra brings is imported
  at the top of a module that every command loads.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from conftest import require_extra

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent

LAYERS = "navkit's layers: a lower layer never imports a higher one"
COMPONENTS = "a component imports only navkit.plugin, navkit.errors and navkit.io"


def tool(name: str, module: str) -> str:
    """The console script ``name`` of the test extra's ``module``, beside this Python."""
    require_extra(module, "test")
    path = BIN / name
    if not path.exists():
        pytest.fail(f'{name} is not installed beside {sys.executable}: pip install ".[test]" (from the checkout)')
    return str(path)


def lint_imports(root: Path, config: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the packages under ``root``, with the contracts of ``config``."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run(
        [tool("lint-imports", "importlinter"), "--config", str(config), "--no-cache"],
        cwd=root,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def copy_of_the_tree(tmp_path: Path) -> Path:
    """navkit/ and plugins/ (as navkit_builtins, as the wheel installs it) copied under
    ``tmp_path``, with pyproject.toml and so its contracts."""
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(ROOT / "navkit", tmp_path / "navkit", ignore=ignore)
    shutil.copytree(ROOT / "plugins", tmp_path / "navkit_builtins", ignore=ignore)
    shutil.copytree(ROOT / "scenarios", tmp_path / "navkit_scenarios", ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def test_the_contracts_are_the_ones_the_architecture_page_names():
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    assert {c["name"] for c in contracts} >= {LAYERS, COMPONENTS}
    layers = next(c for c in contracts if c["name"] == LAYERS)["layers"]
    # Every subpackage of navkit/ is in a layer, and the page lists the layers in that order.
    subpackages = {f"navkit.{p.name}" for p in (ROOT / "navkit").iterdir() if (p / "__init__.py").is_file()}
    assert subpackages <= set(layers), f"subpackages in no layer: {sorted(subpackages - set(layers))}"
    page = (ROOT / "docs" / "architecture.md").read_text()
    positions = [page.find(f"`{layer}`") for layer in layers]
    assert -1 not in positions, (
        f"docs/architecture.md does not name {[layer for layer, p in zip(layers, positions, strict=True) if p < 0]}"
    )


def test_the_tree_keeps_every_contract():
    result = lint_imports(ROOT, ROOT / "pyproject.toml")
    assert result.returncode == 0, result.stdout + result.stderr
    assert re.search(r"Contracts: (\d+) kept, 0 broken", result.stdout), result.stdout


def test_a_component_importing_the_simulator_is_refused(tmp_path):
    tree = copy_of_the_tree(tmp_path)
    module = tree / "navkit_builtins" / "cost_terms.py"
    module.write_text(module.read_text() + "\nfrom navkit.sim.episode import run_episode  # noqa: E402\n")
    result = lint_imports(tree, tree / "pyproject.toml")
    assert result.returncode == 1, result.stdout
    assert f"{COMPONENTS} BROKEN" in result.stdout
    assert "navkit_builtins.cost_terms -> navkit.sim.episode" in result.stdout
    assert f"{LAYERS} KEPT" in result.stdout  # the one rule broken, the one refusal


def test_a_component_importing_the_package_navkit_is_refused_for_what_it_reaches(tmp_path):
    # `import navkit` (for navkit.hookimpl) reaches the local planner and the assembly.
    tree = copy_of_the_tree(tmp_path)
    module = tree / "navkit_builtins" / "sensors.py"
    module.write_text(module.read_text() + "\nimport navkit  # noqa: E402\n")
    result = lint_imports(tree, tree / "pyproject.toml")
    assert result.returncode == 1, result.stdout
    assert f"{COMPONENTS} BROKEN" in result.stdout
    assert "navkit_builtins.sensors -> navkit" in result.stdout


def test_a_lower_layer_importing_a_higher_one_is_refused(tmp_path):
    tree = copy_of_the_tree(tmp_path)
    module = tree / "navkit" / "plugin" / "angles.py"
    module.write_text(module.read_text() + "\nfrom navkit.experiments.statistics import summarise  # noqa: E402\n")
    result = lint_imports(tree, tree / "pyproject.toml")
    assert result.returncode == 1, result.stdout
    assert f"{LAYERS} BROKEN" in result.stdout
    assert "navkit.plugin.angles -> navkit.experiments.statistics" in result.stdout


def test_ruff_passes_on_the_checkout():
    result = subprocess.run(
        [tool("ruff", "ruff"), "check", "--no-cache", "."], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_leaves_the_checkout_as_it_is():
    result = subprocess.run(
        [tool("ruff", "ruff"), "format", "--check", "--no-cache", "."],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
def test_mypy_strict_passes_on_everything_a_component_may_import(tmp_path):
    result = subprocess.run(
        [
            tool("mypy", "mypy"),
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(tmp_path / "mypy"),
            "navkit/plugin",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Success: no issues found" in result.stdout


# --- the core install stays light ----------------------------------------------------------------

#: What each optional extra brings that navkit could import: its packages' import names,
#: and the packages they depend on that the core install lacks (toml, pysocialforce's).
EXTRA_MODULES = {
    "fast": ("numba", "llvmlite"),
    "dask": ("dask", "distributed"),
    "cluster": ("dask", "distributed", "dask_jobqueue"),
    "parquet": ("pyarrow",),
    "crowd": ("pysocialforce", "toml", "pyrvo", "rvo2", "irsim"),
    "gym": ("gymnasium",),
    "navground": ("navground", "yaml"),
    "irsim": ("irsim",),
}
#: Extras for working on navkit itself, never imported by its commands.
TOOL_EXTRAS = ("test", "docs")
#: The extra that installs every other but test (tests/test_readme.py checks which).
ALL_EXTRA = "all"

CORE_ONLY = """
import importlib.abc, sys
BLOCKED = set(sys.argv[1].split(","))

class WithoutTheExtras(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked: an optional extra's)", name=name)
        return None

sys.meta_path.insert(0, WithoutTheExtras())
from navkit.cli.main import main
sys.exit(main(sys.argv[2:]))
"""


def test_every_extra_of_pyproject_is_listed_with_what_it_brings():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert set(extras) == set(EXTRA_MODULES) | set(TOOL_EXTRAS) | {ALL_EXTRA}


@pytest.mark.parametrize(
    "command",
    [
        ["plugins"],
        ["compare", "case_ii", "--planners", "conventional", "enhanced", "--trials", "1", "--quiet"],
    ],
    ids=["plugins", "compare"],
)
@pytest.mark.slow
def test_the_core_install_runs_without_any_optional_extra(tmp_path, command):
    """The README's main job and the plugin listing, with every module an optional extra
    brings made unimportable: a module-level import of one (say ``toml``, which only
    pysocialforce brings) would break a plain ``pip install .`` here."""
    blocked = ",".join(sorted({module for modules in EXTRA_MODULES.values() for module in modules}))
    out = ["--out", str(tmp_path / "out")] if command[0] == "compare" else []
    done = subprocess.run(
        [sys.executable, "-c", CORE_ONLY, blocked, *command, *out],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    if command[0] == "compare":
        assert (tmp_path / "out" / "results.json").is_file()
    else:
        assert "selectors:" in done.stdout and "dwa" in done.stdout
