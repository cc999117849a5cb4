"""Built-in scenarios: the TOML files of the top-level ``scenarios/`` folder, reachable by
name (``navkit compare case_ii ...``) after any install."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from navkit.plugin import hookimpl


@hookimpl
def register_scenarios() -> list[Path]:
    folder = Path(str(importlib.resources.files("navkit_scenarios")))
    return sorted(folder.glob("*.toml"))
