"""Two readings of Case II the paper leaves open, shipped as scenarios: bounded turns of the
`random_heading` obstacles (`max_turn_rad`, `case_ii_bounded_turn`) and a path on the
paper's time scale (`case_ii_paper_scale`).

Every figure below is derived in the comments from the model's definition or from the
scenario's geometry, not read off the code's output. Seeds are below 1000.
"""

from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import pytest
import shapely

import navkit
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import run_episode
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario, scenario_from_table, shipped_scenario_dir
from navkit_builtins.motion_models import RandomHeading

PERIOD_S, DT, SPEED = 0.5, 0.1, 1.05
STEP_M = SPEED * DT  # 0.105 m per sample
TICKS_PER_PERIOD = 5  # 0.5 s / 0.1 s
HUGE = shapely.box(-1e6, -1e6, 1e6, 1e6)  # no wall within reach of 1.05 m/s for hours


def _walk(model: RandomHeading, seconds: float, seed: int, start=(0.0, 0.0)) -> np.ndarray:
    """One obstacle alone in a huge arena: positions (T, 2). Alone, it never turns away
    from another obstacle; 1e6 m from every wall, it never reflects."""
    times = DT * np.arange(int(round(seconds / DT)) + 1)
    positions = model.generate(
        np.array([start]), times, np.random.default_rng(seed), arena=HUGE, radii=np.array([0.15])
    )
    return positions[0]


def _turns(positions: np.ndarray) -> np.ndarray:
    """turn[k - 1]: heading of step k minus heading of step k - 1, wrapped to (-pi, pi]."""
    steps = np.diff(positions, axis=0)
    heading = np.arctan2(steps[:, 1], steps[:, 0])
    return np.angle(np.exp(1j * np.diff(heading)))


