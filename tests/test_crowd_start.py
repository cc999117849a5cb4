"""Large crowds start in seconds: obstacle placement tests each attempt against every disc
placed with one vectorised comparison, and random-heading motion finds overlapping pairs
with a k-d tree beyond a few dozen obstacles. Both give exactly what the all-pairs
computations gave."""

from __future__ import annotations

import numpy as np
import pytest

import navkit
import navkit_builtins.motion_models as motion_models
from navkit.sim.motion import generate_obstacle_motion
from navkit.sim.scenario import load_scenario


@pytest.mark.parametrize("seed", range(6))
def test_the_k_d_tree_finds_the_same_overlaps_as_every_pair(seed):
    rng = np.random.default_rng(seed)
    m = 300
    points = rng.uniform(0, 12, (m, 2))
    points[: m // 3] = points[m // 3 : 2 * (m // 3)] + rng.normal(0, 0.05, (m // 3, 2))  # many overlaps
    points[5] = points[7]  # an exact tie
    radii = rng.uniform(0.1, 0.3, m)
    contact = radii[:, None] + radii[None, :]
    dense_gap, dense_row = motion_models._overlaps(points, radii, contact)
    tree_gap, tree_row = motion_models._overlaps(points, radii, None)
    overlapping = dense_gap < 0
    assert overlapping.sum() > 50
    assert np.array_equal(tree_gap < 0, overlapping)
    assert np.array_equal(tree_gap[overlapping], dense_gap[overlapping])
    assert np.array_equal(tree_row[overlapping], dense_row[overlapping])


def test_a_crowd_moves_as_with_every_pair_compared(tmp_path, registry, monkeypatch):
    path = tmp_path / "crowd.toml"
    path.write_text("""
name = "crowd"
seed = 3
control_period_s = 0.1
time_limit_s = 6.0
[arena]
x = [0.0, 12.0]
y = [0.0, 12.0]
[robot]
start = [0.5, 0.5]
goal = [11.5, 11.5]
[[obstacles]]
count = 120
radius_m = 0.2
spawn = { x = [1.5, 10.5], y = [1.5, 10.5] }
min_start_gap_m = 0.05
motion = { name = "random_heading", speed_m_s = 1.0, heading_period_s = 0.5 }
""")
    scenario = load_scenario(str(path), registry)
    tree = generate_obstacle_motion(scenario, registry, 3).positions
    monkeypatch.setattr(motion_models, "_DENSE_UP_TO", 10**6)
    dense = generate_obstacle_motion(scenario, registry, 3).positions
    assert np.array_equal(tree, dense)


def test_a_crowd_too_large_to_hold_is_refused_at_load_with_its_size(tmp_path, registry):
    path = tmp_path / "huge.toml"
    path.write_text("""
control_period_s = 0.1
time_limit_s = 36000.0
[arena]
x = [0.0, 2000.0]
y = [0.0, 2000.0]
[robot]
start = [0.5, 0.5]
goal = [1.5, 1.5]
[[obstacles]]
count = 10000
radius_m = 0.1
motion = { name = "random_heading" }
""")
    # 10,000 obstacles (the most a scenario may start with) x 360,001 instants x 16 B = 5.76e10 B = 53.6 GiB
    with pytest.raises(
        navkit.ConfigError,
        match=(
            r"huge.toml: obstacles: 10000 obstacles over 360001 instants .* "
            r"need 53.6 GiB of positions per trial; the limit is 4 GiB"
        ),
    ):
        load_scenario(str(path), registry)


def test_a_full_distance_array_too_large_is_refused_before_it_is_built(monkeypatch):
    import navkit.plugin.context
    from navkit.testing import make_context

    context = make_context(obstacle_positions=np.zeros((40, 2)) + [3.0, 0.0])  # 242 x 20 x 40 x 8 B = 1.5 MiB
    monkeypatch.setattr(navkit.plugin.context, "MAX_FULL_ARRAY_BYTES", 1024**2)
    k = context.candidates.shape[0]
    with pytest.raises(
        navkit.NavkitError,
        match=(
            rf"TickContext.centre_distance_to_predicted: {k} candidates x 20 steps x 40 obstacles "
            rf"would take {8 * k * 20 * 40 / 1024**2:.1f} MiB; the limit is 1 MiB"
        ),
    ):
        _ = context.distance_to_predicted
    assert context.nearest_obstacle("predicted")[0].shape == (k, 20)  # the per-step minima need no such array


def test_a_candidate_by_obstacle_array_too_large_is_refused_before_risk_builds_it(monkeypatch):
    import navkit.plugin.context
    from navkit.testing import make_context
    from navkit_builtins.cost_terms import RiskCost

    context = make_context(obstacle_positions=np.zeros((60, 2)) + [3.0, 0.0])
    k = context.candidates.shape[0]
    monkeypatch.setattr(navkit.plugin.context, "MAX_FULL_ARRAY_BYTES", 8 * k * 60 - 1)
    with pytest.raises(
        navkit.NavkitError, match=rf"TickContext.final_matches: {k} candidates x 60 obstacles would take"
    ):
        RiskCost().cost(context)
