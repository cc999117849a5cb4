"""A sweep folder's tables and report: episodes.csv and episodes.parquet, the summary by
point and planner, summary.md and summary.png.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from navkit.experiments.figures import save_sensitivity
from navkit.experiments.records import (
    CONTACT_FIELDS,
    EPISODE_FIELDS,
    contact_csv_columns,
    first_contact_columns,
)
from navkit.experiments.runstore import (
    EARLIER_NAVKIT,
    INPUT_KEYS,
    check_log_lines,
    read_log,
    read_manifest,
    run_digest,
)
from navkit.experiments.statistics import INTERVALS, interval_text, pair, summarise
from navkit.experiments.sweep.spec import SweepError
from navkit.experiments.sweep.tasks import episode_keys, episode_proofs
from navkit.io.atomic import atomic_write, atomic_write_text

#: Files a sweep writes into its folder besides run.json and episodes.jsonl (glob patterns).
SWEEP_OUTPUTS = (
    "sweep.json",
    "timing.json",
    "episodes.parquet",
    "episodes.csv",
    "summary.json",
    "summary.md",
    "summary.png",
)
EPISODE_LOG = "episodes.jsonl"
#: The columns of a row before the axis columns (docs/formats.md, "Sweep folders").
ROW_META = ("episode", "point", "axis", "value", "planner", "trial", "seed")


def table_columns(axis_names: Sequence[str]) -> list[str]:
    """The columns of episodes.parquet and episodes.csv, in order."""

    return [*ROW_META, *axis_names, "motion_sha256", *EPISODE_FIELDS, "contacts", *contact_csv_columns(), "error"]


def flat_row(row: Mapping[str, Any], axis_names: Sequence[str]) -> dict[str, Any]:
    """A row as a table holds it: axis columns under their names, the contact count and
    the first contact's fields in place of the contact list."""

    flat = {k: row[k] for k in ROW_META}
    flat.update({name: row.get(f"axis:{name}") for name in axis_names})
    flat["motion_sha256"] = row["motion_sha256"]
    flat.update({k: row[k] for k in EPISODE_FIELDS})
    contacts = row["contacts"] or []
    flat["contacts"] = len(contacts)
    flat.update(first_contact_columns(contacts))  # as trials.csv has them
    flat["error"] = row["error"]
    return flat


#: The type of each column of episodes.parquet but the axis columns (which take their
#: values' type) and ``contacts`` (:data:`CONTACT_TYPES`): ``int64``, ``double``, ``bool`` or
#: ``string``, whatever the rows hold (a column every row leaves null keeps its type).
COLUMN_TYPES: dict[str, str] = {
    **dict.fromkeys(("episode", "point", "trial", "seed"), "int64"),
    **dict.fromkeys(("axis", "value", "planner", "motion_sha256", "outcome", "error"), "string"),
    **{
        k: "int64" if k.startswith("collisions") or k.endswith("ticks") else "double"
        for k in EPISODE_FIELDS
        if k != "outcome"
    },
}

#: The type of each field of a contact record (:data:`navkit.experiments.records.CONTACT_FIELDS`):
#: the fields of episodes.parquet's ``contacts`` structs, and of its first-contact columns.
CONTACT_TYPES: dict[str, str] = {
    "time_s": "double",
    "obstacle_id": "int64",
    "robot_speed_m_s": "double",
    "braking": "bool",
    "fallback": "string",
    "ticks_without_admissible": "int64",
    "robot_closing_m_s": "double",
    "obstacle_closing_m_s": "double",
    "closed_by": "string",
    "bearing_rad": "double",
    "since_heading_change_s": "double",
    "fault": "string",
}

#: Units of the columns and contact fields whose name carries none; the others' from the
#: name's ending (:data:`UNIT_SUFFIXES`). "1": a fraction, "" : no unit (a count, a label).
NAMED_UNITS = {"discomfort_frequency": "1", "mean_abs_angular_acceleration": "rad/s^2"}
#: A name's ending and the unit it says, longest first (``speed_m_s`` is in m/s, not s).
UNIT_SUFFIXES = (("_m_s", "m/s"), ("_rad", "rad"), ("_deg", "deg"), ("_s", "s"), ("_m", "m"))


def column_unit(name: str) -> str:
    """The unit of a column or contact field named ``name`` (an axis column by its path's
    last key): :data:`NAMED_UNITS`, else the one its ending says (:data:`UNIT_SUFFIXES`),
    else ``""`` (a count, an id, a label, or an axis whose key carries no unit)."""
    key = name.rsplit(".", 1)[-1]
    if key in NAMED_UNITS:
        return NAMED_UNITS[key]
    return next((unit for suffix, unit in UNIT_SUFFIXES if key.endswith(suffix)), "")


