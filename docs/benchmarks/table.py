"""Print the Markdown tables of docs/benchmarks.md from the ``navkit benchmark --json`` reports
in this folder.

    python docs/benchmarks/table.py baseline   # the baseline run (baseline.json, arena40.json)
    python docs/benchmarks/table.py after      # baseline against after_numpy.json and after_numba.json
    python docs/benchmarks/table.py stages     # stage times at K = 242 before and after
    python docs/benchmarks/table.py goals      # the goals of docs/benchmarks.md, as measured

Rows are matched on (arena, N, requested K); K is the median measured candidate count.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: The reference Python DWA and the C-extension DWA, ns per candidate x step x obstacle,
#: measured at about 400 candidates, 30 steps and 15 obstacles (docs/benchmarks.md).
REFERENCE_PYTHON_NS = 837.0
REFERENCE_C_NS = 11.6


def load(name: str) -> dict:
    return json.loads((HERE / name).read_text())


def cases(*names: str) -> dict[tuple[float, int, int], dict]:
    """Cases of the named reports by (arena, N, requested K); later reports win."""
    out = {}
    for name in names:
        if (HERE / name).exists():
            for c in load(name)["cases"]:
                out[(c["arena_m"], c["obstacles"], c["requested_candidates"] or c["candidates"])] = c
    return out


def ratio(c: dict) -> str:
    return "n/a" if c["ratio_to_floor"] is None else f"{c['ratio_to_floor']:.1f}"


def baseline() -> None:
    print("| composition | arena M [m] | N | K | H | median [ms] | p95 [ms] | floor [ms] | ratio | fallback ticks |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in ("baseline.json", "arena40.json"):
        for c in load(name)["cases"]:
            print(
                f"| `{c['composition']}` | {c['arena_m']:g} | {c['obstacles']} | {c['candidates']} | "
                f"{c['horizon_steps']} | {c['tick_ms_median']:.2f} | {c['tick_ms_p95']:.2f} | {c['floor_ms']:.3f} | "
                f"{ratio(c)} | {c['fallback_ticks']} |"
            )


def after() -> None:
    before = cases("baseline.json", "arena40.json")
    numpy, numba = cases("after_numpy.json"), cases("after_numba.json")
    print(
        "| arena M [m] | N | K | baseline [ms] | numpy [ms] | numba [ms] | speed-up numpy | speed-up numba | "
        "floor [ms] | ratio numpy | ratio numba | numba ns per element |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for key in sorted(numba, key=lambda k: (k[0], k[2], k[1])):
        c, p, b = numba[key], numpy.get(key), before.get(key)
        base = f"{b['tick_ms_median']:.2f}" if b else "-"
        up_p = f"{b['tick_ms_median'] / p['tick_ms_median']:.1f}" if b and p else "-"
        up_n = f"{b['tick_ms_median'] / c['tick_ms_median']:.1f}" if b else "-"
        ns = "-" if c["ns_per_element"] is None else f"{c['ns_per_element']:.1f}"
        print(
            f"| {key[0]:g} | {key[1]} | {c['candidates']} | {base} | "
            f"{p['tick_ms_median'] if p else float('nan'):.2f} | {c['tick_ms_median']:.2f} | {up_p} | {up_n} | "
            f"{c['floor_ms']:.3f} | {ratio(p) if p else '-'} | {ratio(c)} | {ns} |"
        )


def stages() -> None:
    runs = [
        ("baseline", cases("baseline.json")),
        ("numpy", cases("after_numpy.json")),
        ("numba", cases("after_numba.json")),
    ]
    for n in (12, 1000):
        key = (8.0, n, 231)
        present = [(label, r[key]) for label, r in runs if key in r]
        names = list(dict.fromkeys(s for _, c in present for s in c["stages_ms"]))
        print(f"\nN = {n}, K = {present[0][1]['candidates']}, arena [-8, 8]^2 m, medians [ms]:\n")
        print("| stage | " + " | ".join(label for label, _ in present) + " |")
        print("| --- |" + " --- |" * len(present))
        for s in names:
            print(f"| `{s}` | " + " | ".join(f"{c['stages_ms'].get(s, 0.0):.3f}" for _, c in present) + " |")
        print("| whole tick | " + " | ".join(f"{c['tick_ms_median']:.3f}" for _, c in present) + " |")


def goals() -> None:
    print("| goal | kernel | measured | met |")
    print("| --- | --- | --- | --- |")
    for kernel in ("numpy", "numba"):
        run = cases(f"after_{kernel}.json")
        default = run[(8.0, 12, 231)]
        print(
            f"| default tick (K = {default['candidates']}, N = 12) within 2x of its floor | {kernel} | "
            f"{default['tick_ms_median']:.2f} ms / {default['floor_ms']:.3f} ms = {default['ratio_to_floor']:.1f}x | "
            f"{'yes' if default['ratio_to_floor'] <= 2 else 'no'} |"
        )
        wide = run[(40.0, 1000, 231)]
        for label, twelve in (("12 in [-8, 8]^2 m", default), ("12 in [-40, 40]^2 m", run[(40.0, 12, 231)])):
            x = wide["tick_ms_median"] / twelve["tick_ms_median"]
            print(
                f"| 1000 obstacles in [-40, 40]^2 m within 5x of {label} | {kernel} | "
                f"{wide['tick_ms_median']:.2f} ms / {twelve['tick_ms_median']:.2f} ms = {x:.1f}x | "
                f"{'yes' if x <= 5 else 'no'} |"
            )
        ref = load(f"reference_size_{kernel}.json")["cases"][0]
        ns = ref["ns_per_element"]
        size = f"K = {ref['candidates']}, H = {ref['horizon_steps']}, N = {ref['obstacles']}"
        print(
            f"| at {size}: 20x faster than the reference Python DWA ({REFERENCE_PYTHON_NS:g} ns) | {kernel} | "
            f"{ns:.1f} ns per element: {REFERENCE_PYTHON_NS / ns:.0f}x | "
            f"{'yes' if REFERENCE_PYTHON_NS / ns >= 20 else 'no'} |"
        )
        if kernel == "numba":
            print(
                f"| at {size}: faster than the C-extension DWA ({REFERENCE_C_NS:g} ns), whole tick | {kernel} | "
                f"{ns:.1f} ns per element | {'yes' if ns < REFERENCE_C_NS else 'no'} |"
            )
            elements = ref["candidates"] * ref["horizon_steps"] * ref["obstacles"]
            stage = ref["stages_ms"]["constraint:predicted_collision"] * 1e6 / elements
            print(
                f"| at {size}: the same, the `predicted_collision` stage alone (pruning and swept pass) | {kernel} | "
                f"{stage:.1f} ns per element | {'yes' if stage < REFERENCE_C_NS else 'no'} |"
            )


if __name__ == "__main__":
    {"baseline": baseline, "after": after, "stages": stages, "goals": goals}[
        sys.argv[1] if len(sys.argv) > 1 else "after"
    ]()
