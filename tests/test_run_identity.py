"""A run's identity covers every input (navkit.experiments.provenance): the recordings a scenario
reads and the code of every plugin used, so a resume after one changed is refused naming
it; ``sweep --report`` checks every saved row as a resume does; nothing is written to a
run folder before the command has been validated; and a damaged run.json is written anew
when every saved unit proves itself the command's, instead of costing the saved work."""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import pytest

import navkit
import navkit.experiments.compare as experiments
from navkit.assembly.loading import DISABLE_EXTERNAL_ENV
from navkit.cli.main import main
from navkit.experiments.provenance import code_digests, composition_specs, run_inputs, scenario_specs
from navkit.testing import install_distribution

# --- helpers ----------------------------------------------------------------------------------

#: A 2 s episode in a 6 m room; one replayed pedestrian who walks along y = 4 m.
REPLAY_SCENARIO = """
name = "replayed_walk"
seed = 0
control_period_s = 0.1
time_limit_s = 2.0
[arena]
x = [0.0, 6.0]
y = [0.0, 6.0]
[robot]
start = [1.0, 1.0]
heading_rad = 0.785
goal = [5.0, 5.0]
[[obstacles]]
motion = { name = "replay", file = "walk.txt", annotation_step_s = 0.4 }
"""

#: A 2 s episode without obstacles.
EMPTY_SCENARIO = """
name = "empty_room"
seed = 0
control_period_s = 0.1
time_limit_s = 2.0
[arena]
x = [0.0, 6.0]
y = [0.0, 6.0]
[robot]
start = [1.0, 1.0]
goal = [5.0, 5.0]
"""


def walk(path: Path, y: float = 4.0) -> Path:
    """Pedestrian 1 annotated every 10 frames (0.4 s) for 4 s, walking +x at y [m]."""
    path.write_text("".join(f"{f} 1 {0.5 + 0.01 * f!r} 0 {y!r} 0 0 0\n" for f in range(0, 110, 10)))
    return path


def replay_world(tmp_path: Path) -> tuple[Path, Path]:
    walk(tmp_path / "walk.txt")
    scenario = tmp_path / "replayed_walk.toml"
    scenario.write_text(REPLAY_SCENARIO)
    return scenario, tmp_path / "walk.txt"


def compare(
    scenario: Path | str, out: Path, *extra: str, planners=("conventional",), trials: int = 1, seed: int = 3
) -> list[str]:
    return [
        "compare",
        str(scenario),
        "--planners",
        *planners,
        "--trials",
        str(trials),
        "--seed",
        str(seed),
        "--out",
        str(out),
        "--quiet",
        "--jobs",  # in this process (a test's stand-in for run_trial reaches no worker)
        "1",
        *extra,
    ]


def refused(capsys, argv) -> str:
    """Run ``argv``: it must exit 2 with one line on standard error, no traceback; that line."""
    capsys.readouterr()
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    return err


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def identity(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())["identity"]


# --- recordings --------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_changed_recording_is_refused_on_resume_naming_it_without_digests(tmp_path, capsys):
    scenario, recording = replay_world(tmp_path)
    out = tmp_path / "out"
    argv = compare(scenario, out, "--no-external-plugins")
    assert main(argv) == 0
    before = sha256(recording)
    assert identity(out)["recordings"] == {str(recording): before}
    assert main(argv) == 0  # unchanged: the same run, resumed
    assert "resuming in" in capsys.readouterr().err
    walk(recording, y=4.5)  # the pedestrian walks half a metre further up
    after = sha256(recording)
    assert after != before
    err = refused(capsys, argv)
    assert f"recording {recording} changed" in err
    assert before[:12] not in err and after[:12] not in err  # the digests stay in run.json
    assert "--overwrite" in err
    assert identity(out)["recordings"] == {str(recording): before}  # the record of the run there is kept


