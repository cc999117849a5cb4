"""Long commands show progress with an ETA, end by saying what they wrote where, and
``navkit run`` says when and with which obstacle a collision happened."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from navkit.cli.main import main
from navkit.experiments.progress import LINE_EVERY_S, REDRAW_EVERY_S, Progress

# A robot driving straight at a still obstacle: nothing stops it (no constraint), and its
# terms want speed and the goal straight ahead.
STILL_AHEAD = """
name = "still_ahead"
seed = 1
control_period_s = 0.1
time_limit_s = 10.0
[arena]
x = [-1.0, 12.0]
y = [-3.0, 3.0]
[robot]
start = [0.0, 0.0]
goal = [10.0, 0.0]
[[obstacles]]
positions = [[3.0, 0.0]]
radius_m = 0.15
motion = { name = "constant_velocity", velocity_m_s = [0.0, 0.0] }
"""
HEADLONG = """
[predictor]
name = "static"
[selector]
name = "dwa"
[[cost_terms]]
name = "velocity"
weight = 1.0
[[cost_terms]]
name = "heading"
weight = 1.0
"""


@pytest.fixture
def headlong(tmp_path: Path) -> tuple[str, str]:
    (tmp_path / "still_ahead.toml").write_text(STILL_AHEAD)
    (tmp_path / "headlong.toml").write_text(HEADLONG)
    return str(tmp_path / "still_ahead.toml"), str(tmp_path / "headlong.toml")


def expected_contact_s() -> float:
    """By hand: from rest the robot gains a * dt = 0.15 m/s a tick up to v_max = 1.5 m/s
    (tick 10) and drives each tick's speed throughout the tick. After 10 ticks it has gone
    0.01 * 0.15 * (1 + ... + 10) = 0.825 m, then 0.15 m a tick. Surfaces meet when the
    centre reaches 3.0 - 0.15 - 0.1 = 2.75 m: after 22 ticks it is at 2.625 m, so during
    tick 23, (2.75 - 2.625) / 0.15 of the way through."""
    x, v, ticks = 0.0, 0.0, 0
    while x + min(v + 0.15, 1.5) * 0.1 < 2.75:
        v = min(v + 0.15, 1.5)
        x += v * 0.1
        ticks += 1
    v = min(v + 0.15, 1.5)
    return (ticks + (2.75 - x) / (v * 0.1)) * 0.1


def test_run_says_when_and_with_which_obstacle_it_collided(headlong, tmp_path, capsys):
    scenario, planner = headlong
    assert abs(expected_contact_s() - 2.2833) < 1e-3
    assert (
        main(
            ["run", scenario, "--planner", planner, "--out", str(tmp_path / "out"), "--quiet", "--no-external-plugins"]
        )
        == 0
    )
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("still_ahead / headlong / seed 1: collision")
    assert (
        out[1] == f"collision with obstacle 0 at {expected_contact_s():.2f} s "
        "(robot at 1.50 m/s, obstacle closing at 0.00 m/s)"
    )
    assert [line for line in out if line.startswith("wrote ")] == [
        f"wrote {tmp_path / 'out' / name}" for name in ("episode.json", "timing.json", "trace.npz", "trajectory.png")
    ]


def test_run_shows_ticks_and_gif_frames_and_quiet_shows_nothing(headlong, tmp_path, capsys):
    scenario, planner = headlong
    assert (
        main(["run", scenario, "--planner", planner, "--out", str(tmp_path / "a"), "--gif", "--no-external-plugins"])
        == 0
    )
    captured = capsys.readouterr()
    err = captured.err.splitlines()
    ticks = json.loads((tmp_path / "a" / "episode.json").read_text())["ticks"]
    # not a terminal: the first and the last state of each display
    assert err[0] == "1/100 ticks" and err[1].startswith(f"{ticks}/{ticks} ticks") and " in " in err[1]
    assert "GIF frames" in err[-1] and " in " in err[-1]
    assert f"wrote {tmp_path / 'a' / 'trajectory.gif'}" in captured.out
    assert (
        main(["run", scenario, "--planner", planner, "--out", str(tmp_path / "b"), "--quiet", "--no-external-plugins"])
        == 0
    )
    assert capsys.readouterr().err == ""


def test_predict_eval_shows_progress_and_writes_its_document(tmp_path, capsys):
    out = tmp_path / "scores.json"
    argv = [
        "predict-eval",
        "head_on",
        "--predictors",
        "linear",
        "--trials",
        "2",
        "--horizon-s",
        "0.5",
        "--out",
        str(out),
        "--no-external-plugins",
    ]
    assert main(argv) == 0
    captured = capsys.readouterr()
    last = captured.err.splitlines()[-1]
    done, total = last.split()[0].split("/")
    assert done == total and last.split()[1] == "ticks"
    assert captured.out.splitlines()[-1] == f"wrote {out}"
    assert json.loads(out.read_text())["predictors"][0]["predictor"] == "linear"


def test_predict_eval_without_out_says_it_wrote_nothing_and_keeps_its_json_clean(capsys):
    base = [
        "predict-eval",
        "head_on",
        "--predictors",
        "linear",
        "--trials",
        "1",
        "--horizon-s",
        "0.5",
        "--quiet",
        "--no-external-plugins",
    ]
    assert main(base) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "wrote nothing: give --out FILE to keep the scores"
    assert main([*base, "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["predictors"][0]["predictor"] == "linear"  # nothing but the document
    assert captured.err == "wrote nothing: give --out FILE to keep the scores\n"


def test_benchmark_shows_progress_and_says_what_it_wrote(tmp_path, capsys):
    report = tmp_path / "bench.json"
    argv = [
        "benchmark",
        "--presets",
        "conventional",
        "--obstacles",
        "2",
        "--ticks",
        "3",
        "--json",
        str(report),
        "--no-external-plugins",
    ]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines()[-1] == f"wrote {report}" and report.is_file()
    assert "ticks" in captured.err.splitlines()[-1] and " in " in captured.err.splitlines()[-1]
    assert (
        main(
            [
                "benchmark",
                "--presets",
                "conventional",
                "--obstacles",
                "2",
                "--ticks",
                "3",
                "--quiet",
                "--no-external-plugins",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out.splitlines()[-1] == "wrote nothing: give --json FILE to keep the report"


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("stream, every", [(io.StringIO, LINE_EVERY_S), (Terminal, REDRAW_EVERY_S)])
def test_progress_called_every_tick_writes_at_most_once_per_interval(stream, every):
    clock = [0.0]
    out = stream()
    progress = Progress("ticks", out, clock=lambda: clock[0])
    total = 2000
    for done in range(1, total + 1):
        clock[0] = done * 0.01  # 100 ticks a second: 20 s in all
        progress(done, total)
    writes = out.getvalue().count("\n") if stream is io.StringIO else out.getvalue().count("\r")
    # the first call, then one per interval over 20 s (an interval ends at the first call at
    # least `every` after the last write: within one 0.01 s step of it), then the last
    assert writes <= 2 + int(20.0 / every)
    assert writes >= int(20.0 / (every + 0.01)) - 1
    assert out.getvalue().replace("\x1b[K", "").rstrip().endswith("2000/2000 ticks  100/s  in 20 s")


# --- a local pool's ticks ----------------------------------------------------------------------


def test_the_tick_board_shows_the_episode_that_has_run_longest_and_forgets_one_that_ended():
    from navkit.experiments.progress import TickBoard

    board = TickBoard(2)
    first, second = board.claim(), board.claim()
    assert (first, second) == (0, 1) and board.claim() == 0  # a restarted pool's third worker reuses slot 0
    assert board.longest() is None  # no worker inside an episode
    board.post(first, "trial 1, enhanced", 3, 50)
    board.post(second, "trial 2, enhanced", 40, 50)
    assert board.longest() == ("trial 1, enhanced", 3, 50)  # began first, though the other is further on
    board.post(first, "trial 1, enhanced", 4, 50)  # the same episode goes on: still the oldest
    assert board.longest() == ("trial 1, enhanced", 4, 50)
    board.clear(first)
    assert board.longest() == ("trial 2, enhanced", 40, 50)
    board.post(first, "trial 3, enhanced", 1, 50)  # a new episode in slot 0 began after trial 2's
    assert board.longest() == ("trial 2, enhanced", 40, 50)
    board.clear(second)
    assert board.longest() == ("trial 3, enhanced", 1, 50)
    long_name = "episode 7 (" + "x" * 500 + ")"
    board.post(second, long_name, 2, 9)  # a description longer than the slot is cut, not spilled over
    board.clear(first)
    assert board.longest() == (long_name.encode()[:160].decode(), 2, 9)


def _post_for_ever(board) -> None:
    ticks = 0
    while True:
        ticks += 1
        board.post(0, f"trial {ticks % 7}, enhanced", ticks, 10**9)


def test_a_worker_killed_while_it_posts_never_stops_the_parent():
    """A worker is killed wherever it is, mid-post too; the board holds no lock it could
    leave taken, so the parent's look at it returns, and a cleared board shows nothing of
    the worker that has gone. (A shared lock left taken once stopped the parent for good.)"""
    import multiprocessing
    import os
    import signal
    import time

    from navkit.experiments.progress import TickBoard

    for _ in range(10):
        board = TickBoard(1)
        assert board.claim() == 0
        worker = multiprocessing.get_context("fork").Process(target=_post_for_ever, args=(board,))
        worker.start()
        deadline = time.monotonic() + 30
        while board.longest() is None and time.monotonic() < deadline:
            time.sleep(0.001)
        os.kill(worker.pid, signal.SIGKILL)
        worker.join()
        seen = board.longest()  # returns, whatever state the slot was left in
        assert seen is None or (seen[0].startswith("trial ") and seen[2] == 10**9)
        board.clear()
        assert board.longest() is None
        board.post(0, "trial 1, enhanced", 1, 50)  # the slot works again for the next worker
        assert board.longest() == ("trial 1, enhanced", 1, 50)


# --- the time left -----------------------------------------------------------------------------


def test_the_first_eta_is_not_extrapolated_from_the_start_up_and_the_first_burst():
    # Two workers that take 5 s to start, then finish an episode each every second, side by
    # side: the episodes end in pairs at 6, 7, ..., 25 s, 40 in all.
    clock = [0.0]
    stream = Terminal()  # every status is drawn (at most every 0.1 s, and the pairs are 1 s apart)
    progress = Progress("episodes", stream, clock=lambda: clock[0])
    progress(0, 40)
    shown = []
    for done in range(1, 41):
        clock[0] = 5.0 + (done + 1) // 2  # 1 and 2 at 6 s, 3 and 4 at 7 s, ...
        progress(done, 40)
        shown.append((clock[0], done, stream.getvalue().split("] ")[-1].replace("\x1b[K", "").strip()))
    # A rate taken from the start would say 39 x 6 s = 3 min 54 s at the first episode, for 19 s.
    assert shown[0][2] == "1/40 episodes  ETA estimating..."
    etas = [(t, done, line.split("ETA ")[1]) for t, done, line in shown if "ETA " in line]
    estimated = [(t, done, text) for t, done, text in etas if text != "estimating..."]
    # Estimating until 3 more episodes over at least 5 s after the first (at 6 s): from 11 s on.
    assert {t for t, _, text in etas if text == "estimating..."} == {6.0, 7.0, 8.0, 9.0, 10.0}
    assert estimated and estimated[0][0] == 11.0
    for t, done, text in estimated:
        left = 25.0 - t  # the last pair ends at 25 s
        seconds = float(text.removesuffix(" s"))
        assert abs(seconds - left) <= 0.25 * left + 1.0, (t, done, text)
    assert shown[-1][2] == "40/40 episodes  1.60/s  in 25 s"  # 40 in 25 s, start-up included
