"""Exact pruning of the obstacles and (candidate, obstacle) pairs a tick need not measure.

:class:`navkit.plugin.context.TickContext` measures distances between every candidate's
rollout and every obstacle; with many obstacles most of them are never the nearest to any
candidate, and most (candidate, obstacle) pairs never meet a term's rule. The bounds here
leave out only what provably cannot change a result: the least distances, the rows they
belong to, and the pairs a term sums or counts over are the same bits with and without
pruning (tests/test_exact_pruning.py). Sizes: K candidates, H rollout steps, N obstacles,
G groups of candidates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from navkit.kernels import PRUNE_SLACK_M, may_be_least

#: Candidates per group, taken by final heading, in :meth:`TickContext.final_pairs`.
FINAL_GROUP = 16
#: Elements of one block of (group, obstacle) temporaries in :func:`final_groups`.
FINAL_BLOCK_ELEMENTS = 1 << 13
#: (G, N) the least and the greatest centre distance [m] and the least |bearing| [rad] of
#: :func:`final_bounds`.
FinalBounds = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


def dominated_nowhere(lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(N,) whether obstacle n, with bounds lower <= distance <= upper (N, H) at each step, may
    be the nearest at some step: its lower bound reaches the least upper bound there."""
    may_be_nearest: NDArray[np.bool_] = np.asarray(may_be_least(lower, upper.min(axis=0)).any(axis=1))
    return may_be_nearest


def final_bounds(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    heading: NDArray[np.float64],
    tx: NDArray[np.float64],
    ty: NDArray[np.float64],
) -> FinalBounds:
    """Bounds on how obstacles at (tx, ty) [m] (N,) are seen from a group's poses: x, y [m]
    and heading [rad] are (2, G, 1), the least and greatest over each group's poses (see
    :func:`final_groups`). Returns (G, N) the least and the greatest centre
    distance [m] and the least |bearing| [rad] any pose of the group can see the obstacle at."""
    (x_low, x_high), (y_low, y_high), (heading_low, heading_high) = x, y, heading
    gx = np.maximum(np.maximum(x_low - tx, tx - x_high), 0.0)  # to the box
    gy = np.maximum(np.maximum(y_low - ty, ty - y_high), 0.0)
    nearest = np.sqrt(gx * gx + gy * gy)
    fx = np.maximum(np.abs(tx - x_low), np.abs(tx - x_high))  # to its farthest corner
    fy = np.maximum(np.abs(ty - y_low), np.abs(ty - y_high))
    farthest = np.sqrt(fx * fx + fy * fy)
    radius = 0.5 * np.sqrt((x_high - x_low) ** 2 + (y_high - y_low) ** 2)  # (G, 1)
    ox, oy = tx - 0.5 * (x_low + x_high), ty - 0.5 * (y_low + y_high)  # from the box's centre
    apart = np.sqrt(ox * ox + oy * oy)
    with np.errstate(invalid="ignore", divide="ignore"):
        seen = np.arcsin(np.minimum(radius / apart, 1.0))
    mid = np.arctan2(oy, ox) - 0.5 * (heading_low + heading_high)
    # within [-pi, pi] (a bound: no need of wrap_angle's bits)
    mid -= 2.0 * math.pi * np.rint(mid / (2.0 * math.pi))
    # 0 when the obstacle is within the circle around the group's box.
    least_bearing = np.where(
        apart > radius + PRUNE_SLACK_M,
        np.maximum(np.abs(mid) - seen - 0.5 * (heading_high - heading_low), 0.0),
        0.0,
    )
    return nearest, farthest, least_bearing


def may_match(
    bounds: FinalBounds,
    rules: Sequence[tuple[float, float, float]],
) -> NDArray[np.bool_]:
    """(G, N) whether some pose of group g may see obstacle n as one of ``rules`` (bearing_rad,
    min_m, max_m) asks, given :func:`final_bounds`."""
    nearest, farthest, least_bearing = bounds
    may = np.zeros(nearest.shape, dtype=bool)
    for bearing_rad, min_m, max_m in rules:
        may |= (
            (least_bearing <= bearing_rad + PRUNE_SLACK_M)
            & (farthest + PRUNE_SLACK_M > min_m)
            & (nearest - PRUNE_SLACK_M <= max_m)
        )
    return may