def test_a_missing_recording_is_refused_before_run_json_and_the_fixed_command_runs(tmp_path, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr(experiments, "run_trial", lambda task: ran.append(task) or (task[0], []))
    scenario = tmp_path / "replayed_walk.toml"
    scenario.write_text(REPLAY_SCENARIO)
    out = tmp_path / "out"
    err = refused(capsys, compare(scenario, out, "--no-external-plugins"))
    assert f"{scenario}: obstacles[0].motion: motion model 'replay' reads {tmp_path / 'walk.txt'}: no such file" in err
    assert ran == [] and not (out / "run.json").exists()


def test_a_recording_that_is_a_fifo_is_refused_without_reading_it(tmp_path, capsys):
    scenario = tmp_path / "replayed_walk.toml"
    scenario.write_text(REPLAY_SCENARIO)
    os.mkfifo(tmp_path / "walk.txt")  # opening it for reading would block until a writer comes
    err = refused(capsys, compare(scenario, tmp_path / "out", "--no-external-plugins"))
    assert "reads" in err and "expected a regular data file, found a FIFO, socket or device" in err
    assert not (tmp_path / "out" / "run.json").exists()


def test_every_points_recording_is_part_of_a_sweeps_identity(tmp_path, registry):
    from navkit.experiments.sweep.run import sweep_inputs
    from navkit.experiments.sweep.spec import load_sweep_spec

    scenario, first = replay_world(tmp_path)
    second = walk(tmp_path / "walk_b.txt", y=3.0)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'scenario = "replayed_walk.toml"\nplanners = ["conventional"]\n[trials]\nseed = 1\ncount = 1\n'
        '[axes]\n"obstacles[0].motion.file" = ["walk.txt", "walk_b.txt"]\n'
    )
    inputs = sweep_inputs(load_sweep_spec(spec, registry).resolved, registry)
    # The base point and the first value read walk.txt, the second walk_b.txt.
    assert inputs["recordings"] == {str(first): sha256(first), str(second): sha256(second)}


# --- plugin code -------------------------------------------------------------------------------

DIST, VERSION, MODULE = "navkit-idprobe", "0.1.0", "navkit_idprobe_plugin"
PLUGIN_SOURCE = '''
from dataclasses import dataclass

import navkit
from navkit.plugin.components import CostTerm


@dataclass(frozen=True)
class Steady(CostTerm):
    """Prefers small turn rates: cost |omega| [rad/s]."""

    name = "idprobe_steady"
    unit = "rad/s"

    def cost(self, context):
        return abs(context.candidates[:, 1])


@navkit.hookimpl
def register_cost_terms():
    return [Steady]
'''


@pytest.fixture
def probe_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The plugin installed in tmp_path/site and put on sys.path; returns its module's file."""
    site = tmp_path / "site"
    site.mkdir()
    install_distribution(site, DIST, VERSION, {"idprobe": MODULE}, {f"{MODULE}.py": PLUGIN_SOURCE})
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv(DISABLE_EXTERNAL_ENV, raising=False)
    yield site / f"{MODULE}.py"
    sys.modules.pop(MODULE, None)


def code_sha256(module_file: Path) -> str:
    """A one-module distribution's code digest by the documented rule: the sha256 of the
    line ``<module>.py <sha256 of its bytes>``."""
    return hashlib.sha256(f"{module_file.name} {sha256(module_file)}\n".encode()).hexdigest()


def steady_composition(tmp_path: Path) -> Path:
    path = tmp_path / "steady.toml"
    path.write_text(
        '[predictor]\nname = "linear"\n[planner]\nname = "dwa"\n[[cost_terms]]\nname = "heading"\nweight = 1.0\n'
        '[[cost_terms]]\nname = "idprobe_steady"\nweight = 0.5\n'
    )
    return path


@pytest.mark.slow
def test_changed_plugin_code_is_refused_on_resume_naming_the_distribution(tmp_path, capsys, probe_plugin):
    room = tmp_path / "empty_room.toml"
    room.write_text(EMPTY_SCENARIO)
    out = tmp_path / "out"
    argv = compare(room, out, planners=(str(steady_composition(tmp_path)),))
    assert main(argv) == 0
    before = code_sha256(probe_plugin)
    assert identity(out)["code"][DIST] == {"version": VERSION, "sha256": before}
    probe_plugin.write_text(
        PLUGIN_SOURCE.replace("abs(context.candidates[:, 1])", "2.0 * abs(context.candidates[:, 1])")
    )
    after = code_sha256(probe_plugin)
    err = refused(capsys, argv)
    assert f"the code of {DIST} changed (version {VERSION})" in err
    assert before[:12] not in err and after[:12] not in err


