"""Where runs write and what a refusal says (navkit.experiments.runstore, docs/formats.md "Run
folders"): without --out, compare, sweep and run each write into out/<command>-<name>-<8 hex
digits of the run's identity>, so two different runs never share a folder and the same run
again finds its own; a refusal is one short line naming what differs and what to do, with no
digest; compare and sweep share one --jobs default; episodes.parquet has a fixed schema whose
metadata carries the units and the run's digests."""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

import pytest

from conftest import SHORT_ROOM, require_extra
from navkit.cli import commands
from navkit.cli.main import main
from navkit.cli.parser import build_parser
from navkit.experiments.pool import default_jobs
from navkit.experiments.records import CONTACT_FIELDS, EPISODE_FIELDS
from navkit.experiments.runstore import identity_differences
from navkit.experiments.sweep.report import ROW_META, write_tables

#: A hex run of 12 or more digits: what a sha256 digest, or a prefix of one, looks like in a line.
DIGEST = re.compile(r"[0-9a-f]{12,}")


@pytest.fixture
def room(tmp_path, monkeypatch) -> Path:
    """The short room of conftest in the test's own folder, made the working directory (the
    default out/ is relative to it)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "short_room.toml").write_text(SHORT_ROOM)
    return Path("short_room.toml")


def compare_argv(*planners: str, seed: int = 5, extra: tuple[str, ...] = ()) -> list[str]:
    return [
        "compare",
        "short_room.toml",
        "--planners",
        *planners,
        "--trials",
        "1",
        "--seed",
        str(seed),
        "--jobs",
        "1",
        "--quiet",
        "--no-external-plugins",
        *extra,
    ]


def folders() -> list[str]:
    return sorted(p.name for p in Path("out").iterdir()) if Path("out").is_dir() else []


def identity_digest(folder: Path) -> str:
    """The documented digest of a run (docs/formats.md: sha256 of the identity as compact,
    key-sorted JSON), from the folder's own run.json."""
    identity = json.loads((folder / "run.json").read_text())["identity"]
    return hashlib.sha256(json.dumps(identity, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


# --- default folders ---------------------------------------------------------------------------


def test_two_comparisons_with_the_default_out_land_in_two_folders_and_the_same_one_again_in_its_own(room, capsys):
    assert main(compare_argv("conventional", seed=5)) == 0
    assert main(compare_argv("conventional", seed=6)) == 0
    assert len(folders()) == 2 and all(name.startswith("compare-short_room-") for name in folders())
    for name in folders():  # named by the first 8 hex digits of the run's own identity digest
        assert name == f"compare-short_room-{identity_digest(Path('out') / name)[:8]}"
    capsys.readouterr()
    assert main(compare_argv("conventional", seed=5)) == 0  # the first run again: its own folder, complete
    assert len(folders()) == 2
    assert "1 of 1 trials already saved" in capsys.readouterr().err


def test_two_runs_of_one_episode_land_in_two_folders_and_the_same_one_again_in_its_own(room, capsys):
    argv = ["run", "short_room.toml", "--planner", "conventional", "--quiet", "--no-external-plugins"]
    assert main([*argv, "--seed", "3"]) == 0
    assert main([*argv, "--seed", "4"]) == 0
    assert main([*argv, "--seed", "3"]) == 0
    assert len(folders()) == 2 and all(name.startswith("run-short_room-") for name in folders())
    printed = capsys.readouterr().out
    written = sorted({line.split("/")[1] for line in printed.splitlines() if line.startswith("wrote out/")})
    assert written == folders()


def test_two_sweeps_with_the_default_out_land_in_two_folders_and_the_same_one_again_in_its_own(room, capsys):
    spec = Path("spec.toml")

    def write(count: int) -> None:
        spec.write_text(
            'scenario = "short_room.toml"\nplanners = ["conventional"]\ninclude_base = false\n'
            f'[trials]\nseed = 7\ncount = {count}\n[axes]\n"cost_terms.heading.weight" = [0.3]\n'
        )

    argv = ["sweep", str(spec), "--jobs", "1", "--quiet", "--no-external-plugins"]
    write(1)
    assert main(argv) == 0
    write(2)
    assert main(argv) == 0
    assert len(folders()) == 2 and all(name.startswith("sweep-spec-") for name in folders())
    capsys.readouterr()
    write(1)
    assert main(argv) == 0  # the first sweep again: no episode runs
    assert len(folders()) == 2 and "(1 resumed, 0 run" in capsys.readouterr().out


def test_an_explicit_out_is_used_as_given(room):
    assert main(compare_argv("conventional", extra=("--out", "mine"))) == 0
    assert Path("mine/results.json").is_file() and folders() == []


# --- the refusal -------------------------------------------------------------------------------


def test_a_refusal_is_one_short_line_naming_what_differs_and_what_to_do(room, capsys):
    assert main(compare_argv("conventional", extra=("--out", "r"))) == 0
    capsys.readouterr()
    assert main(compare_argv("conventional", "enhanced", extra=("--out", "r"))) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < 200, err
    assert "planners differ: this run [conventional, enhanced], the folder's [conventional]" in err
    assert "give another --out, or --overwrite to replace it" in err
    assert DIGEST.search(err) is None  # planners_sha256 differs too, but is not quoted


def identity(**changes: object) -> dict:
    """A comparison's identity as run.json holds it, with ``changes``."""
    base = {
        "command": "compare",
        "navkit": "0.1.0",
        "scenario": "case_ii",
        "scenario_sha256": "a" * 64,
        "planners": ["conventional", "enhanced"],
        "planners_sha256": ["b" * 64, "c" * 64],
        "trials": 20,
        "seed": None,
        "recordings": {"walk.txt": "d" * 64},
        "code": {"navkit": {"version": "0.1.0", "sha256": "e" * 64}},
    }
    return {**base, **changes}


def test_a_changed_file_is_named_by_what_it_is_not_by_its_digest():
    text = identity_differences(identity(), identity(planners_sha256=["b" * 64, "f" * 64]))
    assert text == "the file of planner enhanced changed"


def test_changed_recordings_and_code_are_named_without_digests():
    new = identity(recordings={"walk.txt": "0" * 64}, code={"navkit": {"version": "0.1.0", "sha256": "1" * 64}})
    assert (
        identity_differences(identity(), new)
        == "recording walk.txt changed; the code of navkit changed (version 0.1.0)"
    )


def test_beyond_two_differences_a_refusal_counts_the_rest():
    new = identity(scenario="case_i", scenario_sha256="9" * 64, trials=5, seed=3)
    # scenario differs (its file's digest with it, so that is not said twice), trials, seed
    assert identity_differences(identity(), new) == (
        "scenario differs: this run case_i, the folder's case_ii; trials differs: this run 5, the folder's 20; "
        "and 1 more difference"
    )


def test_a_long_value_is_cut_at_48_characters():
    planners = [f"planner_number_{i}" for i in range(6)]
    text = identity_differences(identity(), identity(planners=planners, planners_sha256=["0" * 64] * 6))
    quoted = text.split("this run ")[1].split(", the folder's")[0]
    assert len(quoted) == 48 and quoted.endswith("...")


# --- one --jobs default ------------------------------------------------------------------------


def test_compare_and_sweep_share_one_jobs_default_every_usable_core():
    parser = build_parser()
    compare_args = parser.parse_args(["compare", "case_ii", "--planners", "conventional"])
    sweep_args = parser.parse_args(["sweep", "spec.toml"])
    assert compare_args.jobs is None and sweep_args.jobs is None
    usable = len(os.sched_getaffinity(0))  # the cores this process may run on
    assert commands._jobs(compare_args) == commands._jobs(sweep_args) == default_jobs() == usable


def test_a_comparison_without_jobs_records_the_default_it_ran_with(room):
    argv = compare_argv("conventional")
    at = argv.index("--jobs")
    del argv[at : at + 2]
    assert main(argv) == 0
    (folder,) = folders()
    assert json.loads((Path("out") / folder / "timing.json").read_text())["jobs"] == len(os.sched_getaffinity(0))


# --- episodes.parquet --------------------------------------------------------------------------

CONTACT = {
    "time_s": 2.5,
    "obstacle_id": 3,
    "robot_speed_m_s": 0.4,
    "braking": False,
    "fallback": "escape",
    "ticks_without_admissible": 2,
    "robot_closing_m_s": 0.3,
    "obstacle_closing_m_s": 0.9,
    "closed_by": "obstacle",
    "bearing_rad": 0.5,
    "since_heading_change_s": None,
    "fault": "at_fault",
}


def episode_row(episode: int, contacts: list[dict]) -> dict:
    """A sweep's row as episodes.jsonl holds it (docs/formats.md), every episode field set."""
    row = dict(zip(ROW_META, (episode, 0, "base", None, "enhanced", episode + 1, 40 + episode), strict=True))
    row.update({k: (len(contacts) if k == "collisions" else 0) for k in EPISODE_FIELDS})
    row.update(outcome="collision" if contacts else "goal", arrival_time_s=None if contacts else 9.5)
    row.update({"axis:robot.v_max": 1.0, "motion_sha256": "m", "contacts": contacts, "error": "", "left_arena_s": None})
    return row


def test_parquet_has_typed_contacts_and_units_and_digests_in_its_metadata(tmp_path):
    pq = require_extra("pyarrow.parquet", "parquet")
    rows = [episode_row(0, [CONTACT, {**CONTACT, "time_s": 3.0, "obstacle_id": 4}]), episode_row(1, [])]
    write_tables(tmp_path, rows, ["robot.v_max"], {"spec_sha256": "s" * 64, "run_sha256": "r" * 64})
    table = pq.read_table(tmp_path / "episodes.parquet")
    schema = table.schema
    contact = schema.field("contacts").type.value_type
    assert {contact.field(k).name: str(contact.field(k).type) for k in CONTACT_FIELDS} == {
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
    assert [len(c) for c in table.column("contacts").to_pylist()] == [2, 0]
    assert table.column("contacts").to_pylist()[0][1]["obstacle_id"] == 4
    # Null in every row, still typed: no column of Python objects.
    assert str(schema.field("left_arena_s").type) == "double"
    assert str(schema.field("contact_since_heading_change_s").type) == "double"
    units = json.loads(schema.metadata[b"navkit.units"])
    assert (units["arrival_time_s"], units["path_length_m"], units["contact_robot_speed_m_s"]) == ("s", "m", "m/s")
    assert (units["contact_bearing_deg"], units["mean_abs_angular_acceleration"], units["collisions"]) == (
        "deg",
        "rad/s^2",
        "",
    )
    assert units["contacts"]["bearing_rad"] == "rad" and units["robot.v_max"] == ""  # v_max's name says no unit
    assert schema.field("time_near_s").metadata == {b"unit": b"s"}
    assert schema.metadata[b"navkit.spec_sha256"] == b"s" * 64 and schema.metadata[b"navkit.run_sha256"] == b"r" * 64


def test_a_sweeps_parquet_names_its_spec_file_and_run_by_their_digests(room):
    require_extra("pyarrow", "parquet")
    import pyarrow.parquet as pq

    Path("spec.toml").write_text(
        'scenario = "short_room.toml"\nplanners = ["conventional"]\ninclude_base = false\n'
        '[trials]\nseed = 7\ncount = 1\n[axes]\n"cost_terms.heading.weight" = [0.3]\n'
    )
    assert main(["sweep", "spec.toml", "--jobs", "1", "--quiet", "--no-external-plugins"]) == 0
    (folder,) = folders()
    metadata = pq.read_schema(Path("out") / folder / "episodes.parquet").metadata
    assert metadata[b"navkit.spec_sha256"].decode() == hashlib.sha256(Path("spec.toml").read_bytes()).hexdigest()
    assert metadata[b"navkit.run_sha256"].decode() == identity_digest(Path("out") / folder)
    assert folder.endswith(metadata[b"navkit.run_sha256"].decode()[:8])
