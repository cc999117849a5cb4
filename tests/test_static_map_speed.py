"""The static-map components' prefiltered sweep distance (plugins/static_map.py,
``static_sweep_distance``) against ``TickContext.static_sweep_distance``: the same row
minima, the same values wherever a verdict can depend on them, a lower bound elsewhere;
so the same verdicts, costs and decisions as computing every step exactly. Steps nearest
one box are measured against that box's parts only: the same bits."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import navkit
import navkit_builtins.static_map as static_map
from navkit.experiments.compare import local_planner_for
from navkit.sim.episode import run_episode
from navkit.sim.scenario import load_scenario
from navkit_builtins.cost_terms import exponential_proximity
from navkit_builtins.static_map import StaticClearanceCost, StaticCollisionConstraint, static_index

SEED = 300  # the corridor's motion is deterministic: every trial seed gives the same episode


def _exact_everywhere(context, exact_at_most=-math.inf):
    """The reference: every step exact (what the components read before the prefilter)."""
    return context.static_sweep_distance


def _fresh(context):
    """The same tick without anything computed on it yet."""
    return dataclasses.replace(context)


def _check_bounded(d, exact, exact_at_most):
    """D's promises (see ``static_sweep_distance``) against the exact (K, H) array."""
    assert d.shape == exact.shape and not d.flags.writeable
    assert np.array_equal(d.min(axis=1), exact.min(axis=1))
    assert (d <= exact).all()
    near = exact <= exact_at_most
    assert np.array_equal(d[near], exact[near])
    bounded = d != exact
    assert (d[bounded] > exact_at_most).all()
    assert (d >= exact.min(axis=1, keepdims=True)).all()
    for m in sorted({exact_at_most, 0.0, -0.05}):
        if m <= exact_at_most:
            assert np.array_equal(d <= m, exact <= m)


def _check_components(context, exact, margin_m):
    """The components on the prefiltered array against them as they were, on the exact one."""
    tick = _fresh(context)
    result = StaticCollisionConstraint(margin_m=margin_m).evaluate(tick)
    cost = StaticClearanceCost().cost(tick)
    touching = exact <= margin_m
    admissible = ~touching.any(axis=1)
    time_s = np.where(admissible, np.nan, context.time_axis[np.argmax(touching, axis=1)])
    assert np.array_equal(result.admissible, admissible)
    assert np.array_equal(result.violation_time_s, time_s, equal_nan=True)
    assert np.array_equal(result.obstacle_id, np.full(len(admissible), -1))
    assert np.array_equal(cost, exponential_proximity(exact.min(axis=1), context.d_safe, 5.0))


@pytest.fixture(scope="module")
def corridor():
    registry = navkit.load_plugins().registry
    return registry, load_scenario("corridor", registry)


def _episode(registry, scenario, preset, monkeypatch, *, reference):
    """Run one corridor episode; returns its metrics, per-tick decisions and contexts."""
    captured = []
    function = _exact_everywhere if reference else static_map.static_sweep_distance

    def spy(context, exact_at_most=-math.inf):
        d = function(context, exact_at_most)
        captured.append((context, exact_at_most, d))
        return d

    monkeypatch.setattr(static_map, "static_sweep_distance", spy)
    planner = local_planner_for(preset, scenario, registry)
    decisions = []
    plan = planner.plan

    def recording_plan(*args, **kwargs):
        decision = plan(*args, **kwargs)
        e = decision.explanation
        decisions.append(
            (
                decision.command,
                decision.braking,
                decision.index,
                e.fallback,
                e.admissible,
                e.rejected_by,
                e.violation_time_s,
                e.raw_costs,
                e.normalised_costs,
                e.total_cost,
            )
        )
        return decision

    planner.plan = recording_plan
    result = run_episode(scenario, planner, registry, seed=SEED, record=False)
    monkeypatch.undo()
    metrics = {k: v for k, v in result.metrics.items() if not k.endswith("_ms")}
    return metrics, decisions, captured