def test_the_code_digest_covers_the_plugins_in_use_follows_an_edit_and_is_the_same_twice(tmp_path, probe_plugin):
    registry = navkit.load_plugins().registry
    composition = navkit.load_composition(str(steady_composition(tmp_path)), registry)
    used = composition_specs(composition)
    first = code_digests(used, registry)
    assert first == code_digests(used, registry)
    assert sorted(first) == ["navkit", DIST] and first["navkit"]["version"] == navkit.__version__
    assert first[DIST] == {"version": VERSION, "sha256": code_sha256(probe_plugin)}
    # An installed plugin the run does not use is no part of its identity.
    enhanced = navkit.load_composition("enhanced", registry)
    assert sorted(code_digests(composition_specs(enhanced), registry)) == ["navkit"]
    probe_plugin.write_text(PLUGIN_SOURCE + "\n# an edit\n")
    assert code_digests(used, registry)[DIST]["sha256"] == code_sha256(probe_plugin) != first[DIST]["sha256"]


def test_a_scenarios_motion_models_and_sensors_are_the_components_it_uses(registry):
    from navkit.sim.scenario import load_scenario

    scenario = load_scenario("case_i1", registry)
    assert [(s.kind, s.name) for s in scenario_specs(scenario)] == [
        ("motion_model", "constant_velocity"),
        ("sensor", "perfect"),
    ]
    inputs = run_inputs([scenario], [navkit.load_composition("conventional", registry)], registry)
    assert inputs["recordings"] == {} and sorted(inputs["code"]) == ["navkit"]


# --- old folders and damaged run.json ----------------------------------------------------------


def empty_room_run(tmp_path: Path, trials: int = 2, seed: int = 3) -> tuple[list[str], Path]:
    room = tmp_path / "empty_room.toml"
    room.write_text(EMPTY_SCENARIO)
    out = tmp_path / "out"
    return compare(room, out, "--no-external-plugins", trials=trials, seed=seed), out


@pytest.mark.slow
def test_a_folder_written_before_inputs_were_recorded_is_refused_with_the_remedy(tmp_path, capsys):
    argv, out = empty_room_run(tmp_path)
    assert main(argv) == 0
    document = json.loads((out / "run.json").read_text())
    for key in ("recordings", "code"):
        del document["identity"][key]
    (out / "run.json").write_text(json.dumps(document))
    log = (out / "trials.jsonl").read_bytes()
    err = refused(capsys, argv)
    assert "written by an earlier navkit" in err and "recordings and plugin code" in err and "--overwrite" in err
    assert (out / "trials.jsonl").read_bytes() == log