def parquet_available() -> bool:
    try:
        import pyarrow  # noqa: F401, PLC0415 (optional: navkit[parquet])
    except ImportError:
        return False
    return True


def write_tables(
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    axis_names: Sequence[str],
    digests: Mapping[str, str | None] | None = None,
) -> list[Path]:
    """episodes.csv and (with pyarrow, ``navkit[parquet]``) episodes.parquet, rows in episode
    order, each written atomically. digests: what episodes.parquet's schema metadata
    carries besides the units (``spec_sha256``, ``run_sha256``: :func:`table_metadata`).
    Returns the paths written."""

    ordered = sorted(rows, key=lambda r: r["episode"])
    flat = [flat_row(r, axis_names) for r in ordered]
    columns = table_columns(axis_names)

    def write_csv(path: Path) -> None:
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(columns)
            for r in flat:
                writer.writerow(["" if r[c] is None else r[c] for c in columns])

    written = [atomic_write(out / "episodes.csv", write_csv)]
    if parquet_available():
        contacts = [list(r["contacts"] or []) for r in ordered]
        metadata = table_metadata(columns, digests or {})
        written.append(
            atomic_write(out / "episodes.parquet", lambda p: _write_parquet(p, flat, contacts, columns, metadata))
        )
    else:  # a Parquet file of an earlier run with pyarrow would be out of date
        (out / "episodes.parquet").unlink(missing_ok=True)
    return written


def table_metadata(columns: Sequence[str], digests: Mapping[str, str | None]) -> dict[str, str]:
    """The schema metadata of episodes.parquet (docs/formats.md): ``navkit.units``, a JSON
    object {column: unit} (:func:`column_unit`; ``contacts`` as {field: unit}) and each of
    ``digests`` as ``navkit.<key>`` (a None left out)."""
    units: dict[str, Any] = {c: column_unit(c) for c in columns}
    units["contacts"] = {k: column_unit(k) for k in CONTACT_FIELDS}
    metadata = {"navkit.units": json.dumps(units)}
    metadata.update({f"navkit.{k}": v for k, v in digests.items() if v is not None})
    return metadata


def _write_parquet(
    path: Path,
    flat: Sequence[Mapping[str, Any]],
    contacts: Sequence[Sequence[Mapping[str, Any]]],
    columns: Sequence[str],
    metadata: Mapping[str, str],
) -> None:
    import pyarrow as pa  # noqa: PLC0415 (optional: navkit[parquet])
    import pyarrow.parquet as pq  # noqa: PLC0415 (optional: navkit[parquet])

    kinds = {"int64": pa.int64(), "double": pa.float64(), "bool": pa.bool_(), "string": pa.string()}
    contact = pa.struct([pa.field(k, kinds[t], metadata={"unit": column_unit(k)}) for k, t in CONTACT_TYPES.items()])
    first = {column: CONTACT_TYPES[k] for k, column in zip(CONTACT_FIELDS, contact_csv_columns(), strict=True)}
    fields, arrays = [], []
    for c in columns:
        if c == "contacts":
            records = [[{k: item.get(k) for k in CONTACT_FIELDS} for item in row] for row in contacts]
            array = pa.array(records, type=pa.list_(contact))
        elif c in COLUMN_TYPES or c in first:
            array = pa.array([r[c] for r in flat], type=kinds[COLUMN_TYPES.get(c) or first[c]])
        else:  # an axis column: its values' type
            values = [r[c] for r in flat]
            try:
                array = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError):  # an axis mixing kinds of values: as JSON text
                array = pa.array([None if v is None else json.dumps(v) for v in values], type=pa.string())
            if pa.types.is_null(array.type):  # no row has a value: text, as a mixed one
                array = array.cast(pa.string())
        fields.append(pa.field(c, array.type, metadata={"unit": column_unit(c)} if c != "contacts" else None))
        arrays.append(array)
    schema = pa.schema(fields, metadata=dict(metadata))
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)


def read_parquet_rows(path: Path) -> list[dict[str, Any]]:
    """episodes.parquet as a list of dicts (needs ``navkit[parquet]``)."""
    try:
        import pyarrow.parquet as pq  # noqa: PLC0415 (optional: navkit[parquet])
    except ImportError:
        raise SweepError(
            f"{path}: reading Parquet needs pyarrow, the optional extra navkit[parquet]: "
            'pip install ".[parquet]" (from the checkout)'
        ) from None
    return pq.read_table(path).to_pylist()


# --- reports ----------------------------------------------------------------------------------


