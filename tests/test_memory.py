"""The planning loop's memory stays flat however long an episode runs (docs/memory.md).

tracemalloc follows every Python and NumPy allocation. An observer's ``tick`` hook (the
lifecycle hook run_episode calls once per tick) reads the peak of traced memory at the
episode's half-way tick and resets it, so the episode's first and second halves each have
their own peak, both above the memory traced when the episode started. Anything kept per
tick (a list of per-tick values, a trace in memory) raises the second half's peak above the
first's by what it keeps; the first half's peak already holds everything an episode
allocates once (the planner's arrays, the trace's write buffer, the histogram of planning
times), so flat means: second half's peak <= first half's + MARGIN_BYTES, and a 10,000-tick
episode's peak <= a 1,000-tick one's + MARGIN_BYTES.

MARGIN_BYTES = 16 KiB is 3.3 bytes per tick over a 5,000-tick half: the lists of per-tick
values this replaced kept 72 bytes per tick (planning time and omega each as a float object
and a pointer, a pointer per no-admissible flag), the trace in memory about 1.7 kB per tick
for three obstacles (docs/memory.md). What the margin absorbs: a dict or free list of the
interpreter resizing once, NumPy's small caches; the measured halves differ by 2 kB at most.

Ten thousand ticks of a real planner take minutes under tracemalloc, so the long episodes
drive run_episode's loop with Stub, a planner that does what the loop needs of one (a
command, an explanation's admissible flags, a prediction of every observed obstacle over
the horizon) and nothing else: the loop's own bookkeeping, the sensor chain, the collision
test and the trace are the real ones. A shorter episode of a real (cheap) composition
checks that the planner keeps nothing per tick either.

Each traced episode follows an untraced one of WARM_UP ticks with the same planner: over
a process's first few hundred ticks the interpreter's free lists (tuples, floats, ...) and
NumPy's caches fill, by about 200 kB with the real planner, and then stay as they are.
That is a bounded cost of the process, paid once, not memory kept per tick.
"""

from __future__ import annotations

import math
import os
import tracemalloc
from types import SimpleNamespace

import numpy as np
import pytest

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import scenario_from_table
from navkit.sim.trace import EpisodeTrace, ExactSum, PlanningTimes

pytestmark = pytest.mark.slow

MARGIN_BYTES = 16 * 1024
LONG, SHORT = 10_000, 1_000
WARM_UP = 500
HORIZON = 20

CHEAP = """\
[trajectories]
name = "dwa_grid"
horizon_s = 0.5
step_s = 0.1
linear_samples = 3
angular_samples = 3

[predictor]
name = "static"

[selector]
name = "dwa"
normalisation = "minmax"

[[constraints]]
name = "collision"
margin_m = 0.3

[[cost_terms]]
name = "heading"
weight = 0.5

[[cost_terms]]
name = "velocity"
weight = 0.5
"""


@pytest.fixture(scope="module")
def registry():
    return navkit.load_plugins(load_external=False).registry


def far_goal(registry, ticks: int):
    """``ticks`` ticks of 0.1 s towards a goal 1988 m away (no robot gets there in 1000 s), three
    obstacles driving alongside 10 to 20 m off its path: every episode times out after ``ticks``."""
    return scenario_from_table(
        {
            "time_limit_s": ticks * 0.1,
            "seed": 7,
            "arena": {"x": [0.0, 2000.0], "y": [0.0, 30.0]},
            "robot": {"start": [2.0, 5.0], "goal": [1990.0, 5.0]},
            "obstacles": [
                {
                    "positions": [[1.0, 15.0], [3.0, 20.0], [5.0, 25.0]],
                    "motion": {"name": "constant_velocity", "velocity_m_s": [1.0, 0.0]},
                }
            ],
        },
        registry,
        source="test_memory",
    )


class Stub:
    """A planner as far as run_episode is concerned: 1 m/s ahead with a swaying omega;
    every 10th tick nothing is admissible and it brakes; it predicts every observed
    obstacle standing still over HORIZON steps."""

    predictor = SimpleNamespace(needs_truth=False)

    def __init__(self) -> None:
        self.time_axis = 0.1 * np.arange(1, HORIZON + 1)
        self._tick = 0

    def reset(self, seed: int) -> None:
        self._tick = 0

    def plan(self, state, goal, observed, now_s):
        blocked = self._tick % 10 == 9
        self._tick += 1
        admissible = np.full(9, not blocked)
        prediction = SimpleNamespace(
            ids=observed.ids, positions=np.repeat(observed.positions[:, None, :], HORIZON, axis=1)
        )
        explanation = SimpleNamespace(admissible=admissible, fallback="brake" if blocked else "")
        command = (0.0, 0.0) if blocked else (1.0, 0.2 * math.sin(self._tick / 7))
        return SimpleNamespace(
            command=command,
            braking=blocked,
            fallback=explanation.fallback,
            explanation=explanation,
            prediction=prediction,
        )


class Halves:
    """Lifecycle observer: the peak of traced memory above the episode's start, over ticks
    0 .. ticks/2 - 1 (``first``) and over the rest of the episode to its return (``second``)."""

    def __init__(self, ticks: int) -> None:
        self.half = ticks // 2
        self.start = self.first = self.second = 0

    def episode_start(self, **_) -> None:
        tracemalloc.reset_peak()
        self.start = tracemalloc.get_traced_memory()[0]

    def tick(self, now_s: float, **_) -> None:
        if round(now_s / 0.1) == self.half - 1:
            self.first = tracemalloc.get_traced_memory()[1] - self.start
            tracemalloc.reset_peak()

    def episode_end(self, **_) -> None:
        pass


