"""Print the Markdown results table of docs/benchmarks.md from ``navkit benchmark --json`` reports.

    python docs/benchmarks/table.py [REPORT.json ...]

Default: docs/benchmarks/baseline.json, then docs/benchmarks/arena40.json when it exists.
One row per case: composition, arena, N, K (median measured candidate count), H, median
and p95 tick time, median floor time, their ratio, and the ticks that fell back.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def rows(report: dict) -> list[str]:
    out = []
    for c in report["cases"]:
        ratio = c["ratio_to_floor"]
        out.append(
            f"| `{c['composition']}` | {c['arena_m']:g} | {c['obstacles']} | {c['candidates']} | {c['horizon_steps']} | "
            f"{c['tick_ms_median']:.2f} | {c['tick_ms_p95']:.2f} | {c['floor_ms']:.3f} | "
            f"{'n/a' if ratio is None else f'{ratio:.1f}'} | {c['fallback_ticks']} |"
        )
    return out


def main() -> None:
    paths = [Path(p) for p in sys.argv[1:]] or [HERE / "baseline.json"] + [p for p in [HERE / "arena40.json"] if p.exists()]
    print("| composition | arena M [m] | N | K | H | median [ms] | p95 [ms] | floor [ms] | ratio | fallback ticks |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in paths:
        print("\n".join(rows(json.loads(path.read_text()))))


if __name__ == "__main__":
    main()