DAMAGES = {
    "truncated": lambda text: text[: len(text) // 2],
    "not JSON": lambda text: "garbage\n",
    "not an object": lambda text: "[1, 2]\n",
    "without an identity": lambda text: json.dumps({"state": "complete"}),
}


@pytest.mark.slow
@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_a_damaged_run_json_is_written_anew_and_the_saved_trials_are_kept(tmp_path, capsys, monkeypatch, damage):
    argv, out = empty_room_run(tmp_path)
    assert main(argv) == 0
    results = (out / "results.json").read_bytes()
    (out / "run.json").write_text(DAMAGES[damage]((out / "run.json").read_text()))
    ran = []
    real = experiments.run_trial
    monkeypatch.setattr(experiments, "run_trial", lambda task: ran.append(task) or real(task))
    capsys.readouterr()
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "run.json was damaged" in err and "all 2 trials saved in trials.jsonl prove themselves this command's" in err
    assert ran == []  # both trials came from the log
    assert (out / "results.json").read_bytes() == results
    document = json.loads((out / "run.json").read_text())
    assert document["state"] == "complete" and document["identity"]["trials"] == 2


@pytest.mark.slow
def test_a_damaged_run_json_beside_another_runs_trial_is_still_refused(tmp_path, capsys):
    argv, out = empty_room_run(tmp_path)
    assert main(argv) == 0
    (tmp_path / "b").mkdir()
    other_argv, _ = empty_room_run(tmp_path / "b", seed=4)
    assert main(other_argv) == 0
    lines = (out / "trials.jsonl").read_text().splitlines()
    foreign = (tmp_path / "b" / "out" / "trials.jsonl").read_text().splitlines()
    by_trial = {json.loads(line)["trial"]: line for line in foreign}
    (out / "trials.jsonl").write_text(lines[0] + "\n" + by_trial[2] + "\n")  # trial 2 of the seed-4 run
    (out / "run.json").write_text("{")
    before = {name: (out / name).read_bytes() for name in ("run.json", "trials.jsonl")}
    err = refused(capsys, argv)
    assert (
        "run.json is damaged" in err
        and "trials.jsonl line 2 holds trial 2 of another run" in err
        and "--overwrite" in err
    )
    assert {name: (out / name).read_bytes() for name in before} == before


def test_a_damaged_run_json_without_saved_trials_is_refused_naming_the_remedy(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.json").write_text("{")
    (out / "results.json").write_text("{}")
    argv, _ = empty_room_run(tmp_path)
    err = refused(capsys, argv)
    assert "run.json is damaged (not JSON" in err and "holds no saved trial that proves itself this command's" in err
    assert "--overwrite" in err and (out / "results.json").read_text() == "{}"


# --- validation before run.json ----------------------------------------------------------------


@pytest.mark.slow
def test_a_bad_scenario_leaves_no_record_and_the_fixed_command_runs_without_overwrite(tmp_path, capsys):
    room = tmp_path / "empty_room.toml"
    room.write_text(EMPTY_SCENARIO.replace("time_limit_s = 2.0", "time_limit_s = -2.0"))
    out = tmp_path / "out"
    argv = compare(room, out, "--no-external-plugins")
    err = refused(capsys, argv)
    assert "time_limit_s" in err
    assert not (out / "run.json").exists()
    room.write_text(EMPTY_SCENARIO)
    assert main(argv) == 0
    assert json.loads((out / "run.json").read_text())["state"] == "complete"


def test_a_bad_composition_leaves_no_record(tmp_path, capsys):
    room = tmp_path / "empty_room.toml"
    room.write_text(EMPTY_SCENARIO)
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[predictor]\nname = "linear"\n[planner]\nname = "dwa"\n[[cost_terms]]\nname = "heading"\nweight = -1.0\n'
    )
    out = tmp_path / "out"
    err = refused(capsys, compare(room, out, "--no-external-plugins", planners=(str(bad),)))
    assert f"{bad}: cost_terms[0].weight: expected a finite number >= 0, found -1.0" in err
    assert not (out / "run.json").exists()


@pytest.mark.slow
def test_a_bad_sweep_spec_leaves_no_record_and_the_fixed_spec_runs_without_overwrite(tmp_path, capsys):
    (tmp_path / "empty_room.toml").write_text(EMPTY_SCENARIO)
    spec = tmp_path / "spec.toml"
    text = (
        'scenario = "empty_room.toml"\nplanners = ["conventional"]\n[trials]\nseed = 1\ncount = 1\n'
        '[axes]\n"cost_terms.heading.weight" = [{}]\n'
    )
    spec.write_text(text.format("-0.5"))
    out = tmp_path / "out"
    argv = ["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet", "--no-external-plugins"]
    err = refused(capsys, argv)
    assert "cost_terms.heading.weight" in err and not (out / "run.json").exists()
    spec.write_text(text.format("0.5"))
    assert main(argv) == 0


# --- sweep --report checks every row -----------------------------------------------------------


def small_sweep(tmp_path: Path, trials: int = 2) -> tuple[list[str], Path]:
    (tmp_path / "empty_room.toml").write_text(EMPTY_SCENARIO)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'scenario = "empty_room.toml"\nplanners = ["conventional"]\n[trials]\nseed = 1\ncount = {trials}\n'
        '[axes]\n"cost_terms.heading.weight" = [0.5]\n'
    )
    out = tmp_path / "out"
    return ["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet", "--no-external-plugins"], out


def log_lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]


def write_log(out: Path, lines: list[dict]) -> None:
    (out / "episodes.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("tamper", "says"),
    [
        (lambda lines: lines + [lines[0]], "episodes.jsonl line 5 holds episode 0 a second time"),
        (lambda lines: lines + [dict(lines[0], episode=74)], "line 5 holds episode 74, which this run does not have"),
        (
            lambda lines: [lines[0], dict(lines[1], task=lines[0]["task"]), *lines[2:]],
            "line 2 holds episode 1 of another run",
        ),
        (
            lambda lines: [lines[0], {k: v for k, v in lines[1].items() if k != "task"}, *lines[2:]],
            "episode 1 without the task digest",
        ),
    ],
)
def test_report_refuses_a_foreign_repeated_or_out_of_range_row_by_name(tmp_path, capsys, tamper, says):
    argv, out = small_sweep(tmp_path)
    assert main(argv) == 0
    lines = log_lines(out)
    assert len(lines) == 4  # two points (the base and heading 0.5) x two trials
    summary = (out / "summary.md").read_bytes()
    assert main(["sweep", "--report", str(out)]) == 0  # the untouched folder reports
    write_log(out, tamper(lines))
    err = refused(capsys, ["sweep", "--report", str(out)])
    assert f"--report {out}: " in err and says in err and "the folder mixes runs" in err
    assert (out / "summary.md").read_bytes() == summary  # no report written from the mixed rows