def traced_episode(registry, planner_factory, ticks: int, record: bool) -> tuple[Halves, dict]:
    scenario = far_goal(registry, ticks)
    planner = planner_factory(scenario)
    motion = generate_obstacle_motion(scenario, registry, scenario.seed)  # the trial's input, made before the episode
    warm_up = far_goal(registry, WARM_UP)  # out of the figures: imports, and the interpreter's free lists filling
    run_episode(warm_up, planner, registry, seed=warm_up.seed, record=record)
    halves = Halves(ticks)
    tracemalloc.start()
    try:
        result = run_episode(
            scenario, planner, registry, seed=scenario.seed, motion=motion, record=record, plugins=halves
        )
        halves.second = tracemalloc.get_traced_memory()[1] - halves.start
    finally:
        tracemalloc.stop()
    assert result.metrics["outcome"] == "timeout" and result.metrics["ticks"] == ticks
    if record:
        assert result.trace.ticks == ticks and result.trace.arrays()["predicted_positions"].shape == (
            ticks,
            3,
            len(planner.time_axis),
            2,
        )
    return halves, result.metrics


@pytest.fixture(scope="module")
def stub_runs(registry):
    """(halves, metrics) of STUB's episodes of LONG and SHORT ticks, without and with the trace."""
    return {
        (ticks, record): traced_episode(registry, lambda s: Stub(), ticks, record)
        for record in (False, True)
        for ticks in (SHORT, LONG)
    }


@pytest.mark.parametrize("record", [False, True], ids=["record=False", "record=True"])
def test_the_second_half_of_a_10000_tick_episode_peaks_no_higher_than_the_first(stub_runs, record):
    halves, metrics = stub_runs[(LONG, record)]
    assert metrics["braking_ticks"] == LONG // 10 and metrics["time_no_admissible_s"] == pytest.approx(LONG // 10 * 0.1)
    assert halves.first > 0
    assert halves.second <= halves.first + MARGIN_BYTES, f"first half peak {halves.first} B, second {halves.second} B"


@pytest.mark.parametrize("record", [False, True], ids=["record=False", "record=True"])
def test_a_10000_tick_episode_peaks_as_high_as_a_1000_tick_one(stub_runs, record):
    short = max(stub_runs[(SHORT, record)][0].first, stub_runs[(SHORT, record)][0].second)
    long = max(stub_runs[(LONG, record)][0].first, stub_runs[(LONG, record)][0].second)
    assert long <= short + MARGIN_BYTES, f"peak of {SHORT} ticks {short} B, of {LONG} ticks {long} B"


def test_a_real_planner_keeps_nothing_per_tick(registry, tmp_path):
    composition = tmp_path / "cheap.toml"
    composition.write_text(CHEAP)
    halves, _ = traced_episode(registry, lambda s: local_planner_for(str(composition), s, registry), 500, record=True)
    assert halves.second <= halves.first + MARGIN_BYTES, f"first half peak {halves.first} B, second {halves.second} B"


def test_the_trace_grows_on_disk_by_one_row_per_tick():
    trace = EpisodeTrace(np.arange(3), np.full(3, 0.15), HORIZON)
    # 8-byte fields: time, robot (5), command (2), admissible, nearest, 2 x (3, 2) positions,
    # (3, 20, 2) predictions; the 24-byte fallback and the bool, padded to 8 bytes.
    assert trace.row_bytes == 8 * (1 + 5 + 2 + 1 + 1 + 12 + 120) + 24 + 8
    for i in range(5):
        trace.append(
            time_s=0.1 * i,
            robot=np.arange(5.0),
            command=(1.0, 0.0),
            braking=False,
            fallback="",
            admissible=9,
            true_positions=np.zeros((3, 2)),
            observed_ids=np.array([2]),
            observed_positions=np.ones((1, 2)),
            predicted_ids=np.array([0, 2]),
            predicted_positions=np.ones((2, HORIZON, 2)),
            nearest_surface_m=math.inf,
        )
    trace._file.flush()
    assert os.fstat(trace._file.fileno()).st_size == 5 * trace.row_bytes
    arrays = trace.arrays()
    assert arrays["observed_positions"].shape == (5, 3, 2) and np.isnan(arrays["observed_positions"][:, :2]).all()
    assert (arrays["observed_positions"][:, 2] == 1.0).all()
    assert (
        np.isnan(arrays["predicted_positions"][:, 1]).all() and (arrays["predicted_positions"][:, [0, 2]] == 1.0).all()
    )
    arrays["robot"][0] = -1.0  # copy-on-write: private to this call
    assert (trace.arrays()["robot"][0] == np.arange(5.0)).all()
    trace.close()
    assert (arrays["time_s"] == 0.1 * np.arange(5)).all()  # still mapped after the file is gone


def test_the_running_sum_is_correctly_rounded():
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.normal(0, 1, 5000), rng.normal(0, 1e12, 10), [1e-300, -1e-300]])
    total = ExactSum()
    for x in values:
        total.add(x)
    assert total.value() == math.fsum(values)
    assert len(total._partials) < 40


def test_planning_time_quantiles_are_within_half_a_percent_in_fixed_memory():
    rng = np.random.default_rng(4)
    times = rng.lognormal(math.log(2e-3), 0.6, 20_000)
    histogram = PlanningTimes()
    for t in times:
        histogram.add(t)
    for q in (50, 95):
        assert histogram.quantile_s(q) == pytest.approx(np.percentile(times, q), rel=5e-3)
    assert histogram._counts.nbytes < 20_000 and PlanningTimes().quantile_s(50) == 0.0
