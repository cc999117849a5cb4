"""Recordings are checked as they are read: a recording that is not a clean ``obsmat`` file,
or a replay whose fixed start lies outside it, is refused with one line naming the file,
the line (or the key), what was expected and what was found, never read wrong, never a
traceback or a hang.

Every recording here is written by the test: rows ``frame id x 0 y 0 0 0``, 25 frames per
second and 10 frames between annotations (0.4 s) unless stated, so frame f is at t = f / 25 s.
The last test fuzzes the reader with hypothesis.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import navkit
from navkit.errors import ConfigError, NavkitError
from navkit.io.pedestrians import MAX_ABS_POSITION_M, Recording, read_obsmat
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario
from navkit_builtins.motion_models import Replay

ROOT = Path(__file__).resolve().parents[1]

#: The ETH/UCY files, which navkit does not ship: NAVKIT_PEDESTRIANS_DIR, or the folder
#: beside the checkout that docs/noise/accuracy.py reads. The test on them is skipped without.
PEDESTRIANS_DIR = Path(os.environ.get("NAVKIT_PEDESTRIANS_DIR", ROOT.parent / "shared" / "data" / "pedestrians"))


@pytest.fixture(scope="module")
def registry():
    return navkit.load_plugins(load_external=False).registry


def _rows(*rows: tuple[float, int, float, float]) -> str:
    return "".join(f"{f} {p} {x} 0 {y} 0 0 0\n" for f, p, x, y in rows)


# Pedestrian 1 walks along x over frames 0..100 (t = 0 .. 4 s), pedestrian 2 along y over
# frames 0..50 (t = 0 .. 2 s). Line k + 1 of the file is WALK[k].
WALK = [f"{f} 1 {f / 100} 0 1.0 0 0 0" for f in range(0, 110, 10)] + [
    f"{f} 2 5.0 0 {f / 100} 0 0 0" for f in range(0, 60, 10)
]


def _write(tmp_path: Path, lines: list[str] | str, name: str = "walk.txt") -> Path:
    path = tmp_path / name
    path.write_text(lines if isinstance(lines, str) else "\n".join(lines) + "\n")
    return path


def _refusal(path: Path, **read) -> str:
    with pytest.raises(ConfigError) as caught:
        read_obsmat(path, **({"frame_rate_hz": 25.0} | read))
    return str(caught.value)


def _with(line_number: int, text: str) -> list[str]:
    """WALK with line ``line_number`` (1-based) replaced by ``text``."""
    lines = list(WALK)
    lines[line_number - 1] = text
    return lines


# --- the cells -----------------------------------------------------------------------------


@pytest.mark.parametrize("cell", ["nan", "inf", "-inf", "NaN"])
def test_a_non_finite_cell_is_refused_naming_the_line_and_the_column(tmp_path, cell):
    # Line 3 is pedestrian 1 at frame 20; its fifth cell is pos_y.
    path = _write(tmp_path, _with(3, f"20 1 0.2 0 {cell} 0 0 0"))
    assert _refusal(path) == f"{path}: line 3, pos_y: expected a finite number, found {cell}"


def test_a_position_of_1e300_is_refused_as_beyond_the_bound(tmp_path):
    path = _write(tmp_path, _with(4, "30 1 1e300 0 1.0 0 0 0"))
    assert _refusal(path) == f"{path}: line 4, pos_x: expected a position of at most 100000 m in magnitude, found 1e300"


def test_the_position_bound_is_100_km_inclusive(tmp_path):
    # 1e5 m is accepted (pedestrian 1 at frame 30 is there), 100000.5 m is not.
    recording = read_obsmat(_write(tmp_path, _with(4, "30 1 -1e5 0 1.0 0 0 0")), frame_rate_hz=25.0)
    assert recording.tracks[0][1][3, 0] == -MAX_ABS_POSITION_M == -1e5
    path = _write(tmp_path, _with(4, "30 1 0.3 0 100000.5 0 0 0"), "far.txt")
    assert "line 4, pos_y: expected a position of at most 100000 m in magnitude, found 100000.5" in _refusal(path)


def test_a_velocity_beyond_1000_m_s_is_refused_though_it_is_not_replayed(tmp_path):
    path = _write(tmp_path, _with(2, "10 1 0.1 0 1.0 0 0 -2e3"))
    assert _refusal(path) == f"{path}: line 2, v_y: expected a velocity of at most 1000 m/s in magnitude, found -2e3"


@pytest.mark.parametrize(
    "line, column, found, bound",
    [
        ("2.5 1 0.0 0 1.0 0 0 0", "frame", "2.5", 10**9),
        ("-10 1 0.0 0 1.0 0 0 0", "frame", "-10", 10**9),
        ("0 1.5 0.0 0 1.0 0 0 0", "pedestrian_id", "1.5", 10**9),
        ("0 2e9 0.0 0 1.0 0 0 0", "pedestrian_id", "2e9", 10**9),
    ],
)
def test_a_frame_or_id_that_is_no_whole_number_in_range_is_refused(tmp_path, line, column, found, bound):
    # An id of 1.5 used to be read as 1: a second position of pedestrian 1 at frame 0.
    path = _write(tmp_path, _with(1, line))
    assert _refusal(path) == f"{path}: line 1, {column}: expected a whole number from 0 to {bound}, found {found}"


@pytest.mark.parametrize("cell", ["abc", "1_0", "0x10", "1,5", "\u0661"])
def test_a_cell_that_is_no_decimal_number_is_refused_not_a_numpy_traceback(tmp_path, cell):
    # 1_0 and the Arabic-Indic digit are numbers to Python's float(), not to the format.
    path = _write(tmp_path, _with(6, f"50 1 {cell} 0 1.0 0 0 0"))
    assert _refusal(path) == f"{path}: line 6, pos_x: expected a decimal number, found {cell!r}"


@pytest.mark.parametrize("line, cells", [("20 1 0.2 0 1.0 0 0", 7), ("20 1 0.2 0 1.0 0 0 0 9", 9), ("20", 1)])
def test_a_row_of_the_wrong_number_of_cells_is_refused_naming_the_line(tmp_path, line, cells):
    path = _write(tmp_path, _with(3, line))
    assert _refusal(path) == (
        f"{path}: line 3: expected 8 numbers (frame pedestrian_id pos_x pos_z pos_y v_x v_z v_y), found {cells} cells"
    )


@pytest.mark.parametrize("text", ["", "\n\n  \n", "# frame id x z y vx vz vy\n"])
def test_a_recording_without_a_row_is_refused_without_numpys_warning(tmp_path, text):
    path = _write(tmp_path, text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "input contained no data" used to come first
        message = _refusal(path)
    assert (
        message == f"{path}: expected rows of 8 numbers (frame pedestrian_id pos_x pos_z pos_y v_x v_z v_y), found none"
    )


def test_a_recording_that_is_not_utf8_text_is_refused_naming_the_byte(tmp_path):
    path = tmp_path / "binary.txt"
    path.write_bytes(b"0 1 0 0 0 0 0 0\n\xff\xfe")  # 16 bytes of text, then 0xff at offset 16
    assert (
        _refusal(path)
        == f"{path}: expected a text file of numbers, found byte 0xff at offset 16, which is not UTF-8 text"
    )


def test_comments_blank_lines_and_crlf_line_ends_are_read_and_lines_count_them(tmp_path):
    # Line 1 a comment, line 2 blank, lines 3-4 rows (CRLF), line 5 a row with a comment,
    # line 6 a NaN: the message counts every line.
    text = (
        "# people\r\n\r\n0 1 0.0 0 1.0 0 0 0\r\n10 1 0.4 0 1.0 0 0 0\r\n"
        "20 1 0.8 0 1.0 0 0 0 # ok\r\n30 1 nan 0 1.0 0 0 0\r\n"
    )
    path = _write(tmp_path, text)
    assert "line 6, pos_x: expected a finite number, found nan" in _refusal(path)
    recording = read_obsmat(_write(tmp_path, text.rsplit("30 1", 1)[0], "fine.txt"), frame_rate_hz=25.0)
    times, xy = recording.tracks[0]
    np.testing.assert_array_equal(times, [0.0, 0.4, 0.8])
    np.testing.assert_array_equal(xy[:, 0], [0.0, 0.4, 0.8])


# --- one row per (frame, pedestrian), and the order of the rows ---------------------------


def test_two_rows_of_one_pedestrian_at_one_frame_are_refused_naming_both_lines(tmp_path):
    # Pedestrian 2 at frame 20 is line 14; the copy that would jump it to (99, 99) is line 18.
    path = _write(tmp_path, WALK + ["20 2 99.0 0 99.0 0 0 0"])
    assert _refusal(path) == (
        f"{path}: lines 14 and 18: both annotate pedestrian 2 at frame 20: "
        "expected at most one row per (frame, pedestrian_id)"
    )


def test_of_three_rows_at_one_frame_the_first_two_are_named(tmp_path):
    # Pedestrian 1 at frame 0 is line 1, again on lines 18 and 19: lines 1 and 18 are named.
    path = _write(tmp_path, WALK + ["0 1 3.0 0 3.0 0 0 0", "0 1 4.0 0 4.0 0 0 0"])
    assert "lines 1 and 18: both annotate pedestrian 1 at frame 0" in _refusal(path)


def test_two_pedestrians_at_one_frame_are_no_repeat(tmp_path):
    recording = read_obsmat(_write(tmp_path, WALK), frame_rate_hz=25.0)
    assert recording.ids.tolist() == [1, 2] and [len(t) for t, _ in recording.tracks] == [11, 6]


def test_rows_in_any_order_are_read_with_each_pedestrians_frames_strictly_increasing(tmp_path):
    # zara01 and zara02 list their rows by pedestrian, not by frame; here pedestrian 1's
    # rows come at frames 20, 0, 10 and pedestrian 2's in between.
    path = _write(
        tmp_path, _rows((20, 1, 2.0, 0.0), (10, 2, 7.0, 7.0), (0, 1, 0.0, 0.0), (0, 2, 5.0, 5.0), (10, 1, 1.0, 0.0))
    )
    recording = read_obsmat(path, frame_rate_hz=25.0)
    (t1, xy1), (t2, xy2) = recording.tracks
    np.testing.assert_array_equal(t1, [0.0, 0.4, 0.8])  # frames 0, 10, 20 at 25 Hz
    np.testing.assert_array_equal(xy1[:, 0], [0.0, 1.0, 2.0])
    np.testing.assert_array_equal(t2, [0.0, 0.4])
    np.testing.assert_array_equal(xy2, [[5.0, 5.0], [7.0, 7.0]])


# --- the file itself -----------------------------------------------------------------------


def _read_in_a_thread(path: Path) -> BaseException | Recording | None:
    """What read_obsmat gives, or None if it had not returned after 20 s (a hang)."""
    result: dict[str, BaseException | Recording] = {}

    def read() -> None:
        try:
            result["value"] = read_obsmat(path, frame_rate_hz=25.0)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            result["value"] = exc

    worker = threading.Thread(target=read, daemon=True)
    worker.start()
    worker.join(timeout=20)
    return result.get("value")


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "people.txt"
    os.mkfifo(fifo)
    error = _read_in_a_thread(fifo)
    assert error is not None, "reading a FIFO hung"
    assert (
        isinstance(error, ConfigError)
        and str(error) == f"{fifo}: expected a regular recording file, found a FIFO, socket or device"
    )


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_dev_zero_is_refused_without_reading_it():
    error = _read_in_a_thread(Path("/dev/zero"))
    assert error is not None, "reading /dev/zero did not stop"
    assert (
        isinstance(error, ConfigError)
        and str(error) == "/dev/zero: expected a regular recording file, found a FIFO, socket or device"
    )


def test_a_recording_over_256_mib_is_refused_before_it_is_read(tmp_path):
    path = tmp_path / "huge.txt"
    with open(path, "wb") as fh:
        fh.truncate(256 * 1024 * 1024 + 1)  # sparse: 268435457 bytes of size, no disk
    assert _refusal(path) == f"{path}: expected a recording file of at most 268435456 bytes, found 268435457"


def test_a_directory_and_a_missing_file_are_refused_by_name(tmp_path):
    assert _refusal(tmp_path) == f"{tmp_path}: expected a recording file, found a directory"
    assert _refusal(tmp_path / "nobody.txt") == f"{tmp_path / 'nobody.txt'}: no such file"


def test_an_id_asked_for_beyond_any_integer_is_not_in_the_recording_not_an_overflow(tmp_path):
    path = _write(tmp_path, WALK)
    assert (
        _refusal(path, pedestrians=[1, 2**70])
        == f"{path}: pedestrian {2**70} is not in the recording (its 2 ids run from 1 to 2)"
    )


def test_a_frame_rate_that_makes_a_frame_an_infinite_time_is_refused(tmp_path):
    # 100 / 1e-310 overflows: frame 100 would be at t = inf.
    path = _write(tmp_path, WALK)
    assert (
        _refusal(path, frame_rate_hz=1e-310)
        == f"{path}: frame_rate_hz: a frame rate of 1e-310 Hz makes frame 100 an infinite time: "
        "expected a video's frame rate"
    )


# --- the replay's start --------------------------------------------------------------------


def _replay(tmp_path: Path, times_s, **params) -> np.ndarray:
    return Replay(file="walk.txt", frame_rate_hz=25.0, **params).generate(
        None, np.asarray(times_s, dtype=float), None, scenario_dir=str(tmp_path)
    )


def test_a_start_after_the_recordings_end_is_refused_naming_the_span(tmp_path):
    # The recording spans frames 0..100, t = 0 to 4 s; a start at 4.4 s replays nobody.
    path = _write(tmp_path, WALK)
    with pytest.raises(ConfigError) as caught:
        _replay(tmp_path, [0.0, 0.1], start_s=4.4)
    assert str(caught.value) == (
        f"{path}: start_s: 4.4 s is after the last annotation: expected a start inside the recording's annotated span, "
        "t = 0 to 4 s (frames 0 to 100 at 25 Hz)"
    )


def test_a_start_before_the_recordings_first_annotation_is_refused_given_or_left_out(tmp_path):
    # Frames 50..150 at 25 Hz: t = 2 to 6 s.
    path = _write(tmp_path, [f"{f} 1 0.0 0 0.0 0 0 0" for f in range(50, 160, 10)])
    with pytest.raises(
        ConfigError,
        match=re.escape(
            "start_s: 1 s is before the first annotation: expected a start inside "
            "the recording's annotated span, t = 2 to 6 s (frames 50 to 150 at 25 Hz)"
        ),
    ):
        _replay(tmp_path, [0.0, 0.1], start_s=1.0)
    with pytest.raises(ConfigError) as caught:
        _replay(tmp_path, [0.0, 0.1])
    assert str(caught.value).startswith(
        f"{path}: start_s: left out, so the start is 0 s, which is before the first annotation"
    )


def test_the_span_is_that_of_the_replayed_pedestrians(tmp_path):
    # Pedestrian 2 alone ends at frame 50, t = 2 s: a start at 3 s, inside pedestrian 1's, is refused.
    _write(tmp_path, WALK)
    with pytest.raises(
        ConfigError,
        match=re.escape(
            "3 s is after the last annotation: expected a start inside the replayed "
            "pedestrians' annotated span, t = 0 to 2 s"
        ),
    ):
        _replay(tmp_path, [0.0, 0.1], start_s=3.0, pedestrians=(2,))


def test_a_start_on_the_first_or_last_annotation_is_inside(tmp_path):
    _write(tmp_path, WALK)
    # At t = 4 s only pedestrian 1 is annotated (its last, at x = 1.0); 0.1 s later nobody.
    at_end = _replay(tmp_path, [0.0, 0.1], start_s=4.0)
    np.testing.assert_array_equal(at_end, [[[1.0, 1.0], [np.nan, np.nan]]])
    at_start = _replay(tmp_path, [0.0, 0.1], start_s=0.0)
    np.testing.assert_allclose(at_start, [[[0.0, 1.0], [0.025, 1.0]], [[5.0, 0.0], [5.0, 0.025]]], atol=1e-12)


def test_a_start_inside_the_recording_where_nobody_is_annotated_gives_a_group_without_obstacles(tmp_path):
    # Pedestrian 1 over t = 0 .. 2 s (frames 0..50), pedestrian 2 over 10 .. 12 s (250..300):
    # the episode from 4 s for 2 s has nobody; not refused, no obstacles.
    rows = [(f, 1, 0.0, 0.0) for f in range(0, 60, 10)] + [(f, 2, 1.0, 1.0) for f in range(250, 310, 10)]
    _write(tmp_path, _rows(*rows))
    positions = _replay(tmp_path, 0.1 * np.arange(21), start_s=4.0)
    assert positions.shape == (0, 21, 2)


def _scenario(tmp_path: Path, motion: str) -> Path:
    path = tmp_path / "people.toml"
    path.write_text(f"""time_limit_s = 1.0
