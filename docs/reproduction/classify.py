"""How the collisions of one or more comparisons came about, as a Markdown table.

Reads the ``summary`` of every planner in each results.json that ``navkit compare`` wrote
(docs/formats.md): contacts at standstill, braking, under a fallback, after how many ticks
with nothing admissible, who closed the gap, from which side, and whether the obstacle had
just changed its course. One row per planner and file, in order.

    python docs/reproduction/classify.py out/case_ii/results.json [more/results.json ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

COLUMNS = (
    "planner",
    "file",
    "trials",
    "collisions",
    "at standstill",
    "braking",
    "under a fallback",
    "median ticks nothing admissible",
    "closed by obstacle",
    "closed by robot",
    "front",
    "side",
    "rear",
    "heading change <= 0.5 s",
    "mean time nothing admissible [s]",
    "mean time stationary [s]",
)
SUMMARY_KEYS = ("mean_time_no_admissible_s", "mean_time_stationary_s", "contacts")


class ClassifyError(Exception):
    """A file this script cannot read: reported on one line."""


def load(path: Path) -> dict:
    try:
        results = json.loads(path.read_text())
    except FileNotFoundError:
        raise ClassifyError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ClassifyError(f"{path}: cannot read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ClassifyError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    planners = results.get("planners") if isinstance(results, dict) else None
    if not isinstance(planners, dict) or not planners or "trials" not in results:
        raise ClassifyError(f"{path}: not a results.json of navkit compare (no planners or trials)")
    for label, planner in planners.items():
        summary = planner.get("summary", {}) if isinstance(planner, dict) else {}
        missing = [k for k in SUMMARY_KEYS if k not in summary]
        if missing:
            raise ClassifyError(
                f"{path}: planner {label!r} has no {', '.join(missing)} in its summary; "
                "it was written before the contact diagnosis: rerun the comparison"
            )
    return results


def _number(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def rows(path: Path, results: dict) -> list[list[str]]:
    out = []
    for label, planner in results["planners"].items():
        s = planner["summary"]
        c = s["contacts"]
        out.append(
            [
                label,
                str(path),
                str(results["trials"]),
                str(c["count"]),
                str(c["at_standstill"]),
                str(c["braking"]),
                str(c["under_fallback"]),
                _number(c["median_ticks_without_admissible"], 1),
                str(c["closed_by"]["obstacle"]),
                str(c["closed_by"]["robot"]),
                str(c["bearing_sector"]["front"]),
                str(c["bearing_sector"]["side"]),
                str(c["bearing_sector"]["rear"]),
                str(c["heading_change_within_0_5_s"]),
                _number(s["mean_time_no_admissible_s"], 2),
                _number(s["mean_time_stationary_s"], 2),
            ]
        )
    return out


def table(body: list[list[str]]) -> str:
    lines = [
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "|".join(" --- " if i < 2 else " ---: " for i in range(len(COLUMNS))) + "|",
    ]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Classify the collisions of navkit comparisons (a Markdown table).")
    parser.add_argument(
        "results", nargs="+", type=Path, metavar="RESULTS_JSON", help="results.json written by navkit compare"
    )
    args = parser.parse_args(argv)
    body = []
    try:
        for path in args.results:
            results = load(path)
            try:
                body += rows(path, results)
            except (KeyError, TypeError, ValueError) as exc:
                raise ClassifyError(
                    f"{path}: unexpected summary layout ({type(exc).__name__}: {exc}); rerun the comparison"
                ) from None
    except ClassifyError as exc:
        print(f"classify.py: error: {exc}", file=sys.stderr)
        return 2
    print(table(body))
    return 0


if __name__ == "__main__":
    sys.exit(main())