@pytest.mark.slow
def test_report_of_a_folder_with_a_damaged_run_json_says_how_to_mend_it_and_the_rerun_does(tmp_path, capsys):
    argv, out = small_sweep(tmp_path)
    assert main(argv) == 0
    (out / "run.json").write_text("")
    err = refused(capsys, ["sweep", "--report", str(out)])
    assert "run.json is damaged (not JSON" in err and "run the sweep's command again" in err
    capsys.readouterr()
    assert main(argv) == 0
    assert "all 4 episodes saved in episodes.jsonl prove themselves this command's" in capsys.readouterr().err
    assert main(["sweep", "--report", str(out)]) == 0


@pytest.mark.slow
def test_a_sweeps_episode_proof_covers_its_inputs(tmp_path, capsys):
    argv, out = small_sweep(tmp_path)
    assert main(argv) == 0
    document = json.loads((out / "run.json").read_text())
    document["identity"]["code"]["navkit"]["sha256"] = "0" * 64  # as if navkit's code had been another
    (out / "run.json").write_text(json.dumps(document))
    # The rows' digests were made with the real code's: the report refuses them.
    err = refused(capsys, ["sweep", "--report", str(out)])
    assert "episodes.jsonl line 1 holds episode 0 of another run" in err
    err = refused(capsys, argv)  # and the resume names what changed
    assert f"the code of navkit changed (version {navkit.__version__})" in err and "000000" not in err


SCRIPT_WITH_ITS_OWN_COST_TERM = """
import sys
from dataclasses import dataclass
from pathlib import Path

import navkit
from navkit.plugin.components import CostTerm
from navkit.experiments.sweep.run import run_sweep
from navkit.experiments.sweep.spec import load_sweep_spec


@dataclass(frozen=True)
class Mine(CostTerm):
    name = "mine"
    unit = "1"

    def cost(self, context):
        return context.candidates[:, 0] * 0.0


class Plugin:
    @navkit.hookimpl
    def register_cost_terms(self):
        return [Mine]


folder = Path(sys.argv[1])
plugins = navkit.load_plugins(load_external=False, plugins=[Plugin()])
run = run_sweep(load_sweep_spec(folder / "spec.toml", plugins.registry), folder / "out", plugins.registry, jobs=1)
print(run.episodes)
"""


@pytest.mark.slow
def test_a_sweep_of_a_component_defined_in_the_users_script_digests_the_script(tmp_path):
    """``python script.py`` leaves __main__ without a spec; its code is the script's file.
    (Before: ValueError: __main__.__spec__ is None, a traceback.)"""
    import subprocess

    from conftest import SHORT_ROOM

    (tmp_path / "s.toml").write_text(SHORT_ROOM)
    (tmp_path / "c.toml").write_text('extends = "enhanced"\n[[cost_terms]]\nname = "mine"\nweight = 1.0\n')
    (tmp_path / "spec.toml").write_text(
        'scenario = "s.toml"\nplanners = ["c.toml"]\n[trials]\nseed = 1\ncount = 1\n'
        '[axes]\n"cost_terms.mine.weight" = [0.5, 1.0]\n'
    )
    script = tmp_path / "mine.py"
    script.write_text(SCRIPT_WITH_ITS_OWN_COST_TERM)
    done = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.strip() == "3", done.stderr  # the base and two values
    code = json.loads((tmp_path / "out" / "run.json").read_text())["identity"]["code"]
    # One file, the script: the digest is over the line "<name> <sha256 of its bytes>".
    line = f"mine.py {hashlib.sha256(script.read_bytes()).hexdigest()}\n"
    assert code["(in-process) __main__"]["sha256"] == hashlib.sha256(line.encode()).hexdigest()
