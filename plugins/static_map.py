"""Built-in static-map components: ``static_collision`` (a constraint) and
``static_clearance`` (a cost term), both on the distance from every rollout step's swept
segment to the scenario's static geometry (walls, boxes).

Both read :func:`static_sweep_distance`, which gives every value a verdict or a cost can
depend on exactly as ``TickContext.static_sweep_distance`` does (the same shapely distance
on the same segments) but computes it only for the segments that can matter: a lower
bound from the geometry's boxes (:func:`static_index`, built once per geometry object)
proves the others no nearer than their rollout's least distance (all ``static_clearance``
reads) and farther than the constraint's margin (all ``static_collision`` compares). A
segment whose nearest box is proved nearer than the others is measured against the parts
of the geometry that box covers only, which gives the same bits (see
:func:`_steps_by_box`).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.plugin import Constraint, ConstraintResult, CostTerm, TickContext, hookimpl
from navkit_builtins.cost_terms import exponential_proximity

# --- the per-geometry structure ---------------------------------------------------------

_MAX_BOXES = 8  # boxes tested per segment each tick: more are merged (k-d halving)
_MIN_FILL = 0.5  # a polygonal part filling less of its bounding box than this is split
_MAX_DEPTH = 3  # in quadrants, at most this many times (64 cells)
_CACHE_SIZE = 32  # geometries whose structure is kept (each entry holds its geometry)
_RELATIVE_SLACK = 1e-9  # the lower bound's slack per metre of coordinate magnitude


@dataclass(frozen=True, eq=False)
class StaticIndex:
    """What a static geometry allows, computed once: axis-aligned boxes (B, 4) of minx,
    miny, maxx, maxy [m] whose union covers the geometry (its parts' bounding boxes,
    poorly filled polygonal parts split into quadrants, then merged to at most 8),
    ``scale`` [m], the largest coordinate magnitude of the geometry, ``nearby`` (B,), for
    each box the geometry of the parts it covers, in the geometry's order (a part, a
    collection of them, or the geometry itself), and ``partial`` (B,), whether that is
    only some of the parts."""

    geometry: Any
    boxes: NDArray[np.float64]
    scale: float
    nearby: NDArray[np.object_] = field(default_factory=lambda: np.empty(0, dtype=object))
    partial: NDArray[np.bool_] = field(default_factory=lambda: np.empty(0, dtype=bool))


_INDEX: dict[int, StaticIndex] = {}
_INDEX_LOCK = threading.Lock()


def _pieces(part: Any, cell: tuple[float, float, float, float], depth: int, pad: float) -> list[tuple[float, ...]]:
    """Boxes covering ``part`` (which lies within ``cell``), each at most its cell."""
    minx, miny, maxx, maxy = part.bounds
    box = (max(minx - pad, cell[0]), max(miny - pad, cell[1]), min(maxx + pad, cell[2]), min(maxy + pad, cell[3]))
    area = (maxx - minx) * (maxy - miny)
    # Only a valid polygon is split: its closed quadrants' clips cover it (no spikes).
    polygonal = part.geom_type in ("Polygon", "MultiPolygon") and part.is_valid
    if depth >= _MAX_DEPTH or not polygonal or not area > 0 or part.area >= _MIN_FILL * area:
        return [box]
    midx, midy = (minx + maxx) / 2, (miny + maxy) / 2
    out: list[tuple[float, ...]] = []
    for q in ((minx, miny, midx, midy), (midx, miny, maxx, midy), (minx, midy, midx, maxy), (midx, midy, maxx, maxy)):
        # Closed quadrants cover the part; the clip's rounding is within the pad.
        q = (q[0] - pad, q[1] - pad, q[2] + pad, q[3] + pad)
        try:
            piece = shapely.clip_by_rect(part, *q)
        except shapely.errors.GEOSException:
            # GEOS cannot clip some degenerate parts (a sliver with vertices 1e-30 m apart):
            # the part's own box still covers it, which is all a lower bound needs.
            return [box]
        if not piece.is_empty:
            out += _pieces(piece, q, depth + 1, pad)
    return out or [box]


def _merge(boxes: NDArray[np.float64], groups: int, members: NDArray[np.intp] | None = None) -> list[NDArray[np.intp]]:
    """At most ``groups`` sets of the (n, 4) ``boxes`` (their indices among ``members``, all
    of them unless given), halved along the wider spread of their centres."""
    if members is None:
        members = np.arange(len(boxes))
    if groups <= 1 or len(members) <= 1:
        return [members]
    if len(members) <= groups:
        return [members[i : i + 1] for i in range(len(members))]
    own = boxes[members]
    centres = (own[:, :2] + own[:, 2:]) / 2
    order = np.argsort(centres[:, int(np.argmax(np.ptp(centres, axis=0)))], kind="stable")
    low, high = members[order[: len(members) // 2]], members[order[len(members) // 2 :]]
    return _merge(boxes, groups // 2, low) + _merge(boxes, groups - groups // 2, high)


def _build_index(geometry: Any) -> StaticIndex | None:
    if shapely.is_empty(geometry):
        return None
    bounds = np.asarray(shapely.bounds(geometry), dtype=float)
    if not np.isfinite(bounds).all():
        return None
    scale = float(np.abs(bounds).max())
    pad = _RELATIVE_SLACK * (1.0 + scale)
    boxes: list[tuple[float, ...]] = []
    parts: list[tuple[tuple[int, ...], Any]] = []  # the non-collection parts and where they are
    part_of: list[int] = []  # each box's part, in ``parts``
    stack: list[tuple[tuple[int, ...], Any]] = [((), geometry)]
    while stack:  # down to the non-collection parts
        place, g = stack.pop()
        if shapely.is_empty(g):
            continue
        if g.geom_type in ("MultiPoint", "MultiLineString", "MultiPolygon", "GeometryCollection"):
            stack.extend(((*place, i), part) for i, part in enumerate(shapely.get_parts(g)))
            continue
        b = g.bounds
        pieces = _pieces(g, (b[0] - pad, b[1] - pad, b[2] + pad, b[3] + pad), 0, pad)
        boxes += pieces
        part_of += [len(parts)] * len(pieces)
        parts.append((place, g))
    if not boxes:
        return None
    each = np.array(boxes, dtype=float)
    groups = _merge(each, _MAX_BOXES)
    merged = np.array([np.concatenate([each[g, :2].min(axis=0), each[g, 2:].max(axis=0)]) for g in groups])
    merged.setflags(write=False)
    nearby = np.full(len(groups), geometry, dtype=object)
    partial = np.zeros(len(groups), dtype=bool)
    for i, g in enumerate(groups):
        covered = sorted((parts[j] for j in set(np.asarray(part_of)[g].tolist())), key=lambda part: part[0])
        if len(covered) < len(parts):  # in the geometry's own order, as GEOS reads the whole
            nearby[i] = covered[0][1] if len(covered) == 1 else shapely.GeometryCollection([c[1] for c in covered])
            partial[i] = True
    nearby.setflags(write=False)
    partial.setflags(write=False)
    return StaticIndex(geometry, merged, scale, nearby, partial)


def static_index(geometry: Any) -> StaticIndex | None:
    """The structure of ``geometry`` for :func:`static_sweep_distance`, built on first use
    and cached per geometry object (keyed by ``id`` and holding the geometry, so the key
    stays its own; at most 32 are kept). None when the geometry is None or empty or
    its bounds are not finite (then every distance is computed)."""
    if geometry is None:
        return None
    entry = _INDEX.get(id(geometry))
    if entry is None or entry.geometry is not geometry:
        entry = _build_index(geometry) or StaticIndex(geometry, np.empty((0, 4)), math.nan)
        with _INDEX_LOCK:
            if len(_INDEX) >= _CACHE_SIZE:
                _INDEX.pop(next(iter(_INDEX)))
            _INDEX[id(geometry)] = entry
    return entry if len(entry.boxes) else None


# --- per tick ---------------------------------------------------------------------------

_TICK_KEY = "_static_map_sweep"  # this module's per-tick state, in the context's __dict__


@dataclass(eq=False)
class _TickState:
    # (H, K): step-major, so that the reductions over each rollout's steps are fast
    bound: NDArray[np.float64]  # the lower bound
    distance: NDArray[np.float64]  # exact where ``exact``, else ``bound``; read-only
    exact: NDArray[np.bool_]
    exact_at_most: float


def _segments(context: TickContext, step: NDArray[np.intp], row: NDArray[np.intp]) -> NDArray[np.float64]:
    """(n, 2, 2) the swept segments (start, end; x, y [m]) of the given steps of the given
    rollouts: from the previous pose (the robot's position for step 0) to the step's pose."""
    k, h, n = context.trajectories.shape
    poses = context.trajectories.reshape(k * h, n)
    pose = row * h + step
    segments = np.empty((len(step), 2, 2))
    segments[:, 1] = np.take(poses, pose, axis=0)[:, :2]
    segments[:, 0] = np.take(poses, pose - 1, axis=0)[:, :2]  # step 0: another rollout's pose, replaced:
    segments[step == 0, 0] = context.state.position
    return segments


def _exact_steps(context: TickContext, steps: NDArray[np.intp]) -> NDArray[np.float64]:
    """What ``TickContext.static_sweep_distance`` computes, for the flat step-major indices
    (h K + k) given: the same shapely distance on the same line strings."""
    step, row = np.divmod(steps, context.trajectories.shape[0])
    return _exact(context.static_geometry, _segments(context, step, row).reshape(-1, 4), context.limits.radius_m)


def _steps_by_box(
    context: TickContext,
    index: StaticIndex,
    steps: NDArray[np.intp],
    whole: NDArray[np.bool_],
    per_box: list[NDArray[np.float64]],
    slack: float,
) -> NDArray[np.float64]:
    """What :func:`_exact_steps` computes for the flat step-major indices (h K + k) given, the
    same bits, with most moving steps measured against the ``nearby`` geometry of their
    nearest box. ``whole`` (n,): the steps measured against the whole geometry regardless
    (those a verdict can depend on); ``per_box``: each box's (H, K) squared gap to the
    steps; ``slack`` [m] the bound's.

    A step's value against its box's parts is kept only if the other boxes' bound is at
    least as far: then every other part is more than the slack farther than the nearest
    point found, and GEOS, which takes the least over the parts' segment pairs and skips a
    pair only when its envelope is already farther than the least so far, finds the same
    least pair and computes it the same way, whichever part it reads first. Elsewhere the
    step is measured against the whole geometry."""
    geometry, radius_m = context.static_geometry, context.limits.radius_m
    step, row = np.divmod(steps, context.trajectories.shape[0])
    segments = _segments(context, step, row).reshape(-1, 4)
    moving = (segments[:, 0] != segments[:, 2]) | (segments[:, 1] != segments[:, 3])
    apart = np.flatnonzero(moving & ~whole)  # standing still: measured once per point, below
    values = np.empty(len(steps))
    if len(apart):
        gaps = np.array([d2.reshape(-1)[steps[apart]] for d2 in per_box])  # (B, n)
        box = np.argmin(gaps, axis=0)
        gaps[box, np.arange(len(apart))] = np.inf
        other = np.sqrt(gaps.min(axis=0)) - (radius_m + slack)  # the other boxes' bound
        other[~index.partial[box]] = np.inf  # measured against the whole geometry anyway
        lines = shapely.linestrings(segments[apart].reshape(-1, 2, 2))
        values[apart] = shapely.distance(lines, index.nearby[box]) - radius_m
        whole = whole | ~moving
        whole[apart[~(values[apart] <= other)]] = True
    else:
        whole = np.ones(len(steps), dtype=bool)
    values[whole] = _exact(geometry, segments[whole], radius_m)
    return values


def _exact(geometry: Any, segments: NDArray[np.float64], radius_m: float) -> NDArray[np.float64]:
    """shapely's distance from the (n, 4) segments (start x, y, end x, y) to ``geometry``,
    less the radius. Repeated zero-length segments (the poses of a candidate standing
    still) are measured once."""
    n = len(segments)
    still = np.flatnonzero((segments[:, 0] == segments[:, 2]) & (segments[:, 1] == segments[:, 3]))
    if len(still) > 1:
        points = segments[still, 0] + 1j * segments[still, 1]
        _, first, inverse = np.unique(points, return_index=True, return_inverse=True)
        keep = np.ones(n, dtype=bool)
        keep[still] = False
        keep[still[first]] = True
        kept = np.flatnonzero(keep)
        values = np.empty(n)
        values[kept] = _measure(
            geometry, segments[kept], radius_m
        )  # not _exact again: distinct still points stay distinct
        values[still] = values[still[first]][inverse.reshape(-1)]
        return values
    return _measure(geometry, segments, radius_m)


def _measure(geometry: Any, segments: NDArray[np.float64], radius_m: float) -> NDArray[np.float64]:
    """shapely's distance from every one of the (n, 4) segments to ``geometry``, less the radius."""
    lines = shapely.linestrings(segments.reshape(len(segments), 2, 2))
    return shapely.distance(lines, geometry) - radius_m


def _tick_state(context: TickContext, index: StaticIndex, exact_at_most: float) -> _TickState:
    trajectories = context.trajectories
    k, h, _ = trajectories.shape
    end = np.empty((2, h, k))  # x, y of every step's end, (H, K) each
    end[0], end[1] = trajectories[:, :, 0].T, trajectories[:, :, 1].T
    start = np.empty((2, h, k))
    start[:, 0] = np.reshape(context.state.position, (2, 1))
    start[:, 1:] = end[:, :-1]
    low, high = np.minimum(start, end), np.maximum(start, end)
    (x0, y0), (x1, y1) = low.min(axis=(1, 2)).tolist(), high.max(axis=(1, 2)).tolist()
    lox, loy, hix, hiy = low[0], low[1], high[0], high[1]
    gap2 = None
    per_box: list[NDArray[np.float64]] = []  # each box's squared gap to the steps, (H, K)
    for bx0, by0, bx1, by1 in index.boxes:  # squared distance between the step's and a box
        d2 = None
        for b0, b1, lo, hi, c0, c1 in ((bx0, bx1, lox, hix, x0, x1), (by0, by1, loy, hiy, y0, y1)):
            if b0 <= c0 and c1 <= b1:  # the box spans every step along this axis: no gap
                continue
            d = np.maximum(b0 - hi, lo - b1)
            np.maximum(d, 0.0, out=d)
            d *= d
            d2 = d if d2 is None else np.add(d2, d, out=d2)
        if d2 is None:
            d2 = np.zeros((h, k))
        per_box.append(d2)
        gap2 = d2 if gap2 is None else np.minimum(gap2, d2, out=None if gap2 is per_box[0] else gap2)
    magnitude = max(index.scale, -x0, x1, -y0, y1)
    slack = _RELATIVE_SLACK * (1.0 + magnitude)
    bound = np.sqrt(gap2, out=gap2)
    bound -= context.limits.radius_m + slack
    # First the steps the bound puts within twice the slack of each rollout's least bound
    # (its least exact value is among them when the bound is tight, as it is for boxes),
    # and the steps it cannot prove farther than exact_at_most; then, should the bound
    # have been loose, every step it cannot prove at least as far as the rollout's least
    # exact value. A NaN bound (from a NaN pose) proves nothing: the step is measured (and
    # shapely refuses it, as it does in the context's array).
    cut = np.maximum(bound.min(axis=0) + 2 * slack, exact_at_most)
    distance = bound.copy()
    flat = distance.reshape(-1)
    exact = ~(bound > cut)
    need = np.flatnonzero(exact)
    if index.partial.any():
        flat[need] = _steps_by_box(context, index, need, ~(bound.reshape(-1)[need] > exact_at_most), per_box, slack)
    else:
        flat[need] = _exact_steps(context, need)
    least = np.full(k, np.inf)
    np.minimum.at(least, need % k, flat[need])
    loose = ~(least <= cut)
    if loose.any():
        more = np.flatnonzero(~exact & ~(bound >= least) & loose)
        if len(more):
            flat[more] = _exact_steps(context, more)
            exact.reshape(-1)[more] = True
    distance.setflags(write=False)
    bound.setflags(write=False)
    return _TickState(bound, distance, exact, exact_at_most)


def static_sweep_distance(context: TickContext, exact_at_most: float = -math.inf) -> NDArray[np.float64]:
    """(K, H) distance [m] from the robot's surface to the static geometry during each
    rollout step, as ``TickContext.static_sweep_distance`` but exact only where it can
    matter. The returned array D (read-only):

    - is exactly ``context.static_sweep_distance`` wherever that is <= ``exact_at_most``
      [m], and at every row's least value: ``D.min(axis=1)`` equals the context's;
    - is elsewhere a lower bound of it, > ``exact_at_most`` and >= the row's least value
      (the distance from the step's bounding box to the nearest box of
      :func:`static_index`, less the radius and a slack of 1e-9 m per metre of coordinate
      magnitude, which covers rounding).

    So ``D <= m`` equals ``context.static_sweep_distance <= m`` element by element for any
    m <= ``exact_at_most``, and any function of the row minima is unchanged. Computed once
    per tick (and extended if a later call asks for a larger ``exact_at_most``); the
    context's own array is returned when it has already been computed this tick, or when
    there is no static geometry (+inf everywhere) or nothing to bound it with (empty).
    """
    if "static_sweep_distance" in vars(context):  # already computed, exactly, this tick
        return context.static_sweep_distance
    index = static_index(context.static_geometry)
    if index is None or context.trajectories.size == 0:
        return context.static_sweep_distance
    state: _TickState | None = vars(context).get(_TICK_KEY)
    if state is None:
        state = _tick_state(context, index, exact_at_most)
        object.__setattr__(context, _TICK_KEY, state)
    elif exact_at_most > state.exact_at_most:
        more = np.flatnonzero(~state.exact & ~(state.bound > exact_at_most))
        if len(more):
            distance, exact = state.distance.copy(), state.exact.copy()
            distance.reshape(-1)[more] = _exact_steps(context, more)
            exact.reshape(-1)[more] = True
            distance.setflags(write=False)
            state.distance, state.exact = distance, exact
        state.exact_at_most = exact_at_most
    return state.distance.T


# --- components -------------------------------------------------------------------------


@dataclass(frozen=True)
class StaticCollisionConstraint(Constraint):
    """Rejects rollouts whose swept path comes within ``margin_m`` of static geometry (the
    robot's surface touching a wall at 0).

    Admits everything when the scenario has no static geometry."""

    name = "static_collision"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    static = True
    rejection = "rollout touches static geometry by t+{time_s:.2f} s"
    margin_m: float = 0.0
    """[m] The clearance required between the robot's surface and the static geometry along each rollout
    step's swept segment: a step at most this far from it is rejected, so 0 rejects touching. A finite
    number >= 0."""

    def __post_init__(self) -> None:
        if not (self.margin_m >= 0 and math.isfinite(self.margin_m)):
            raise ValueError(f"margin_m must be a finite number >= 0, found {self.margin_m!r}")

    def evaluate(self, context: TickContext) -> ConstraintResult:
        # Exact wherever it is <= margin_m, so the verdict and the first step are the context's.
        touching = static_sweep_distance(context, exact_at_most=self.margin_m) <= self.margin_m  # (K, H)
        admissible = ~touching.any(axis=1)
        first = np.argmax(touching, axis=1)
        time_s = np.where(admissible, np.nan, context.time_axis[first])
        return ConstraintResult(admissible, time_s, np.full(len(admissible), -1, dtype=np.int64))


@dataclass(frozen=True)
class StaticClearanceCost(CostTerm):
    """exp(gain (d_safe - s)), s the least distance [m] between the robot's surface and the
    static geometry along the rollout; 0 without static geometry."""

    name = "static_clearance"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    span_floor = 1.0  # the cost at s = d_safe
    gain: float = 5.0
    """[1/m] The gain inside the exponent, as ``clearance``'s: the cost is about 1 at d_safe and
    multiplies by e for every 1 / gain metres nearer. A finite positive number."""

    def __post_init__(self) -> None:
        if not (self.gain > 0 and math.isfinite(self.gain)):
            raise ValueError(f"gain must be a finite positive number, found {self.gain!r}")

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        # Row minima are exact.
        return exponential_proximity(static_sweep_distance(context).min(axis=1), context.d_safe, self.gain)


@hookimpl
def register_constraints() -> list[type[Constraint]]:
    return [StaticCollisionConstraint]


@hookimpl
def register_cost_terms() -> list[type[CostTerm]]:
    return [StaticClearanceCost]
