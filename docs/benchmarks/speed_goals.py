"""The tick-time goals of docs/benchmarks.md ("Speed goals"), measured side by side: one
``navkit benchmark --json`` run per kernel over every preset that measures distances but
the two contingency presets (their fallback takes seconds a tick at 1000 obstacles: see
the docs), at 12 and 1000 obstacles in [-8, 8]^2 m, then a table of each goal against its
figure.

    python docs/benchmarks/speed_goals.py run [--ticks T]   # writes speed_goals_{numba,numpy}.json here
    python docs/benchmarks/speed_goals.py table             # the table, from those files

Thread CPU time; the report records the machine's load at its start and end.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PRESETS = (
    "conventional",
    "enhanced",
    "enhanced_safe",
    "conventional_map",
    "enhanced_map",
    "conventional_mppi",
    "enhanced_mppi",
    "enhanced_mppi_nav2",
)
KERNELS = ("numba", "numpy")


def report_path(kernel: str) -> Path:
    return HERE / f"speed_goals_{kernel}.json"


def run(ticks: int) -> None:
    for kernel in KERNELS:
        command = [sys.executable, "-m", "navkit", "benchmark", "--presets", *PRESETS, "--obstacles", "12", "1000"]
        command += ["--ticks", str(ticks), "--kernel", kernel, "--quiet", "--json", str(report_path(kernel))]
        subprocess.run(command, check=True)


def table() -> None:
    reports = {kernel: json.loads(report_path(kernel).read_text()) for kernel in KERNELS}
    case = {
        (kernel, c["composition"], c["obstacles"]): c for kernel, report in reports.items() for c in report["cases"]
    }
    rows = []
    for preset in ("conventional", "enhanced"):
        for kernel, most in (("numba", 2.0), ("numpy", 3.0)):
            c = case[(kernel, preset, 12)]
            rows.append(
                (f"{preset}, K {c['candidates']}, N 12, {kernel}", f"<= {most:g}x floor", c["ratio_to_floor"], most)
            )
    for preset in PRESETS:
        c = case[("numba", preset, 1000)]
        rows.append((f"{preset}, N 1000, numba", "<= 1.5x floor", c["ratio_to_floor"], 1.5))
    nav2 = case[("numba", "enhanced_mppi_nav2", 12)]
    rate = 1000.0 / nav2["tick_ms_median"]
    print("| goal | bound | measured | met |")
    print("| --- | --- | --- | --- |")
    for name, bound, measured, most in rows:
        print(f"| {name} | {bound} | {measured:.2f}x | {'yes' if measured <= most else 'no'} |")
    print(
        f"| enhanced_mppi_nav2, K {nav2['candidates']} x {nav2['horizon_steps']}, N 12, numba | >= 200 Hz | "
        f"{rate:.0f} Hz ({nav2['tick_ms_median']:.2f} ms) | {'yes' if rate >= 200 else 'no'} |"
    )
    for kernel, report in reports.items():
        print(f"\n{kernel}: load {report['load_average_start']} at the start, {report['load_average_end']} at the end")


if __name__ == "__main__":
    if sys.argv[1:2] == ["run"]:
        run(int(sys.argv[sys.argv.index("--ticks") + 1]) if "--ticks" in sys.argv else 300)
    elif sys.argv[1:2] == ["table"]:
        table()
    else:
        sys.exit(__doc__)
