"""Whether two folders of navkit results (docs/architecture/run_outputs.sh) are the same.

usage: python docs/architecture/same_outputs.py BEFORE AFTER

Every result file must be byte-identical (sha256). Three kinds of file record more than
results, and are compared without it: timing.json holds wall-clock times only; run.json
holds the time it was written and the digest of the code that ran (which changes with any
edit, by construction); the logs (trials.jsonl, episodes.jsonl) hold each unit's
wall-clock timing and its task digest, derived from the run's identity and so from that
code digest, and list the units in the order they finished. Prints one line per file and
exits with status 1 if any differs.
"""

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

#: Keys that hold wall-clock time, the time a file was written, or digests derived from the
#: code's own digest.
NOT_RESULTS = ("updated_utc", "_timing", "timing", "planning_median_ms", "planning_p95_ms", "task")
LOCKS = (".navkit.lock", ".navkit.lock.json")


def results_only(value: Any) -> Any:
    """``value`` without what :data:`NOT_RESULTS` names, and without the code's sha256."""
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if key in NOT_RESULTS:
                continue
            if key == "code":  # {distribution: {"version": ..., "sha256": ...}}
                item = {name: {k: v for k, v in entry.items() if k != "sha256"} for name, entry in item.items()}
            out[key] = results_only(item)
        return out
    if isinstance(value, list):
        return [results_only(item) for item in value]
    return value


def documents(path: Path) -> list[Any]:
    """The JSON documents of ``path``: one, or one per line of a log (in sorted order)."""
    if path.suffix == ".jsonl":
        lines = [results_only(json.loads(line)) for line in path.read_text().splitlines() if line.strip()]
        return sorted(lines, key=lambda document: json.dumps(document, sort_keys=True))
    return [results_only(json.loads(path.read_text()))]


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def compare(before: Path, after: Path) -> list[tuple[str, str, str]]:
    """(file, verdict, sha256 prefix) for every file of ``before``, and every file only in ``after``."""
    rows = []
    names = {p.relative_to(before) for p in before.rglob("*") if p.is_file() and p.name not in LOCKS}
    names |= {p.relative_to(after) for p in after.rglob("*") if p.is_file() and p.name not in LOCKS}
    for name in sorted(names):
        a, b = before / name, after / name
        if not (a.exists() and b.exists()):
            rows.append((str(name), "DIFFERENT: only in " + ("after" if b.exists() else "before"), "-"))
        elif sha256(a) == sha256(b):
            rows.append((str(name), "identical", sha256(a)[:16]))
        elif a.name == "timing.json":
            rows.append((str(name), "wall-clock timings only", "-"))
        elif a.suffix in (".json", ".jsonl") and documents(a) == documents(b):
            rows.append((str(name), "identical without timings, the write time and the code's digests", "-"))
        else:
            rows.append((str(name), "DIFFERENT", f"{sha256(a)[:16]} vs {sha256(b)[:16]}"))
    return rows


if __name__ == "__main__":
    rows = compare(Path(sys.argv[1]), Path(sys.argv[2]))
    for row in rows:
        print(" | ".join(row))
    different = sum(verdict.startswith("DIFFERENT") for _, verdict, _ in rows)
    print(f"files: {len(rows)}, different: {different}")
    sys.exit(1 if different else 0)