[arena]
x = [-1.0, 10.0]
y = [-1.0, 10.0]
[robot]
start = [0.5, 3.0]
goal = [9.0, 3.0]
[[obstacles]]
motion = {{ name = "replay", file = "walk.txt", {motion} }}
""")
    return path


def test_a_scenarios_start_past_the_end_is_refused_when_the_first_trials_motion_is_generated(tmp_path, registry):
    recording = _write(tmp_path, WALK)
    scenario = load_scenario(_scenario(tmp_path, "annotation_step_s = 0.4, start_s = 100.0"), registry)
    with pytest.raises(ConfigError) as caught:
        generate_obstacle_motion(scenario, registry, scenario.seed)
    assert (caught.value.source, caught.value.key_path) == (str(recording), "start_s")
    assert "100 s is after the last annotation" in str(caught.value) and "t = 0 to 4 s" in str(caught.value)


# --- the command line ----------------------------------------------------------------------


def _navkit(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "navkit", *args], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )


@pytest.mark.parametrize(
    "recording, motion, message",
    [
        (
            WALK + ["20 2 99.0 0 99.0 0 0 0"],
            "annotation_step_s = 0.4",
            "lines 14 and 18: both annotate pedestrian 2 at frame 20: "
            "expected at most one row per (frame, pedestrian_id)",
        ),
        (
            _with(3, "20 1 nan 0 1.0 0 0 0"),
            "annotation_step_s = 0.4",
            "line 3, pos_x: expected a finite number, found nan",
        ),
        (WALK, "annotation_step_s = 0.4, start_s = 100.0", "start_s: 100 s is after the last annotation"),
    ],
    ids=["repeated_row", "nan", "start_past_the_end"],
)
def test_navkit_run_refuses_a_bad_recording_in_one_line_with_status_2(tmp_path, recording, motion, message):
    path = _write(tmp_path, recording)
    done = _navkit(
        tmp_path,
        "run",
        str(_scenario(tmp_path, motion)),
        "--planner",
        "enhanced",
        "--out",
        str(tmp_path / "out"),
        "--quiet",
    )
    assert (done.returncode, done.stdout) == (2, "")
    assert (
        done.stderr.count("\n") == 1 and done.stderr.startswith(f"navkit: error: {path}: ") and message in done.stderr
    )


def test_navkit_compare_refuses_a_fifo_recording_in_one_line_without_hanging(tmp_path):
    os.mkfifo(tmp_path / "walk.txt")
    done = _navkit(
        tmp_path,
        "compare",
        str(_scenario(tmp_path, "annotation_step_s = 0.4")),
        "--planners",
        "enhanced",
        "--trials",
        "2",
        "--out",
        str(tmp_path / "out"),
        "--quiet",
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    # Refused where the run's identity digests the files its components read, before run.json.
    assert f"{tmp_path / 'walk.txt'}: expected a regular data file, found a FIFO, socket or device" in done.stderr
    assert not (tmp_path / "out" / "run.json").exists()


# --- the real recordings -------------------------------------------------------------------


def _reading_before_the_checks(path: Path, rate: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The tracks as navkit read them before it checked recordings: numpy's loadtxt, each
    pedestrian's rows sorted by frame (stable)."""
    data = np.loadtxt(path, ndmin=2)
    tracks = []
    for i in np.unique(data[:, 1].astype(np.int64)):
        rows = np.flatnonzero(data[:, 1].astype(np.int64) == i)
        rows = rows[np.argsort(data[rows, 0], kind="stable")]
        tracks.append((data[rows, 0] / rate, data[rows][:, [2, 4]]))
    return tracks


