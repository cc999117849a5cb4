"""Print the Markdown tables of docs/noise.md from robustness.json and accuracy.json."""

from __future__ import annotations

import json
import sys
from pathlib import Path

results = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/noise/results")
robust = json.loads((results / "robustness.json").read_text())
planners = list(dict.fromkeys(r["planner"] for r in robust["rows"]))
sigmas = sorted({r["sigma_m"] for r in robust["rows"]})
n = robust["trials"]


def cell(r, what):
    if what == "collisions":
        lo, hi = r["ci95_collision_rate"]
        return f"{r['collisions']} ({100 * lo:.0f}-{100 * hi:.0f} %)"
    if r["mean_arrival_time_s"] is None:
        return "-"
    lo, hi = r["ci95_arrival_time_s"]
    return f"{r['mean_arrival_time_s']:.2f} ({lo:.2f}-{hi:.2f})"


for what, title in (
    ("collisions", f"collisions in {n} trials (exact 95% CI of the rate)"),
    ("arrival", "mean arrival time over successful trials [s] (95% CI)"),
):
    print(f"\n{title}\n")
    print("| sigma [m] | " + " | ".join(planners) + " |")
    print("| --- |" + " --- |" * len(planners))
    for s in sigmas:
        row = {r["planner"]: r for r in robust["rows"] if r["sigma_m"] == s}
        print(f"| {s:g} | " + " | ".join(cell(row[p], what) for p in planners) + " |")

accuracy = json.loads((results / "accuracy.json").read_text())
predictors = list(dict.fromkeys(r["predictor"] for r in accuracy["case_ii"]))
print(f"\nCase II, ADE / FDE [m], 2 s horizon, {accuracy['trials']} trials\n")
print("| sigma [m] | " + " | ".join(f"`{p}`" for p in predictors) + " |")
print("| --- |" + " --- |" * len(predictors))
for s in sorted({r["sigma_m"] for r in accuracy["case_ii"]}):
    row = {r["predictor"]: r for r in accuracy["case_ii"] if r["sigma_m"] == s}
    print(f"| {s:g} | " + " | ".join(f"{row[p]['ade_m']:.3f} / {row[p]['fde_m']:.3f}" for p in predictors) + " |")
print("\nKalman tuning, ADE / FDE [m]\n")
tuning = accuracy["kalman_tuning"]
configs = list(dict.fromkeys(r["predictor"] for r in tuning))
tsig = sorted({r["sigma_m"] for r in tuning})
print("| acceleration_std, measurement_std | " + " | ".join(f"sigma {s:g} m" for s in tsig) + " |")
print("| --- |" + " --- |" * len(tsig))
for c in configs:
    a, m = (part.split("=")[1] for part in c.split(":")[1].split(","))
    cells = [
        next(f"{r['ade_m']:.3f} / {r['fde_m']:.3f}" for r in tuning if r["predictor"] == c and r["sigma_m"] == s)
        for s in tsig
    ]
    print(f"| {a}, {m} | " + " | ".join(cells) + " |")
if accuracy["pedestrians"]:
    print("\nETH/UCY, ADE / FDE [m], 12 steps of 0.4 s (4.8 s) after at least 8 observations\n")
    recs = list(dict.fromkeys(r["recording"] for r in accuracy["pedestrians"]))
    preds = list(dict.fromkeys(r["predictor"] for r in accuracy["pedestrians"]))
    print("| recording | " + " | ".join(f"`{p}`" for p in preds) + " | samples |")
    print("| --- |" + " --- |" * (len(preds) + 1))
    for rec in recs:
        row = {r["predictor"]: r for r in accuracy["pedestrians"] if r["recording"] == rec}
        print(
            f"| {rec} | "
            + " | ".join(f"{row[p]['ade_m']:.3f} / {row[p]['fde_m']:.3f}" for p in preds)
            + f" | {row[preds[0]]['samples']} |"
        )
