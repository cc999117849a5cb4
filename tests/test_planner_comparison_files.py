"""The compositions behind docs/planners.md's tick times differ from their presets only
where their names say (horizon 2.8 s, the candidate count), so the benchmark times the
shipped planners and cannot drift from them."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PLANNERS = ROOT / "docs" / "planners"
PRESETS = ROOT / "navkit" / "assembly" / "presets"

BENCHMARKS = {
    # file stem: (preset, changes to its [trajectories] table)
    "enhanced_2p8s": ("enhanced", {"horizon_s": 2.8}),
    "enhanced_grid1000_2p8s": ("enhanced", {"horizon_s": 2.8, "linear_samples": 40, "angular_samples": 25}),
    "enhanced_grid2000_2p8s": ("enhanced", {"horizon_s": 2.8, "linear_samples": 50, "angular_samples": 40}),
    "conventional_mppi_k1000_2p8s": ("conventional_mppi", {"horizon_s": 2.8, "samples": 1000}),
    "conventional_mppi_k2000_2p8s": ("conventional_mppi", {"horizon_s": 2.8, "samples": 2000}),
    "enhanced_mppi_k1000_2p8s": ("enhanced_mppi", {"horizon_s": 2.8, "samples": 1000}),
    "enhanced_mppi_k2000_2p8s": ("enhanced_mppi", {"horizon_s": 2.8, "samples": 2000}),
}


def test_every_benchmark_composition_is_listed():
    assert {p.stem for p in PLANNERS.glob("*_2p8s.toml")} == set(BENCHMARKS)


@pytest.mark.parametrize("stem", sorted(BENCHMARKS))
def test_a_benchmark_composition_is_its_preset_with_the_horizon_and_count_changed(stem):
    preset, changes = BENCHMARKS[stem]
    derived = tomllib.loads((PLANNERS / f"{stem}.toml").read_text())
    shipped = tomllib.loads((PRESETS / f"{preset}.toml").read_text())
    shipped["trajectories"].update(changes)
    derived.pop("description"), shipped.pop("description")
    assert derived == shipped