def read_sweep_folder(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]], str]:
    """(sweep.json, the rows saved in episodes.jsonl in episode order, the run's state).
    Every line of the log must prove itself one of this run's episodes, as on a resume
    (:func:`navkit.experiments.runstore.check_log_lines`, the digests recomputed from sweep.json and
    run.json's identity: :func:`episode_proofs`): a foreign, repeated or out-of-range line
    is refused by name, and so is a folder whose run.json is damaged or was written by an
    earlier navkit (no proof to check against)."""

    folder = Path(folder)
    document_path = folder / "sweep.json"
    if not document_path.is_file():
        raise SweepError(f"--report {folder}: no sweep.json there; expected the --out folder of a navkit sweep")
    try:
        document = json.loads(document_path.read_text())
    except (OSError, ValueError) as exc:
        raise SweepError(f"--report {folder}: cannot read the run's files: {exc}") from None
    manifest, damage = read_manifest(folder)
    if manifest is None:
        raise SweepError(
            f"--report {folder}: run.json is {'missing' if damage is None else f'damaged ({damage})'}, so the saved "
            "episodes "
            "cannot be proved this sweep's; run the sweep's command again (it writes run.json anew when every saved "
            "episode proves itself its own), or --overwrite"
        )
    identity = manifest["identity"]
    if not all(k in identity for k in INPUT_KEYS):
        raise SweepError(f"--report {folder}: {EARLIER_NAVKIT}; run the sweep's command again with --overwrite")
    try:
        labels = [p["label"] for p in document["planners"]]
        keys = episode_keys(int(document["points"]), int(document["trials"]), int(document["seed"]), labels)
    except (KeyError, TypeError, ValueError) as exc:
        raise SweepError(
            f"--report {folder}: sweep.json is not a sweep's document ({type(exc).__name__}: {exc})"
        ) from None
    saved, lines = read_log(folder / EPISODE_LOG, "episode")
    check_log_lines(
        folder,
        EPISODE_LOG,
        "episode",
        lines,
        episode_proofs(keys, run_digest(identity)).get,
        option="--report",
        remedy="run the sweep's command again with --overwrite to start clean",
    )
    return document, [saved[k][0] for k in sorted(saved) if saved[k]], manifest["state"]


def aggregate(document: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per planner and point: episodes, errors, the outcome rates with the collision rate's
    exact and Wilson 95% intervals, the trials with a contact at fault and at rest with their
    rates' Wilson intervals, the mean arrival time over successes with its 95% interval, and
    the point's T* with the mean arrival time over T* (:func:`navkit.experiments.statistics.summarise`;
    T* from sweep.json's ``t_star_s``, null in a folder written without it; a contact saved
    without its ``fault`` is classed from its recorded speeds by the same rule). Error rows are
    counted, not scored."""

    groups: dict[tuple[str, int], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["planner"], row["point"]), []).append(row)
    axis_names = [a["name"] for a in document["axes"]]
    t_star_by_point = document.get("t_star_s") or []
    summary = []
    for (planner, point), members in sorted(
        groups.items(), key=lambda kv: ([p["label"] for p in document["planners"]].index(kv[0][0]), kv[0][1])
    ):
        scored = [r for r in members if not r["error"]]
        first = members[0]
        entry: dict[str, Any] = {
            "planner": planner,
            "point": point,
            "axis": first["axis"],
            "value": None if first["value"] is None else json.loads(first["value"]),
            "axis_values": {name: first.get(f"axis:{name}") for name in axis_names},
            "episodes": len(members),
            "errors": len(members) - len(scored),
        }
        if scored:
            s = summarise(scored, t_star_s=t_star_by_point[point] if point < len(t_star_by_point) else None)
            entry.update(
                {
                    k: s[k]
                    for k in (
                        "success_rate",
                        "collision_rate",
                        "ci95_collision_rate",
                        "ci95_collision_rate_wilson",
                        "at_fault_rate",
                        "ci95_at_fault_rate_wilson",
                        "at_rest_rate",
                        "ci95_at_rest_rate_wilson",
                        "timeout_rate",
                        "collisions",
                        "collisions_at_fault",
                        "collisions_at_rest",
                        "successes",
                        "mean_arrival_time_s",
                        "ci95_arrival_time_s",
                        "t_star_s",
                        "mean_arrival_over_t_star",
                        "ci95_arrival_over_t_star",
                        "mean_min_clearance_m",
                    )
                }
            )
        base = (
            groups.get((planner, 0)) if document["design"] == "one_at_a_time" and document.get("include_base") else None
        )
        if base is not None and point != 0:
            entry["paired_with_base"] = _paired_with_base(base, members)
        summary.append(entry)
    return summary


def _paired_with_base(base: Sequence[Mapping[str, Any]], members: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The point against the base on the same trials (the same obstacle motion wherever
    only the composition changes): :func:`navkit.experiments.statistics.pair` of (base, point) over
    the trials neither ended in an error. ``arrival_time_ratio`` is point / base."""

    by_trial = {r["trial"]: r for r in base if not r["error"]}
    both = [(by_trial[r["trial"]], r) for r in members if not r["error"] and r["trial"] in by_trial]
    p = pair([b for b, _ in both], [m for _, m in both])
    return {
        "trials": len(both),
        "both_succeeded": p["both_succeeded"],
        "arrival_time_ratio": p["arrival_time_ratio"],
        "ci95_arrival_time_ratio": p["ci95_arrival_time_ratio"],
        "only_point_collided": p["only_second_collided"],
        "only_base_collided": p["only_first_collided"],
    }


