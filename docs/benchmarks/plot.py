"""Draw docs/benchmarks/scaling.png from ``navkit benchmark --json`` reports.

    python docs/benchmarks/plot.py [--out PNG]

Two panels, one per arena ([-8, 8]^2 m and [-40, 40]^2 m): median tick time against the
obstacle count N, one colour per requested candidate count K, both axes logarithmic.
Solid lines: the compiled kernel (``after_numba.json``); dashed: numpy
(``after_numpy.json``); dotted: the baseline before optimisation (``baseline.json``, and
``arena40.json`` for the large arena's 1000 obstacles); thin dash-dotted: the floor of
the compiled run (the bare distance arithmetic of the same ticks). N = 0 cannot be shown
on a log axis and is only in the tables of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent


def series(path: Path, arena: float) -> dict[int, list[dict]]:
    """The report's cases in ``arena`` with N > 0, grouped by requested K, sorted by N."""
    if not path.exists():
        return {}
    groups: dict[int, list[dict]] = defaultdict(list)
    for case in json.loads(path.read_text())["cases"]:
        if case["obstacles"] > 0 and case["arena_m"] == arena:
            groups[case["requested_candidates"] or case["candidates"]].append(case)
    return {k: sorted(v, key=lambda c: c["obstacles"]) for k, v in sorted(groups.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=HERE / "scaling.png")
    args = parser.parse_args()

    fig, axes = plt.subplots(1, 2, figsize=(12.0, 5.2), layout="constrained", sharey=True)
    for ax, arena, baselines in ((axes[0], 8.0, ["baseline.json"]), (axes[1], 40.0, ["arena40.json"])):
        numba, numpy = series(HERE / "after_numba.json", arena), series(HERE / "after_numpy.json", arena)
        for i, k in enumerate(sorted(numba)):
            colour = f"C{i}"
            n = [c["obstacles"] for c in numba[k]]
            ax.plot(n, [c["tick_ms_median"] for c in numba[k]], "o-", color=colour, label=f"K = {k}: numba")
            if k in numpy:
                ax.plot(
                    [c["obstacles"] for c in numpy[k]],
                    [c["tick_ms_median"] for c in numpy[k]],
                    "s--",
                    color=colour,
                    label=f"K = {k}: numpy",
                )
            for name in baselines:
                before = series(HERE / name, arena).get(k, [])
                if before:
                    ax.plot(
                        [c["obstacles"] for c in before],
                        [c["tick_ms_median"] for c in before],
                        "x:",
                        color=colour,
                        alpha=0.6,
                        ms=8,
                        label=f"K = {k}: baseline",
                    )
            ax.plot(
                n, [c["floor_ms"] for c in numba[k]], "-.", color=colour, lw=0.8, alpha=0.7, label=f"K = {k}: floor"
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("obstacles N")
        ax.set_title(f"obstacles in [-{arena:g}, {arena:g}]$^2$ m", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("median CPU time per tick [ms]")
    axes[0].legend(fontsize=7, ncol=2)
    fig.suptitle("navkit benchmark, enhanced: tick time against obstacles, before and after optimisation", fontsize=11)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
