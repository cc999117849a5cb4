"""Draw docs/benchmarks/scaling.png from ``navkit benchmark --json`` reports.

    python docs/benchmarks/plot.py [REPORT.json ...] [--out PNG]

The first report (default: docs/benchmarks/baseline.json) gives the lines: median tick time
(solid) and median floor time (dashed) against the obstacle count N, one colour per
requested candidate count K, both axes logarithmic (cases with N = 0 cannot be shown on a
log axis and are left out; they are in the table of docs/benchmarks.md). Each further
report (default: docs/benchmarks/arena40.json when it exists) adds its cases as unjoined
markers, labelled with its arena.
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


def by_k(report: dict) -> dict[int, list[dict]]:
    """Cases with N > 0, grouped by requested candidate count (or measured K), sorted by N."""
    groups: dict[int, list[dict]] = defaultdict(list)
    for case in report["cases"]:
        if case["obstacles"] > 0:
            groups[case["requested_candidates"] or case["candidates"]].append(case)
    return {k: sorted(v, key=lambda c: c["obstacles"]) for k, v in sorted(groups.items())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("reports", nargs="*", type=Path)
    parser.add_argument("--out", type=Path, default=HERE / "scaling.png")
    args = parser.parse_args()
    reports = args.reports or [HERE / "baseline.json"] + [p for p in [HERE / "arena40.json"] if p.exists()]
    main_report, *extra = [json.loads(p.read_text()) for p in reports]

    fig, ax = plt.subplots(figsize=(7.5, 5.0), layout="constrained")
    colours = {}
    for i, (k, cases) in enumerate(by_k(main_report).items()):
        colour = colours.setdefault(k, f"C{i}")
        n = [c["obstacles"] for c in cases]
        measured = sorted({c["candidates"] for c in cases})
        span = f"{measured[0]}" if len(measured) == 1 else f"{measured[0]}-{measured[-1]}"
        label_k = f"K = {k}" + (f" (measured {span})" if measured != [k] else "")
        ax.plot(n, [c["tick_ms_median"] for c in cases], "o-", color=colour, label=f"tick, {label_k}")
        ax.plot(n, [c["floor_ms"] for c in cases], "s--", color=colour, alpha=0.7, label=f"floor, K = {k}")
    for report in extra:
        for j, (k, cases) in enumerate(by_k(report).items()):
            colour = colours.get(k, "k")
            n = [c["obstacles"] for c in cases]
            arena = cases[0]["arena_m"]
            ax.plot(n, [c["tick_ms_median"] for c in cases], "D", color=colour, mfc="none", ms=9,
                    label=f"tick, K = {k}, arena [-{arena:g}, {arena:g}]$^2$ m")
            ax.plot(n, [c["floor_ms"] for c in cases], "v", color=colour, mfc="none", ms=9,
                    label=f"floor, arena [-{arena:g}, {arena:g}]$^2$ m (colour: K)" if j == 0 else None)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("obstacles N")
    ax.set_ylabel("median CPU time per tick [ms]")
    arena = main_report["arena_m"]
    composition = ", ".join(sorted({c["composition"] for c in main_report["cases"]}))
    ax.set_title(f"navkit benchmark: {composition}, {main_report['ticks']} ticks per case; "
                 f"lines: arena [-{arena:g}, {arena:g}]$^2$ m", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