def _cell_value(value: Any) -> str:
    return (
        "-"
        if value is None
        else (f"{value:g}" if isinstance(value, float) else json.dumps(value) if not isinstance(value, str) else value)
    )


def summary_markdown(document: Mapping[str, Any], summary: Sequence[Mapping[str, Any]], state: str, saved: int) -> str:
    """The summary as a Markdown table: one row per planner and point."""
    lines = [
        f"Sweep {document['source']}: scenario {document['scenario']}, {document['design']}, trials "
        f"{document['trials']} "
        f"(seeds {document['seed']}-{document['seed'] + document['trials'] - 1}); {saved} of {document['episodes']} "
        "episodes" + ("" if state == "complete" else f" (run {state})"),
        "",
        "| planner | axis | value | episodes | errors | collisions | at fault | at rest | collision rate [%] (95% CI) "
        "| successes "
        "| mean arrival [s] (95% CI) | arrival / T* (95% CI) "
        "| against the base: time ratio, geometric mean (95% CI); collided only here / only there |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for e in summary:
        if e["axis"] == "grid":
            axis, value = "grid", ", ".join(f"{k} = {_cell_value(v)}" for k, v in e["axis_values"].items())
        else:
            axis, value = e["axis"], _cell_value(e["value"])
        if "collision_rate" not in e:
            lines.append(f"| {e['planner']} | {axis} | {value} | {e['episodes']} | {e['errors']} |" + " - |" * 8)
            continue
        ci = e["ci95_collision_rate"]
        arrival = "-"
        if e["mean_arrival_time_s"] is not None:
            arrival = f"{e['mean_arrival_time_s']:.2f} {interval_text(e['ci95_arrival_time_s'], '{:.2f}')}"
        over_t_star = "-"
        if e["mean_arrival_over_t_star"] is not None:
            over_t_star = f"{e['mean_arrival_over_t_star']:.3f} {interval_text(e['ci95_arrival_over_t_star'])}"
        scored = e["episodes"] - e["errors"]
        paired = "-"
        if "paired_with_base" in e:
            p = e["paired_with_base"]
            ratio = "-"
            if p["arrival_time_ratio"] is not None:
                ratio = f"{p['arrival_time_ratio']:.3f} {interval_text(p['ci95_arrival_time_ratio'])}"
            paired = f"{ratio}; {p['only_point_collided']} / {p['only_base_collided']}"
        lines.append(
            f"| {e['planner']} | {axis} | {value} | {e['episodes']} | {e['errors']} | {e['collisions']}/{scored} | "
            f"{e['collisions_at_fault']}/{scored} | {e['collisions_at_rest']}/{scored} | "
            f"{100 * e['collision_rate']:.1f} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}] | {e['successes']}/{scored} | "
            f"{arrival} | "
            f"{over_t_star} | {paired} |"
        )
    return "\n".join(lines) + "\n"


def write_report(folder: Path, state: str | None = None) -> list[Path]:
    """summary.json, summary.md and, for a one-at-a-time design, summary.png (the layout of
    the paper's Fig. 5) into the run folder. state: the run's state to report (default:
    what run.json says). Returns the paths written."""

    folder = Path(folder)
    document, rows, stored_state = read_sweep_folder(folder)
    state = stored_state if state is None else state
    summary = aggregate(document, rows)
    written = [
        atomic_write_text(
            folder / "summary.json",
            json.dumps(
                {"state": state, "episodes_saved": len(rows), "groups": summary, "intervals": INTERVALS}, indent=2
            )
            + "\n",
        ),
        atomic_write_text(folder / "summary.md", summary_markdown(document, summary, state, len(rows))),
    ]
    if document["design"] == "one_at_a_time" and summary:
        written.append(atomic_write(folder / "summary.png", lambda p: save_sensitivity(p, document, summary)))
    return written