@pytest.mark.parametrize("preset", ["conventional_map", "enhanced_map"])
def test_corridor_episode_decisions_unchanged(corridor, preset, monkeypatch):
    registry, scenario = corridor
    metrics, decisions, captured = _episode(registry, scenario, preset, monkeypatch, reference=False)
    ref_metrics, ref_decisions, _ = _episode(registry, scenario, preset, monkeypatch, reference=True)
    assert metrics == ref_metrics
    assert len(decisions) == len(ref_decisions) > 100
    for tick, (new, ref) in enumerate(zip(decisions, ref_decisions, strict=True)):
        for a, b in zip(new, ref, strict=True):
            if isinstance(a, np.ndarray) and a.dtype.kind == "f":
                assert np.array_equal(a, b, equal_nan=True), tick
            elif isinstance(a, np.ndarray):
                assert np.array_equal(a, b), tick
            else:
                assert a == b, tick
    # Every tick's array keeps its promises against the exact one.
    computed, total, exact = 0, 0, None
    for i, (context, exact_at_most, d) in enumerate(captured):
        if i == 0 or context is not captured[i - 1][0]:
            exact = _fresh(context).static_sweep_distance
        _check_bounded(d, exact, exact_at_most)
        state = vars(context)[static_map._TICK_KEY]
        computed, total = computed + int(state.exact.sum()), total + exact.size
    assert computed < 0.15 * total  # 4,620 steps a tick, a few hundred of them measured


def _random_ticks(geometry, n, rng, *, region, margin_m=0.0, preset="enhanced_map"):
    """n planning ticks at random states in ``region`` (x0, x1, y0, y1) with ``geometry``;
    the contexts the components saw."""
    contexts = []
    real = static_map.static_sweep_distance

    def spy(context, exact_at_most=-math.inf):
        if not contexts or contexts[-1] is not context:
            contexts.append(context)
        return real(context, exact_at_most)

    planner = navkit.build_local_planner(preset, static_geometry=geometry)
    limits = planner.limits
    static_map.static_sweep_distance = spy
    try:
        for i in range(n):
            x0, x1, y0, y1 = region
            state = navkit.RobotState(
                rng.uniform(x0, x1),
                rng.uniform(y0, y1),
                rng.uniform(-math.pi, math.pi),
                v=rng.uniform(0, limits.v_max) if i % 10 else 0.0,
                omega=rng.uniform(-limits.omega_max, limits.omega_max),
            )
            planner.plan(
                state,
                goal=(rng.uniform(x0, x1), rng.uniform(y0, y1)),
                obstacles=navkit.observations([], 0.25, time_s=0.1 * i),
                now_s=0.1 * i,
            )
    finally:
        static_map.static_sweep_distance = real
    assert len(contexts) == n
    for context in contexts:
        context.static_sweep_distance  # noqa: B018 (make the exact array)
    return contexts


def test_random_ticks_near_the_corridor_walls(corridor):
    _, scenario = corridor
    rng = np.random.default_rng(12)
    contexts = []
    # Along the lower and the upper wall, at the open ends (where the bound is loose: the
    # nearest point is a wall's corner) and a few with the robot against or in a wall.
    for region, n in (
        ((0.0, 24.0, 1.0, 1.7), 100),
        ((0.0, 24.0, 3.3, 4.0), 100),
        ((22.5, 26.0, 0.5, 4.5), 30),
        ((-2.0, 1.5, 0.5, 4.5), 30),
        ((0.0, 24.0, 0.85, 1.15), 30),
    ):
        contexts += _random_ticks(scenario.static_geometry, n, rng, region=region)
    touching = 0
    for context in contexts:
        exact = context.static_sweep_distance
        for t in (-math.inf, 0.0, 0.3):
            _check_bounded(static_map.static_sweep_distance(_fresh(context), t), exact, t)
        # The threshold widened after a first call (the cost term first, then a constraint).
        later = _fresh(context)
        static_map.static_sweep_distance(later)
        _check_bounded(static_map.static_sweep_distance(later, 0.3), exact, 0.3)
        for margin in (0.0, 0.3):
            _check_components(context, exact, margin)
        touching += int((exact <= 0).any())
    assert touching > 20  # some ticks do reject candidates