def step_boxes(trajectories: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(H, 2) the least and (H, 2) the greatest x, y [m] over every candidate's position
    (trajectories (K, H, 3)) at each rollout step: the box each step's positions lie in."""
    # Over contiguous (H, K) copies: reducing the strided (K, H, 2) view over its first
    # axis is several times slower.
    x, y = np.ascontiguousarray(trajectories[:, :, 0].T), np.ascontiguousarray(trajectories[:, :, 1].T)
    return np.stack([x.min(axis=1), y.min(axis=1)], axis=1), np.stack([x.max(axis=1), y.max(axis=1)], axis=1)


def obstacles_that_may_be_nearest(
    path: NDArray[np.float64],
    boxes: tuple[NDArray[np.float64], NDArray[np.float64]],
    contact_distance: NDArray[np.float64] | None,
    *,
    start: NDArray[np.float64] | None = None,
    half_step: float = 0.0,
    widening: Sequence[NDArray[np.float64]] = (),
    also_sampled: bool = False,
) -> NDArray[np.intp]:
    """Rows (ascending) of the obstacles whose path (N, H, 2) [m] may bring them nearest to
    some candidate at some step, the candidates' positions in ``boxes`` (:func:`step_boxes`).

    At step h every candidate's position lies in the box, so an obstacle's distance to it
    is at least its distance to the box, lb(n, h), and at most its distance to the box's
    farthest corner, ub(n, h) (less ``contact_distance`` (N,) [m] for surface distances;
    less each (N, H) term of ``widening`` [m]). ``start`` (N,) [m], the distance from the
    robot now, asks for distances between steps: the least over each step's two ends, lb
    less ``half_step`` [m]. At every (k, h) the nearest obstacle is within min_n ub(n, h), so
    an obstacle with lb(n, h) > min_m ub(m, h) at every h is never the nearest, nor tied
    with it. :data:`PRUNE_SLACK_M` on each side covers rounding. also_sampled: keep too what
    the sampled distance (no sweep, no widening) may need.
    """
    n = path.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.intp)
    low, high = boxes  # (H, 2)
    px, py = path[..., 0], path[..., 1]  # (N, H)
    gx = np.maximum(np.maximum(low[:, 0] - px, px - high[:, 0]), 0.0)  # to the box
    gy = np.maximum(np.maximum(low[:, 1] - py, py - high[:, 1]), 0.0)
    fx = np.maximum(np.abs(px - low[:, 0]), np.abs(px - high[:, 0]))  # to its farthest corner
    fy = np.maximum(np.abs(py - low[:, 1]), np.abs(py - high[:, 1]))
    lower = np.sqrt(gx * gx + gy * gy)
    upper = np.sqrt(fx * fx + fy * fy)
    if contact_distance is not None:
        lower = lower - contact_distance[:, None]
        upper = upper - contact_distance[:, None]
    keep = np.zeros(n, dtype=bool)
    if also_sampled:
        keep |= dominated_nowhere(lower, upper)
    if start is not None:
        lower = np.minimum(np.concatenate([start[:, None], lower[:, :-1]], axis=1), lower) - half_step
        upper = np.minimum(np.concatenate([start[:, None], upper[:, :-1]], axis=1), upper)
    for term in widening:
        lower = lower - term
        upper = upper - term
    keep |= dominated_nowhere(lower, upper)
    return np.flatnonzero(keep)


def final_groups(
    columns: tuple[tuple[NDArray[np.float64], ...], tuple[NDArray[np.float64], ...]],
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], FinalBounds]:
    """The candidates grouped by final heading, :data:`FINAL_GROUP` a group: their order,
    each group's first position in it and size, and the (G, N) bounds of :func:`final_bounds`.
    columns: (K,) final x, y [m] and heading [rad] of the rollouts, and (N,) x, y [m] of the
    obstacles' predictions at the final instant."""
    (x, y, heading), (tx, ty) = columns
    k = x.shape[0]
    order = np.argsort(heading, kind="stable")
    starts = np.arange(0, k, FINAL_GROUP)
    ends: NDArray[np.intp] = np.append(starts, k)
    sizes = np.diff(ends)
    grouped_x, grouped_y, grouped_heading = [
        np.stack([np.minimum.reduceat(a[order], starts), np.maximum.reduceat(a[order], starts)])[:, :, None]
        for a in (x, y, heading)
    ]
    # In blocks of obstacles whose (G, b) temporaries stay small (64 KiB): fresh large
    # temporaries cost more in page faults than the arithmetic on them.
    g, n = starts.shape[0], tx.shape[0]
    bounds: FinalBounds = (np.empty((g, n)), np.empty((g, n)), np.empty((g, n)))
    block = max(1, FINAL_BLOCK_ELEMENTS // g)
    for first in range(0, n, block):
        parts = final_bounds(
            grouped_x, grouped_y, grouped_heading, tx[first : first + block], ty[first : first + block]
        )
        for out, part in zip(bounds, parts, strict=True):
            out[:, first : first + block] = part
    return order, starts, sizes, bounds


def final_pairs(
    groups: tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], FinalBounds],
    rules: Sequence[tuple[float, float, float]],
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(P,) candidate rows and (P,) obstacle rows of the pairs that may match one of
    ``rules`` (bearing_rad, min_m, max_m), given :func:`final_groups`: every member of each
    group whose bounds may match, paired with the obstacle, each pair once."""
    order, starts, sizes, bounds = groups
    flagged, obstacle_rows = np.nonzero(may_match(bounds, rules))
    count = sizes[flagged]
    first_of_pair = np.repeat(np.cumsum(count) - count, count)
    members = np.repeat(starts[flagged], count) + (np.arange(int(count.sum())) - first_of_pair)
    return order[members], np.repeat(obstacle_rows, count)