def _renewal_turns(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(turns where a new period starts, turns everywhere else). Step k runs from t = 0.1 k,
    so with a 0.5 s period steps 5, 10, ... start a new heading: turn index 4, 9, ..."""
    turns = _turns(positions)
    at_renewal = np.zeros(len(turns), dtype=bool)
    at_renewal[TICKS_PER_PERIOD - 1 :: TICKS_PER_PERIOD] = True
    return turns[at_renewal], turns[~at_renewal]


BOUND = math.pi / 4


# --- bounded turns -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def long_bounded_walk() -> np.ndarray:
    # 1000 s: 2000 periods, so 1999 renewals after the first heading.
    return _walk(RandomHeading(speed_m_s=SPEED, heading_period_s=PERIOD_S, max_turn_rad=BOUND), 1000.0, seed=21)


def test_a_bounded_walk_keeps_its_speed_and_stays_far_from_the_walls(long_bounded_walk):
    # The premise of the turn tests below: constant 0.105 m steps, never near a wall
    # (1050 m of walking at most, from the centre of a 2e6 m arena).
    np.testing.assert_allclose(np.linalg.norm(np.diff(long_bounded_walk, axis=0), axis=1), STEP_M, atol=1e-12)
    assert np.abs(long_bounded_walk).max() <= SPEED * 1000.0


def test_a_bounded_walk_turns_only_at_renewals(long_bounded_walk):
    renewal, between = _renewal_turns(long_bounded_walk)
    assert len(renewal) == 1999
    np.testing.assert_allclose(between, 0.0, atol=1e-9)


def test_every_renewal_turns_by_at_most_the_bound(long_bounded_walk):
    renewal, _ = _renewal_turns(long_bounded_walk)
    assert np.all(np.abs(renewal) <= BOUND + 1e-9)


def test_the_largest_turn_comes_close_to_the_bound(long_bounded_walk):
    renewal, _ = _renewal_turns(long_bounded_walk)
    # For U(-b, b), P(|X| <= 0.9 b) = 0.9: all 1999 turns below 0.9 b has probability
    # 0.9^1999, about 1e-92. A bound applied as b/2 or b/10 would fail here.
    assert np.abs(renewal).max() > 0.9 * BOUND


def test_the_turns_are_spread_uniformly_over_the_bound(long_bounded_walk):
    renewal, _ = _renewal_turns(long_bounded_walk)
    n = len(renewal)
    # For X ~ U(-b, b): |X| ~ U(0, b), so E|X| = b / 2 and sd |X| = b / sqrt(12); E X = 0 and
    # sd X = b / sqrt(3). Four standard errors either way.
    assert abs(np.abs(renewal).mean() - BOUND / 2) < 4 * (BOUND / math.sqrt(12)) / math.sqrt(n)
    assert abs(renewal.mean()) < 4 * (BOUND / math.sqrt(3)) / math.sqrt(n)
    # And not, say, piled at the ends or the middle: each half of [0, b] holds half of them,
    # within four binomial standard errors (sqrt(n / 4)).
    assert abs(np.sum(np.abs(renewal) < BOUND / 2) - n / 2) < 4 * math.sqrt(n / 4)


def test_the_first_heading_is_still_uniform():
    model = RandomHeading(speed_m_s=SPEED, heading_period_s=PERIOD_S, max_turn_rad=BOUND)
    first = []
    for seed in range(400):
        step = np.diff(_walk(model, 0.1, seed=seed), axis=0)[0]
        first.append(math.atan2(step[1], step[0]))
    first = np.array(first)
    # U(-pi, pi): E|theta| = pi / 2 with sd pi / sqrt(12), and both half-planes equally often.
    assert abs(np.abs(first).mean() - math.pi / 2) < 4 * (math.pi / math.sqrt(12)) / math.sqrt(len(first))
    assert abs(np.sum(first > 0) - len(first) / 2) < 4 * math.sqrt(len(first) / 4)


class _Scripted:
    """Stands in for the generator: the first draw returns ``first``, every later one zeros;
    records (low, high, size) of every draw."""

    def __init__(self, first):
        self.first = np.asarray(first, dtype=float)
        self.calls: list[tuple[float, float, int]] = []

    def uniform(self, low, high, size):
        self.calls.append((low, high, size))
        return self.first.copy() if len(self.calls) == 1 else np.zeros(size)


def test_a_bounded_turn_starts_from_the_heading_after_a_reflection():
    # One obstacle at x = 0.5 heading west (pi) into the wall x = 0; every later turn is 0.
    # After 3 steps of 0.105 m (x = 0.185) the next would put its disc (0.15 m) past the
    # wall, so it reflects and heads east. Renewals add 0 to the heading it last moved
    # along, so it keeps heading east; turning from the drawn heading (west) instead would
    # send it back into the wall at the first renewal.
    model = RandomHeading(speed_m_s=SPEED, heading_period_s=PERIOD_S, max_turn_rad=BOUND)
    rng = _Scripted([math.pi])
    times = DT * np.arange(51)
    x = model.generate(np.array([[0.5, 5.0]]), times, rng, arena=shapely.box(0, 0, 10, 10), radii=np.array([0.15]))[
        0, :, 0
    ]
    np.testing.assert_allclose(x[:4], [0.5, 0.395, 0.29, 0.185], atol=1e-12)
    assert np.all(np.diff(x[4:]) > 0)
    # The draws: the first heading over the whole circle, then one turn in [-b, b] per
    # renewal (periods 1 .. 9 start within the 5 s).
    assert rng.calls == [(-math.pi, math.pi, 1)] + [(-BOUND, BOUND, 1)] * 9


def test_without_a_bound_every_renewal_draws_over_the_whole_circle():
    rng = _Scripted([0.0, 1.0])
    RandomHeading().generate(
        np.array([[2.0, 2.0], [6.0, 6.0]]),
        DT * np.arange(51),
        rng,
        arena=shapely.box(0, 0, 10, 10),
        radii=np.full(2, 0.15),
    )
    # The draw order of the model before max_turn_rad existed: one U(-pi, pi) per obstacle
    # at t = 0 and at each of the 9 renewals.
    assert rng.calls == [(-math.pi, math.pi, 2)] * 10


# --- the default is unchanged -----------------------------------------------------------------


def _old_lone_walk(seed: int, samples: int, start=(50.0, 50.0)) -> np.ndarray:
    """The model's draw order before max_turn_rad, written out for one obstacle that never
    meets a wall or another: a U(-pi, pi) heading at t = 0 and one at every 0.5 s, each held
    for 5 steps of 0.105 m."""
    rng = np.random.default_rng(seed)
    out = [np.array(start, dtype=float)]
    heading = rng.uniform(-math.pi, math.pi, 1)[0]
    for k in range(samples - 1):  # step k, from t = 0.1 k
        if k > 0 and k % TICKS_PER_PERIOD == 0:
            heading = rng.uniform(-math.pi, math.pi, 1)[0]
        out.append(out[-1] + STEP_M * np.array([math.cos(heading), math.sin(heading)]))
    return np.array(out)


@pytest.mark.parametrize("model", [RandomHeading(), RandomHeading(max_turn_rad=None)], ids=["default", "None"])
@pytest.mark.parametrize("seed", [0, 7, 123])
def test_the_default_walks_as_the_old_draw_order_does(model, seed):
    positions = model.generate(
        np.array([[50.0, 50.0]]),
        DT * np.arange(101),
        np.random.default_rng(seed),
        arena=shapely.box(0, 0, 100, 100),
        radii=np.array([0.15]),
    )
    np.testing.assert_allclose(positions[0], _old_lone_walk(seed, 101), atol=1e-12, rtol=0)


# Recorded from plugins/motion_models.py as of commit 61ed14d, before max_turn_rad existed:
# RandomHeading() with starts (0.5, 0.5), (1.5, 1.5), (0.5, 1.5), radius 0.15 m, in a 2 m x 2 m
# arena, samples 0.1 * arange(41), numpy.random.default_rng(11); positions at samples 10, 20
# and 40. In those 4 s the obstacles also turn 10 times between renewals, at the walls and
# away from each other, so the fixture covers those branches too.
RECORDED_CROWD = [
    [
        [0.5922096950768158, 0.17819732613952766],
        [0.6859730817108505, 0.7668772749304354],
        [1.6263306374773723, 1.8477486547344606],
    ],
    [
        [1.2909033966511834, 1.0769410741796868],
        [1.2879318523625063, 0.3097688952244455],
        [1.6219689376989619, 1.4146487540030757],
    ],
    [
        [0.44931834433707796, 1.5837126591292336],
        [0.87345983206385, 1.788721439106453],
        [0.25397113903220103, 1.4083645476366191],
    ],
]


def test_the_default_reproduces_a_crowd_recorded_before_the_parameter():
    starts = np.array([[0.5, 0.5], [1.5, 1.5], [0.5, 1.5]])
    positions = RandomHeading().generate(
        starts, DT * np.arange(41), np.random.default_rng(11), arena=shapely.box(0, 0, 2, 2), radii=np.full(3, 0.15)
    )
    np.testing.assert_allclose(positions[:, [10, 20, 40]], RECORDED_CROWD, atol=1e-12, rtol=0)


# --- bad values ----------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0.0, -0.5, math.pi + 1e-6, 4.0, math.nan, math.inf, "0.5", True])
def test_a_bad_max_turn_is_refused_naming_the_parameter(value):
    with pytest.raises(ValueError) as info:
        RandomHeading(max_turn_rad=value)
    message = str(info.value)
    assert "max_turn_rad" in message and "(0, pi]" in message and repr(value) in message


@pytest.mark.parametrize("value", [1e-6, math.pi, 1])
def test_the_edges_of_the_range_are_accepted(value):
    assert RandomHeading(max_turn_rad=value).max_turn_rad == value


@pytest.mark.parametrize(
    "value, found",
    [("4.0", "found 4.0"), ("0", "found 0"), ("'wide'", "found 'wide' (string)")],
)
def test_a_scenario_file_with_a_bad_max_turn_names_its_key_path(tmp_path, registry, value, found):
    text = (shipped_scenario_dir() / "case_ii_bounded_turn.toml").read_text()
    text = text.replace("max_turn_rad = 0.7853981633974483", f"max_turn_rad = {value}")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(navkit.ConfigError) as info:
        load_scenario(path, registry)
    assert str(info.value).startswith(str(path)) and "obstacles[0].motion" in str(info.value)
    assert "max_turn_rad" in str(info.value) and found in str(info.value)


# --- the shipped variants ------------------------------------------------------------------------


def _fastest_crossing_s(scenario) -> float:
    """Closed form for a robot driving straight at the goal from rest: it gains
    a dt m/s per tick up to v_max, so the first n = v_max / (a dt) ticks cover
    dt^2 a n (n + 1) / 2 m, then v_max dt per tick; it arrives at the end of the first
    tick that ends within the goal tolerance."""
    robot = scenario.robot
    dt, v, a = scenario.control_period_s, robot.limits.v_max, robot.limits.linear_acceleration
    distance = math.dist(robot.start, robot.goal) - scenario.goal_tolerance_m
    n = round(v / (a * dt))
    ramp_m = dt * dt * a * n * (n + 1) / 2
    assert distance > ramp_m
    return (n + math.ceil((distance - ramp_m) / (v * dt) - 1e-9)) * dt


def _header(name: str) -> str:
    lines = (shipped_scenario_dir() / f"{name}.toml").read_text().splitlines()
    return "\n".join(line for line in lines if line.startswith("#"))


@pytest.mark.parametrize("name, seconds", [("case_ii_bounded_turn", 15.5), ("case_ii_paper_scale", 23.7)])
def test_the_fastest_crossing_is_what_the_header_says(registry, name, seconds):
    scenario = load_scenario(name, registry)
    assert scenario.name == name
    assert _fastest_crossing_s(scenario) == pytest.approx(seconds, abs=1e-9)
    assert re.search(rf"\b{re.escape(str(seconds))} s\b", _header(name)), f"{name}'s header does not state {seconds} s"


def test_the_paper_scale_path_is_the_paper_fastest_trial():
    # 35 m at 1.5 m/s after 1 s of acceleration: 1 + (34.8 - 0.825) / 1.5 = 23.65 s, within
    # half a tick of the paper's fastest Case II trial, 23.6 s (Table 2, 3-10).
    registry = navkit.load_plugins(load_external=False).registry
    scenario = load_scenario("case_ii_paper_scale", registry)
    assert math.dist(scenario.robot.start, scenario.robot.goal) == pytest.approx(35.0)
    assert abs(_fastest_crossing_s(scenario) - 23.6) <= 0.1 + 1e-9
    assert "23.65 s" in _header("case_ii_paper_scale")


def _without_obstacles(name: str, registry):
    table = tomllib.loads((shipped_scenario_dir() / f"{name}.toml").read_text())
    table.pop("obstacles")
    return scenario_from_table(table, registry, source=f"{name} without obstacles")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["case_ii_bounded_turn", "case_ii_paper_scale"])
def test_a_planner_in_the_empty_arena_arrives_at_the_fastest_crossing(registry, name):
    scenario = _without_obstacles(name, registry)
    result = run_episode(
        scenario, local_planner_for("conventional", scenario, registry), registry, seed=0, record=False
    )
    assert result.metrics["outcome"] == "goal"
    assert result.metrics["arrival_time_s"] == pytest.approx(_fastest_crossing_s(scenario), abs=1e-6)


def test_case_ii_bounded_turn_is_case_ii_but_for_the_turn(registry):
    base, variant = load_scenario("case_ii", registry), load_scenario("case_ii_bounded_turn", registry)
    assert (
        variant.robot,
        variant.static,
        variant.sensors,
        variant.n_ticks,
        variant.seed,
        variant.control_period_s,
        variant.goal_tolerance_m,
    ) == (
        base.robot,
        base.static,
        base.sensors,
        base.n_ticks,
        base.seed,
        base.control_period_s,
        base.goal_tolerance_m,
    )
    (group,), (base_group,) = variant.obstacles, base.obstacles
    assert (group.count, group.radius_m, group.spawn, group.min_start_gap_m) == (
        base_group.count,
        base_group.radius_m,
        base_group.spawn,
        base_group.min_start_gap_m,
    )
    params = dict(group.motion.params)
    assert params.pop("max_turn_rad") == pytest.approx(math.pi / 4, abs=1e-15)
    assert (group.motion.name, params) == (base_group.motion.name, dict(base_group.motion.params))


def test_case_ii_bounded_turn_starts_as_case_ii_and_then_walks_differently(registry):
    # The same spawn stream, so the same starts; the first renewal at 0.5 s turns by at most
    # 45 degrees instead of anew, so later positions differ.
    base, variant = load_scenario("case_ii", registry), load_scenario("case_ii_bounded_turn", registry)
    a, b = generate_obstacle_motion(base, registry, 5), generate_obstacle_motion(variant, registry, 5)
    np.testing.assert_array_equal(a.positions[:, : TICKS_PER_PERIOD + 1], b.positions[:, : TICKS_PER_PERIOD + 1])
    assert not np.allclose(a.positions[:, -1], b.positions[:, -1])


def test_case_ii_paper_scale_keeps_case_ii_robot_and_obstacles(registry):
    base, variant = load_scenario("case_ii", registry), load_scenario("case_ii_paper_scale", registry)
    assert (variant.robot.limits, variant.sensors, variant.seed, variant.control_period_s) == (
        base.robot.limits,
        base.sensors,
        base.seed,
        base.control_period_s,
    )
    assert sum(g.count for g in variant.obstacles) == 12
    for group in variant.obstacles:
        assert (group.radius_m, group.motion.name, dict(group.motion.params)) == (
            0.15,
            "random_heading",
            dict(base.obstacles[0].motion.params),
        )
    # Generous: well over the paper's slowest trial, 108.2 s.
    assert variant.n_ticks * variant.control_period_s >= 1.5 * 108.2


PAPER_SCALE_SEEDS = [0, 1, 2, 3, 4, 17, 256, 999]


@pytest.mark.parametrize("seed", PAPER_SCALE_SEEDS)
def test_case_ii_paper_scale_spawns_every_obstacle_along_the_path(registry, seed):
    scenario = load_scenario("case_ii_paper_scale", registry)
    start = np.asarray(scenario.robot.start)
    goal = np.asarray(scenario.robot.goal)
    along = (goal - start) / np.linalg.norm(goal - start)
    across = np.array([-along[1], along[0]])
    motion = generate_obstacle_motion(scenario, registry, seed)
    first = motion.positions[:, 0]
    assert len(first) == 12
    (group,) = scenario.obstacles
    r = group.radius_m
    # In the spawn box, shrunk by the radius.
    (x0, x1), (y0, y1) = group.spawn.x, group.spawn.y
    assert np.all((first[:, 0] >= x0 + r) & (first[:, 0] <= x1 - r) & (first[:, 1] >= y0 + r) & (first[:, 1] <= y1 - r))
    # The header's design: centres within 2.5 m - 0.15 m of the start-goal line, and
    # between 1 m past the start and 1 m short of the goal along it.
    offset = (first - start) @ across
    distance = (first - start) @ along
    assert np.all(np.abs(offset) <= 2.5 - r + 1e-9)
    assert np.all((distance >= 1.0 + r - 1e-9) & (distance <= 35.0 - 1.0 - r + 1e-9))
    # 1 m surface gap (min_start_gap_m) to the robot's disc at start and at goal.
    for point in (start, goal):
        assert np.all(np.linalg.norm(first - point, axis=1) - r - scenario.robot.radius_m >= 1.0 - 1e-9)


def test_case_ii_paper_scale_obstacles_stay_along_the_path_while_the_robot_crosses(registry):
    # Over the fastest crossing (0 .. 23.7 s), an obstacle's sideways offset is its start
    # offset, uniform in [-2.35, 2.35] m (variance 2.35^2 / 3 = 1.84 m^2), plus a drift of
    # variance 0.525^2 / 2 m^2 per 0.5 s period (0.276 m^2/s), on average 0.276 * 23.7 / 2
    # = 3.27 m^2 over the crossing. The walls, 7.5 m off, hardly act. RMS offset:
    # sqrt(1.84 + 3.27) = 2.26 m; 8 seeds x 12 obstacles, allow +-0.5 m.
    scenario = load_scenario("case_ii_paper_scale", registry)
    samples = int(round(23.7 / DT)) + 1
    offsets = np.concatenate(
        [
            generate_obstacle_motion(scenario, registry, seed).positions[:, :samples, 1].ravel()
            - scenario.robot.start[1]
            for seed in PAPER_SCALE_SEEDS
        ]
    )
    rms = math.sqrt(np.mean(offsets**2))
    assert abs(rms - math.sqrt(2.35**2 / 3 + 0.525**2 / 2 / PERIOD_S * 23.7 / 2)) < 0.5