@pytest.mark.parametrize("name", ["room", "diagonal", "many_boxes", "mixed"])
def test_random_ticks_other_geometries(name):
    """Geometries whose parts fill their boxes poorly (split into quadrants), more parts
    than boxes tested per step (merged), lines, points and collections."""
    geometry = {
        "room": shapely.box(0, 0, 10, 6).difference(shapely.box(0.2, 0.2, 9.8, 5.8)),
        "diagonal": shapely.LineString([(0, 0), (10, 6)]).buffer(0.1, cap_style="flat"),
        "many_boxes": shapely.union_all(
            [shapely.box(x, y, x + 0.3, y + 0.3) for x in range(0, 10, 2) for y in range(0, 6, 2)]
        ),
        "mixed": shapely.GeometryCollection(
            [
                shapely.Point(3, 3),
                shapely.LineString([(5, 0), (7, 5), (9, 1)]),
                shapely.MultiPolygon([shapely.box(1, 4, 2, 5), shapely.Polygon([(6, 5), (9, 6), (6, 6)])]),
            ]
        ),
    }[name]
    index = static_index(geometry)
    assert index is not None and 1 <= len(index.boxes) <= 8
    rng = np.random.default_rng(7)
    for context in _random_ticks(geometry, 40, rng, region=(-0.5, 10.5, -0.5, 6.5)):
        exact = context.static_sweep_distance
        for t in (-math.inf, 0.0, 0.3):
            _check_bounded(static_map.static_sweep_distance(_fresh(context), t), exact, t)
        _check_components(context, exact, 0.0)


def test_index_is_cached_per_geometry_object():
    wall = shapely.box(2.0, -0.5, 2.1, 0.5)
    same = shapely.box(2.0, -0.5, 2.1, 0.5)
    assert static_index(wall) is static_index(wall)
    assert static_index(same) is not static_index(wall)
    assert static_index(same).geometry is same
    assert static_index(None) is None
    assert static_index(shapely.Polygon()) is None
    for _ in range(2 * static_map._CACHE_SIZE):
        static_index(shapely.box(0, 0, 1, 1))
    assert len(static_map._INDEX) <= static_map._CACHE_SIZE


def test_once_per_tick_and_fallbacks(monkeypatch):
    rng = np.random.default_rng(3)
    wall = shapely.box(2.0, -0.5, 2.1, 0.5)
    (context,) = _random_ticks(wall, 1, rng, region=(0.0, 1.0, -0.3, 0.3))
    fresh = _fresh(context)
    first = static_map.static_sweep_distance(fresh, 0.0)
    calls = []
    monkeypatch.setattr(static_map, "_exact", lambda *a: calls.append(a))
    assert static_map.static_sweep_distance(fresh) is not None and not calls  # reused, nothing measured
    assert np.array_equal(static_map.static_sweep_distance(fresh, 0.0), first) and not calls
    monkeypatch.undo()
    # The context's exact array, when it was already computed this tick, is used as is.
    assert static_map.static_sweep_distance(context) is context.static_sweep_distance
    # No static geometry: +inf everywhere, as the context's; an empty one: the context's
    # array (NaN: shapely's distance to nothing), whatever the planner then makes of it.
    for geometry in (None, shapely.Polygon()):
        tick = dataclasses.replace(context, static_geometry=geometry)
        d = static_map.static_sweep_distance(tick, 0.0)
        assert np.array_equal(d, _fresh(tick).static_sweep_distance, equal_nan=True)
    assert np.isposinf(static_map.static_sweep_distance(dataclasses.replace(context, static_geometry=None))).all()


def test_non_finite_and_far_poses():
    """A NaN pose is measured (shapely refuses it, as it does in the context's array); far
    poses widen the slack."""
    rng = np.random.default_rng(5)
    wall = shapely.box(2.0, -0.5, 2.1, 0.5)
    (context,) = _random_ticks(wall, 1, rng, region=(0.0, 1.0, -0.3, 0.3))
    trajectories = np.array(context.trajectories)
    trajectories[7] += 1e6
    far = dataclasses.replace(context, trajectories=trajectories)
    _check_bounded(static_map.static_sweep_distance(_fresh(far), 0.0), _fresh(far).static_sweep_distance, 0.0)
    trajectories[3, 5, 0] = np.nan
    broken = dataclasses.replace(context, trajectories=trajectories)
    with warnings.catch_warnings():  # shapely's "invalid value encountered", both ways
        warnings.simplefilter("ignore", RuntimeWarning)
        for compute in (lambda c: static_map.static_sweep_distance(c, 0.0), lambda c: c.static_sweep_distance):
            with pytest.raises(shapely.errors.GEOSException, match="NaN"):
                compute(_fresh(broken))


