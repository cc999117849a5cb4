"""``navkit benchmark --json``: the report's keys and types, ``--candidates`` and
``--arena-m``, the per-stage times, the floor, and one-line errors. A few ticks each;
nothing is asserted about timings beyond their being positive."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import navkit
from navkit.cli.main import main
from navkit.experiments.benchmark import distance_floor, grid_for_candidates
from navkit.local_planner import build_local_planner

DOCS = Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md"
PRESETS = Path(navkit.__file__).parent / "assembly" / "presets"

TOP_LEVEL = {
    "python": str,
    "numpy": str,
    "platform": str,
    "machine": str,
    "cpu_count": int,
    "ticks": int,
    "warmup_ticks": int,
    "seed": int,
    "arena_m": list,
    "clock": str,
    "cases": list,
}
CASE = {
    "composition": str,
    "source": str,
    "generator": str,
    "generator_params": dict,
    "obstacles": int,
    "arena_m": float,
    "candidates": int,
    "candidates_min": int,
    "candidates_max": int,
    "horizon_steps": int,
    "horizon_s": float,
    "repetitions": int,
    "tick_ms_median": float,
    "tick_ms_p95": float,
    "stages_ms": dict,
    "floor_ms": float,
    "floor_ms_p95": float,
    "ratio_to_floor": float,
    "fallback_ticks": int,
}


def run_json(tmp_path: Path, *argv: str) -> dict:
    out = tmp_path / "bench.json"
    assert main(["benchmark", "--ticks", "2", *argv, "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_the_json_report_has_every_key_with_its_type(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    report = run_json(tmp_path, "--presets", "enhanced", "--obstacles", "0", "3", "--seed", "4")
    for key, kind in TOP_LEVEL.items():
        assert isinstance(report[key], kind), (key, report[key])
    assert (report["ticks"], report["seed"], report["warmup_ticks"], report["arena_m"]) == (2, 4, 20, [8.0])
    assert [c["obstacles"] for c in report["cases"]] == [0, 3]
    for case in report["cases"]:
        for key, kind in CASE.items():
            assert isinstance(case[key], kind) and not isinstance(case[key], bool), (key, case[key])
        assert case["composition"] == "enhanced" and case["requested_candidates"] is None
        assert case["repetitions"] == 2 and case["horizon_steps"] == 20 and case["candidates"] > 0
        assert (
            case["tick_ms_median"] > 0
            and case["tick_ms_p95"] > 0
            and case["floor_ms"] > 0
            and case["ratio_to_floor"] > 0
        )
        assert all(isinstance(v, float) and v >= 0 for v in case["stages_ms"].values())
    # The text output is still printed: one median line per case, with the floor.
    lines = [line for line in capsys.readouterr().out.splitlines() if "median" in line]
    assert len(lines) == 2 and all("floor" in line for line in lines)


def test_every_report_key_is_documented(tmp_path: Path) -> None:
    report = run_json(tmp_path, "--presets", "conventional", "--obstacles", "1")
    documented = set(re.findall(r"`([a-z_0-9]+)`", DOCS.read_text()))
    keys = (set(report) | set(report["cases"][0])) - {"cases"}
    assert keys - documented == set()


def test_candidates_resizes_the_dwa_grid(tmp_path: Path) -> None:
    report = run_json(tmp_path, "--presets", "enhanced", "--obstacles", "2", "--candidates", "40", "400")
    assert [c["requested_candidates"] for c in report["cases"]] == [40, 400]
    for case, k in zip(report["cases"], (40, 400), strict=True):
        linear, angular = grid_for_candidates(k)
        assert case["generator_params"] == {"linear_samples": linear, "angular_samples": angular}
        # The grid's axes gain the current velocity and omega = 0 when the window holds them.
        assert (
            linear * angular
            <= case["candidates_min"]
            <= case["candidates"]
            <= case["candidates_max"]
            <= (linear + 1) * (angular + 2)
        )


def test_candidates_sets_the_mppi_samples(tmp_path: Path) -> None:
    report = run_json(tmp_path, "--presets", "enhanced_mppi", "--obstacles", "2", "--candidates", "64")
    (case,) = report["cases"]
    assert case["generator"] == "mppi_sampler" and case["generator_params"]["samples"] == 64
    assert case["candidates"] == case["candidates_min"] == case["candidates_max"] == 64


def test_the_presets_grid_is_what_231_candidates_ask_for() -> None:
    assert grid_for_candidates(231) == (11, 21)
    for k in (1, 2, 10, 100, 1000, 2000):
        linear, angular = grid_for_candidates(k)
        assert linear >= 1 and angular >= 1 and abs(linear * angular - k) <= max(linear, 1)


def test_arena_is_recorded(tmp_path: Path) -> None:
    report = run_json(tmp_path, "--presets", "conventional", "--obstacles", "5", "--arena-m", "40")
    assert report["arena_m"] == [40.0] and report["cases"][0]["arena_m"] == 40.0


def test_several_arenas_run_every_count_in_each(tmp_path: Path) -> None:
    report = run_json(tmp_path, "--presets", "conventional", "--obstacles", "2", "5", "--arena-m", "8", "40")
    assert report["arena_m"] == [8.0, 40.0]
    assert [(c["arena_m"], c["obstacles"]) for c in report["cases"]] == [(8.0, 2), (8.0, 5), (40.0, 2), (40.0, 5)]


def test_stages_name_every_constraint_and_cost_term(tmp_path: Path) -> None:
    path = tmp_path / "two_clearances.toml"
    text = (PRESETS / "enhanced.toml").read_text()
    path.write_text(text + '\n[[cost_terms]]\nname = "clearance"\nlabel = "near"\nweight = 1.0\ngain = 9.0\n')
    report = run_json(tmp_path, "--presets", "enhanced", str(path), "--obstacles", "3")
    for case, source in zip(report["cases"], ("enhanced", str(path)), strict=True):
        planner = build_local_planner(source)
        expected = {"trajectory_generator", "predictor", "selector", "checks"}
        expected |= {f"constraint:{c}" for c in planner.constraint_names} | {
            f"cost_term:{t}" for t in planner.term_names
        }
        assert set(case["stages_ms"]) == expected
    assert "cost_term:near" in report["cases"][1]["stages_ms"] and report["cases"][1]["composition"] == "two_clearances"


def test_the_floor_is_the_least_centre_distance_per_step() -> None:
    rng = np.random.default_rng(3)
    for k, h, n in ((7, 5, 0), (1, 1, 1), (30, 20, 12), (3, 4, 9000)):
        trajectories, positions = rng.uniform(-5, 5, (k, h, 3)), rng.uniform(-8, 8, (n, h, 2))
        brute = np.full((k, h), np.inf)
        for i in range(n):
            brute = np.minimum(
                brute, np.hypot(trajectories[:, :, 0] - positions[i, :, 0], trajectories[:, :, 1] - positions[i, :, 1])
            )
        np.testing.assert_allclose(distance_floor(trajectories, positions), brute, rtol=1e-12)


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    status = main(argv)
    captured = capsys.readouterr()
    assert status == 2 and captured.err.count("\n") == 1 and "Traceback" not in captured.err
    assert "median" not in captured.out  # refused before any timing
    return captured.err


def test_an_unknown_composition_is_a_one_line_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    err = one_line_error(
        capsys, ["benchmark", "--ticks", "1", "--presets", "enhanced", "enhancd", "--json", str(tmp_path / "b.json")]
    )
    assert "did you mean 'enhanced'?" in err and not (tmp_path / "b.json").exists()


def test_candidates_with_another_generator_is_a_one_line_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "by_resolution.toml"
    text = (PRESETS / "enhanced.toml").read_text()
    grid = 'name = "dwa_grid"\nhorizon_s = 2.0\nstep_s = 0.1\nlinear_samples = 11\nangular_samples = 21\n'
    assert grid in text
    path.write_text(text.replace(grid, 'name = "dwa_resolution"\nhorizon_s = 2.0\nstep_s = 0.1\n'))
    err = one_line_error(
        capsys, ["benchmark", "--ticks", "1", "--presets", "enhanced", str(path), "--candidates", "100"]
    )
    assert "by_resolution" in err and "dwa_resolution" in err and "--candidates" in err


def test_an_unwritable_json_path_is_a_one_line_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    err = one_line_error(
        capsys, ["benchmark", "--ticks", "1", "--presets", "enhanced", "--json", str(tmp_path / "no" / "b.json")]
    )
    assert "--json" in err


def test_a_grid_too_large_for_the_generator_is_refused_before_timing(capsys: pytest.CaptureFixture[str]) -> None:
    err = one_line_error(capsys, ["benchmark", "--ticks", "1", "--presets", "enhanced", "--candidates", "100", "30000"])
    assert "--candidates 30000" in err


def test_the_kernel_is_chosen_and_recorded(tmp_path: Path) -> None:
    import navkit.kernels

    before = navkit.kernels.selected_kernel()
    try:
        for kernel in ("numpy", "numba"):
            if kernel == "numba" and not navkit.kernels.numba_available():
                pytest.fail(
                    'this test needs numba, the optional extra navkit[fast]: pip install ".[fast]" (from the checkout)'
                )
            report = run_json(tmp_path, "--presets", "enhanced", "--obstacles", "3", "--kernel", kernel)
            assert report["kernel"] == kernel
            (case,) = report["cases"]
            k, h = case["candidates"], case["horizon_steps"]
            assert case["ns_per_element"] == pytest.approx(case["tick_ms_median"] * 1e6 / (k * h * 3), rel=0.05)
    finally:
        navkit.kernels.use_kernel(before)


def test_the_numba_kernel_without_numba_is_a_one_line_error(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import navkit.kernels

    monkeypatch.setattr(navkit.kernels, "numba_available", lambda: False)
    message = one_line_error(capsys, ["benchmark", "--kernel", "numba", "--ticks", "1"])
    assert 'needs numba, the optional extra navkit[fast]: pip install ".[fast]" (from the checkout)' in message