@pytest.mark.parametrize(
    "name, rate", [("eth", 15.0), ("hotel", 25.0), ("univ", 25.0), ("zara01", 25.0), ("zara02", 25.0)]
)
def test_the_eth_and_ucy_recordings_read_to_the_same_arrays_as_before(name, rate):
    path = PEDESTRIANS_DIR / f"{name}.obsmat.txt"
    if not path.is_file():
        pytest.skip(f"no {path} (set NAVKIT_PEDESTRIANS_DIR to the ETH/UCY folder)")
    recording = read_obsmat(path, annotation_step_s=0.4)
    before = _reading_before_the_checks(path, rate)
    assert recording.frame_rate_hz == pytest.approx(rate) and len(recording.tracks) == len(before)
    for (times, xy), (times_before, xy_before) in zip(recording.tracks, before, strict=True):
        assert times.tobytes() == times_before.tobytes() and xy.tobytes() == xy_before.tobytes()


# --- fuzz ----------------------------------------------------------------------------------


_BAD_CELLS = [
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e400",
    "100000.5",
    "2.5",
    "-1",
    "abc",
    "1_0",
    "0x1",
    "",
    "#",
    "\x00",
    "1e",
    "..",
    "\u0661",
]


@st.composite
def _recordings(draw: st.DrawFn) -> bytes:
    """A valid recording (1-4 pedestrians, 1-6 annotations each), then 0-3 mutations: a cell
    replaced, a row repeated, rows swapped, a cell dropped or added, a line of junk, CRLF
    line ends, the text cut short."""
    rows: list[list[str]] = []
    for pid in draw(st.lists(st.integers(0, 50), min_size=1, max_size=4, unique=True)):
        frame = draw(st.integers(0, 40))
        for _ in range(draw(st.integers(1, 6))):
            x, y = (draw(st.floats(-20, 20, allow_nan=False)) for _ in range(2))
            rows.append([str(frame), str(pid), repr(x), "0", repr(y), "0", "0", "0"])
            frame += draw(st.integers(1, 12))
    for _ in range(draw(st.integers(0, 3))):
        r = draw(st.integers(0, len(rows) - 1))
        kind = draw(st.sampled_from(["cell", "repeat", "swap", "drop", "add", "junk"]))
        if kind == "cell":
            rows[r][draw(st.integers(0, len(rows[r]) - 1))] = draw(st.sampled_from(_BAD_CELLS) | st.text(max_size=6))
        elif kind == "repeat":
            rows.insert(draw(st.integers(0, len(rows))), list(rows[r]))
        elif kind == "swap":
            s = draw(st.integers(0, len(rows) - 1))
            rows[r], rows[s] = rows[s], rows[r]
        elif kind == "drop" and rows[r]:
            rows[r].pop(draw(st.integers(0, len(rows[r]) - 1)))
        elif kind == "add":
            rows[r].append(draw(st.sampled_from(["0", "1.5", "x"])))
        else:
            rows.insert(r, [draw(st.text(max_size=12))])
    text = ("\r\n" if draw(st.booleans()) else "\n").join(" ".join(row) for row in rows)
    data = text.encode("utf-8", "surrogatepass")
    if draw(st.booleans()):
        data = data[: draw(st.integers(0, len(data)))]
    return data