def test_distinct_standing_still_points_are_each_measured_once():
    # Found by fuzzing: two or more zero-length segments at different points made _exact
    # call itself without end. Each distinct point is measured once, repeats share it.
    box = shapely.box(0.0, 0.0, 1.0, 0.25)
    segments = np.array([[0.2, 0.5, 0.2, 0.5], [0.3, 0.6, 0.3, 0.6], [0.2, 0.5, 0.2, 0.5], [0.1, 0.9, 0.4, 0.9]])
    got = static_map._exact(box, segments, 0.1)
    one_by_one = np.array([static_map._measure(box, s[None], 0.1)[0] for s in segments])
    assert np.array_equal(got, one_by_one) and got[0] == got[2]
    assert got[0] == pytest.approx(0.25 - 0.1) and got[1] == pytest.approx(0.35 - 0.1)


def test_a_sliver_polygon_gets_its_own_box_in_the_index():
    # Found by fuzzing: GEOS cannot clip this valid sliver; its bounding box covers it.
    sliver = shapely.Polygon([[0.0, 0.0], [0.0, 4.1e-130], [1.0, 1.0]])
    index = static_index(sliver)
    assert index is not None and index.boxes.shape[1] == 4
    lo, hi = index.boxes[:, :2].min(axis=0), index.boxes[:, 2:].max(axis=0)
    assert np.all(lo <= [0.0, 0.0]) and np.all(hi >= [1.0, 1.0])


# --- measured against the nearest box's parts -------------------------------------------


def _part(kind, x, y, size, angle, aspect):
    """One part of a random map, about ``size`` m across, near (x, y)."""
    if kind == "box":
        return shapely.box(x, y, x + size, y + size * aspect)
    if kind == "wall":  # a thin rotated rectangle
        return shapely.affinity.rotate(shapely.box(x, y, x + size, y + 0.1), angle, origin=(x, y))
    if kind == "triangle":
        return shapely.Polygon([(x, y), (x + size, y + size * aspect), (x, y + size)])
    if kind == "line":
        return shapely.LineString([(x, y), (x + size, y + size * aspect), (x + 2 * size, y)])
    return shapely.Point(x, y)


_PARTS = st.lists(
    st.tuples(
        st.sampled_from(["box", "wall", "triangle", "line", "point"]),
        st.floats(0.0, 9.0),
        st.floats(0.0, 5.0),
        st.floats(0.1, 3.0),
        st.floats(0.0, 180.0),
        st.floats(0.2, 1.0),
    ),
    min_size=2,
    max_size=7,
)


def _random_map(parts, offset, polygons_only):
    """A map of the given parts, moved by ``offset`` [m] (large coordinates round more): a
    MultiPolygon when asked and possible, else a GeometryCollection."""
    geometries = [shapely.affinity.translate(_part(*p), offset, offset) for p in parts]
    if polygons_only:
        geometries = [g for g in geometries if g.geom_type == "Polygon"] or [shapely.box(0, 0, 1, 1)]
        return shapely.MultiPolygon(geometries)
    return shapely.GeometryCollection(geometries)


