"""The compiled nearest-obstacle kernel of ``navkit[fast]`` (numba). Imported only by
:mod:`navkit.kernels`, which documents what it computes; every operation below mirrors
that module's numpy pass in value and order, so the two give the same bits."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False, nogil=True)
def nearest_pass_compiled(
    trajectories,
    here,
    obstacle_now,
    path,
    contact,
    widen,
    surface,
    between_steps,
    half_step,
    rows,
    sampled,
    exact_below,
):  # pragma: no cover - compiled
    """As :func:`navkit.kernels.nearest_pass`, with ``path`` (H, N, 2) step-major and the
    widening terms stacked (T, H, N).

    Laid out for the CPU's vector units: for each step and obstacle, one loop over every
    candidate, with no branch in it (the minimum taken by selection), over the rollout
    positions transposed to (H, K). The exact closest approach of a step, where its ends
    are close, is computed in a scalar loop over just those candidates, before the
    widening is subtracted and the minimum taken. Each value is the same operations in the
    same order as the numpy pass, and obstacles are taken in row order with a strict
    comparison, so the minimum and its first row are the same bits."""
    k, h = trajectories.shape[0], trajectories.shape[1]
    n = path.shape[1]
    t = widen.shape[0]
    xs = np.empty((h, k))
    ys = np.empty((h, k))
    for c in range(k):
        for s in range(h):
            xs[s, c] = trajectories[c, s, 0]
            ys[s, c] = trajectories[c, s, 1]
    least = np.empty((h, k))
    nearest_row = np.zeros((h, k), dtype=np.int64)
    least_sampled = np.empty((h, k) if sampled else (0, 0))
    start = np.empty(n)
    for j in range(n):
        start[j] = math.hypot(here[0] - obstacle_now[j, 0], here[1] - obstacle_now[j, 1]) - contact[j]
    previous = np.empty((n, k) if between_steps else (0, 0))  # each obstacle's sampled distance at the step before
    value = np.empty(k)
    for s in range(h):
        best = least[s]
        best_row = nearest_row[s]
        x = xs[s]
        y = ys[s]
        for c in range(k):
            best[c] = np.inf
        if sampled:
            for c in range(k):
                least_sampled[s, c] = np.inf
        for j in range(n):
            ox = path[s, j, 0]
            oy = path[s, j, 1]
            radii = contact[j] if surface else 0.0  # less 0.0: the same bits
            if between_steps:
                ends = previous[j]
                first = start[j]
                close = 0
                for c in range(k):
                    dx = x[c] - ox
                    dy = y[c] - oy
                    d = math.sqrt(dx * dx + dy * dy) - radii
                    if sampled:
                        kept = least_sampled[s, c]
                        least_sampled[s, c] = d if d < kept else kept
                    before = first if s == 0 else ends[c]
                    ends[c] = d
                    lesser = before if before < d else d
                    value[c] = lesser
                    close += lesser - half_step < exact_below
                if close:
                    for c in range(k):
                        if value[c] - half_step < exact_below:
                            if s > 0:
                                rx, ry = xs[s - 1, c], ys[s - 1, c]
                                px, py = path[s - 1, j, 0], path[s - 1, j, 1]
                            else:
                                rx, ry = here[0], here[1]
                                px, py = obstacle_now[j, 0], obstacle_now[j, 1]
                            a0 = rx - px
                            a1 = ry - py
                            d0 = (x[c] - ox) - a0
                            d1 = (y[c] - oy) - a1
                            length2 = d0 * d0 + d1 * d1
                            q = -(a0 * d0 + a1 * d1) / (length2 if length2 > 0 else 1.0)
                            q = q if q > 0.0 else 0.0
                            q = q if q < 1.0 else 1.0
                            value[c] = math.hypot(a0 + q * d0, a1 + q * d1) - contact[j]
            else:
                for c in range(k):
                    dx = x[c] - ox
                    dy = y[c] - oy
                    d = math.sqrt(dx * dx + dy * dy) - radii
                    if sampled:
                        kept = least_sampled[s, c]
                        least_sampled[s, c] = d if d < kept else kept
                    value[c] = d
            # The widening, each term in turn (a missing one as 0.0: the same bits), then
            # the minimum over obstacles so far, the first row kept on ties.
            if t > 2:
                for i in range(t):
                    wi = widen[i, s, j]
                    for c in range(k):
                        value[c] = value[c] - wi
            w0 = widen[0, s, j] if 0 < t <= 2 else 0.0
            w1 = widen[1, s, j] if t == 2 else 0.0
            for c in range(k):
                d = (value[c] - w0) - w1
                kept = best[c]
                take = d < kept
                best[c] = d if take else kept
                best_row[c] = j if take else best_row[c]
    distance = np.ascontiguousarray(least.T)
    row = np.ascontiguousarray(nearest_row.T) if rows else np.zeros((k, h), dtype=np.int64)
    return distance, row, np.ascontiguousarray(least_sampled.T) if sampled else np.empty((0, 0))


@njit(cache=True, fastmath=False, nogil=True)
def closest_approach_compiled(trajectories, point, slack, out):  # pragma: no cover - compiled
    """As :func:`navkit.kernels.closest_approach`, into ``out`` (K,): the least over each
    rollout's poses of ``hypot`` (the C library's, as numpy's) to ``point``, with one exact
    shortcut: a pose whose squared distance exceeds (the least so far + ``slack``)^2 is
    farther than that least whatever the rounding, and its ``hypot`` is not taken."""
    for c in range(trajectories.shape[0]):
        best = np.inf
        for s in range(trajectories.shape[1]):
            dx = trajectories[c, s, 0] - point[0]
            dy = trajectories[c, s, 1] - point[1]
            bound = best + slack
            if dx * dx + dy * dy > bound * bound:  # never true while best is inf
                continue
            d = math.hypot(dx, dy)
            if d < best:
                best = d
        out[c] = best
    return out