def _reference(data: bytes) -> list[tuple[int, float, float, float]] | None:
    """(id, frame, x, y) of every row, parsed with Python's float(); None when the text is
    not one of plain rows of 8 finite numbers (then the oracle has no say)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    out = []
    for line in text.replace("\r\n", "\n").split("\n"):
        cells = line.split()
        if not cells:
            continue
        if len(cells) != 8 or any(not re.fullmatch(r"[0-9eE.+-]+", c) for c in cells):
            return None
        try:
            f, p, x, _, y, *_ = (float(c) for c in cells)
        except ValueError:
            return None
        out.append((int(p), f, x, y))
    return out


def _check(recording: Recording, data: bytes, rate: float) -> None:
    """The invariants of a recording read: sorted unique ids, each track finite, within the
    bound, its times strictly increasing; and, where the oracle has a say, every row."""
    assert (
        recording.ids.dtype == np.int64
        and np.all(np.diff(recording.ids) > 0)
        and len(recording.tracks) == len(recording.ids)
    )
    for times, xy in recording.tracks:
        assert times.ndim == 1 and xy.shape == (times.size, 2) and times.size >= 1
        assert np.isfinite(times).all() and np.isfinite(xy).all() and np.all(np.abs(xy) <= MAX_ABS_POSITION_M)
        assert np.all(np.diff(times) > 0)
    reference = _reference(data)
    if reference is not None:
        read = sorted(
            (int(i), float(t), float(x), float(y))
            for i, (times, xy) in zip(recording.ids, recording.tracks, strict=True)
            for t, (x, y) in zip(times, xy, strict=True)
        )
        assert read == sorted((p, f / rate, x, y) for p, f, x, y in reference)


@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=_recordings() | st.binary(max_size=200), by_step=st.booleans())
def test_the_reader_reads_a_recording_that_keeps_every_rule_or_raises_navkits_error(tmp_path, data, by_step):
    path = tmp_path / "fuzz.txt"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy warning is a failure too
        try:
            recording = read_obsmat(path, **({"annotation_step_s": 0.4} if by_step else {"frame_rate_hz": 25.0}))
        except NavkitError:
            return
    _check(recording, data, recording.frame_rate_hz)


@pytest.mark.parametrize(
    "recording, motion, message",
    [
        (
            _with(3, "20 1 nan 0 1.0 0 0 0"),
            "annotation_step_s = 0.4",
            "line 3, pos_x: expected a finite number, found nan",
        ),
        (WALK, "annotation_step_s = 0.4, start_s = 100.0", "start_s: 100 s is after the last annotation"),
    ],
    ids=["nan", "start_past_the_end"],
)
def test_compare_refuses_a_bad_recording_before_run_json_and_runs_once_it_is_mended(
    tmp_path, recording, motion, message
):
    """Before, compare wrote run.json, then trial 1 refused the recording; the mended recording
    then had another digest, so the rerun was refused as another run's."""
    path = _write(tmp_path, recording)
    scenario = _scenario(tmp_path, motion)
    argv = (
        "compare",
        str(scenario),
        "--planners",
        "enhanced",
        "--trials",
        "1",
        "--out",
        str(tmp_path / "out"),
        "--quiet",
    )
    done = _navkit(tmp_path, *argv)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert f"{scenario}: obstacles[0].motion: motion model 'replay' reads {path}: {message}" in done.stderr
    assert not (tmp_path / "out" / "run.json").exists()
    _write(tmp_path, WALK)
    scenario.write_text(scenario.read_text().replace(", start_s = 100.0", ""))
    mended = _navkit(tmp_path, *argv)
    assert mended.returncode == 0, mended.stderr