@settings(max_examples=150, deadline=None)
@given(
    parts=_PARTS,
    offset=st.sampled_from([0.0, 137.0, 25_000.0]),
    polygons_only=st.booleans(),
    seed=st.integers(0, 999),
)
def test_a_segment_measured_against_the_nearest_parts_has_the_same_bits(parts, offset, polygons_only, seed):
    """GEOS's distance from a segment to some of a geometry's parts (in the geometry's
    order) is its distance to the whole geometry, bit for bit, when every other part is
    more than the slack (1e-9 m per metre of coordinate magnitude) farther: the claim
    ``_steps_by_box`` rests on, tested on GEOS itself, near walls and corners (where the
    segment pairs' distances tie) as well as anywhere."""
    geometry = _random_map(parts, offset, polygons_only)
    members = shapely.get_parts(geometry)
    rng = np.random.default_rng(seed)
    # Segments near the parts' vertices, short and long, some parallel to an edge.
    vertices = shapely.get_coordinates(geometry)
    start = vertices[rng.integers(len(vertices), size=400)] + rng.normal(0.0, 0.6, (400, 2))
    step = rng.normal(0.0, 0.3, (400, 2))
    edge = vertices[rng.integers(len(vertices), size=400)] - vertices[rng.integers(len(vertices), size=400)]
    parallel = rng.random(400) < 0.3
    step[parallel] = 0.05 * edge[parallel]
    segments = shapely.linestrings(np.stack([start, start + step], axis=1))
    each = shapely.distance(segments[:, None], members[None, :])  # (n, parts)
    whole = shapely.distance(segments, geometry)
    slack = 1e-9 * (1.0 + float(np.abs(shapely.bounds(geometry)).max()) + float(np.abs(start).max()) + 1.0)
    for i in range(len(segments)):
        nearest = each[i].min()
        # Some of the parts, the nearest among them, the rest more than the slack farther.
        far = each[i] > nearest + slack
        if far.all() or not far.any():
            continue
        chosen = ~far | (rng.random(len(members)) < 0.3)  # and some of the far ones
        if chosen.all():
            continue
        subset = [members[j] for j in np.flatnonzero(chosen)]
        target = subset[0] if len(subset) == 1 else shapely.GeometryCollection(subset)
        assert shapely.distance(segments[i], target) == whole[i], (i, target.wkt, geometry.wkt)


@settings(max_examples=25, deadline=None)
@given(parts=_PARTS, polygons_only=st.booleans(), seed=st.integers(0, 999))
def test_random_maps_keep_every_promise(parts, polygons_only, seed):
    """On random maps of separate parts, planning ticks anywhere: the row minima, the
    values a verdict can depend on, the verdicts and the costs are the exact computation's."""
    geometry = _random_map(parts, 0.0, polygons_only)
    index = static_index(geometry)
    assert index is not None
    rng = np.random.default_rng(seed)
    for context in _random_ticks(geometry, 3, rng, region=(-0.5, 10.5, -0.5, 7.5)):
        exact = context.static_sweep_distance
        for t in (-math.inf, 0.0, 0.3):
            _check_bounded(static_map.static_sweep_distance(_fresh(context), t), exact, t)
        _check_components(context, exact, 0.0)


@settings(max_examples=60, deadline=None)
@given(parts=_PARTS, polygons_only=st.booleans())
def test_each_box_names_the_parts_it_covers(parts, polygons_only):
    """Every part a box's ``nearby`` geometry leaves out lies inside the other boxes (so
    their bound bounds its distance), and ``nearby`` keeps the geometry's order."""
    geometry = _random_map(parts, 0.0, polygons_only)
    index = static_index(geometry)
    members = list(shapely.get_parts(geometry))
    for b, (nearby, partial) in enumerate(zip(index.nearby, index.partial, strict=True)):
        if not partial:
            assert nearby is geometry
            continue
        own = [nearby] if nearby.geom_type != "GeometryCollection" else list(shapely.get_parts(nearby))
        assert 0 < len(own) < len(members)
        place = -1  # own is a subsequence of the members (maps may repeat a part)
        for g in own:
            place = next(j for j in range(place + 1, len(members)) if members[j].equals_exact(g, 0.0))
        others = shapely.union_all([shapely.box(*box) for i, box in enumerate(index.boxes) if i != b])
        for j, m in enumerate(members):
            if not any(m.equals_exact(g, 0.0) for g in own):
                assert others.buffer(1e-9 * (1 + index.scale)).covers(m), (b, j)


def test_the_corridor_measures_most_steps_against_one_wall(corridor, monkeypatch):
    """The corridor's walls are 3.1 m apart: a measured step a verdict cannot depend on is,
    unless it stands still, nearest one wall by far and measured against that wall only."""
    registry, scenario = corridor
    whole = []
    measure = static_map._measure

    def counting(geometry, segments, radius_m):  # against the whole geometry, repeats measured once
        whole.append(len(segments))
        return measure(geometry, segments, radius_m)

    monkeypatch.setattr(static_map, "_measure", counting)
    _, _, captured = _episode(registry, scenario, "enhanced_map", monkeypatch, reference=False)
    ticks = {id(context): context for context, _, _ in captured}
    measured = sum(int(vars(c)[static_map._TICK_KEY].exact.sum()) for c in ticks.values())
    assert 0 < sum(whole) < 0.25 * measured  # the rest against one wall
