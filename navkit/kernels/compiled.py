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
    widening terms stacked (T, H, N)."""
    k, h = trajectories.shape[0], trajectories.shape[1]
    n = path.shape[1]
    t = widen.shape[0]
    distance = np.empty((k, h))
    row = np.zeros((k, h), dtype=np.int64)
    least_sampled = np.empty((k, h)) if sampled else np.empty((0, 0))
    start = np.empty(n)
    for j in range(n):
        dx = here[0] - obstacle_now[j, 0]
        dy = here[1] - obstacle_now[j, 1]
        start[j] = math.hypot(dx, dy) - contact[j]
    previous = np.empty(n)  # this candidate's sampled surface distance at the step before
    for c in range(k):
        for s in range(h):
            x = trajectories[c, s, 0]
            y = trajectories[c, s, 1]
            best = np.inf
            best_row = 0
            best_sampled = np.inf
            for j in range(n):
                dx = x - path[s, j, 0]
                dy = y - path[s, j, 1]
                d = math.sqrt(dx * dx + dy * dy)
                if surface:
                    d = d - contact[j]
                if sampled and d < best_sampled:
                    best_sampled = d
                if between_steps:
                    before = start[j] if s == 0 else previous[j]
                    previous[j] = d
                    lesser = before if before < d else d
                    if lesser - half_step < exact_below:
                        if s > 0:
                            rx, ry = trajectories[c, s - 1, 0], trajectories[c, s - 1, 1]
                            ox, oy = path[s - 1, j, 0], path[s - 1, j, 1]
                        else:
                            rx, ry = here[0], here[1]
                            ox, oy = obstacle_now[j, 0], obstacle_now[j, 1]
                        a0 = rx - ox
                        a1 = ry - oy
                        d0 = (x - path[s, j, 0]) - a0
                        d1 = (y - path[s, j, 1]) - a1
                        length2 = d0 * d0 + d1 * d1
                        q = -(a0 * d0 + a1 * d1) / (length2 if length2 > 0 else 1.0)
                        q = q if q > 0.0 else 0.0
                        q = q if q < 1.0 else 1.0
                        lesser = math.hypot(a0 + q * d0, a1 + q * d1) - contact[j]
                    d = lesser
                for i in range(t):
                    d = d - widen[i, s, j]
                if d < best:
                    best = d
                    best_row = j
            distance[c, s] = best
            if rows:
                row[c, s] = best_row
            if sampled:
                least_sampled[c, s] = best_sampled
    return distance, row, least_sampled
