"""The compiled kernels of MPPI's sampling and scoring (``navkit[fast]``, numba): the
``mppi_sampler`` generator's feasible control sequences and rollouts in one pass, and the
``mppi`` selector's per-step control effort. Imported only where they are used, when
:func:`navkit.kernels.selected_kernel` is ``"numba"``; the numpy path is the code they
replace (``feasible_controls`` and ``rollout_controls``, ``control_effort``).

Every value is computed by the same float64 operations in the same order as the numpy
path, so the two give the same bits: clips as ``np.clip`` (a NaN kept; a value equal to a
bound replaced by an array's bound, kept against a scalar one, which decides the sign of a
zero), sums over steps in step order as ``np.cumsum``, ``cos`` and ``sin`` from the C
library as numpy's. Built without fast-math, so nothing is fused or reordered;
``tests/test_mppi_kernels.py`` checks both against the numpy path, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _clip_to_bounds(x, low, high):  # pragma: no cover - compiled
    """np.clip's value for one float between bounds given as arrays: a NaN kept, a value
    equal to a bound replaced by it (so -0.0 clipped to [0.0, ...] is 0.0)."""
    x = x if (x != x or x > low) else low
    return x if (x != x or x < high) else high


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _clip_to_scalars(x, low, high):  # pragma: no cover - compiled
    """np.clip's value for one float between finite bounds given as scalars: a NaN kept,
    a value equal to a bound kept (so -0.0 clipped to [0.0, ...] stays -0.0)."""
    x = low if x < low else x
    return high if x > high else x


@njit(cache=True, fastmath=False, nogil=True)
def sampled_rollouts(
    unit_noise,
    sigma,
    keep_previous,
    base,
    current,
    bound,
    v_min,
    v_max,
    omega_max,
    window,
    start,
    step_s,
    move_then_turn,
    controls,
    trajectories,
):  # pragma: no cover - compiled
    """Fill ``controls`` (K, H, 2) [v m/s, omega rad/s] with the control sequences of
    ``mppi_sampler`` and ``trajectories`` (K, H, 3) [x m, y m, theta rad] with their
    rollouts, as ``feasible_controls`` then ``rollout_controls`` give them. The caller
    allocates both, as numpy arrays that own their memory, like every other stage's.

    unit_noise: (K, H, 2) standard normal draws, scaled by ``sigma`` (2,) [m/s, rad/s];
    sample 0 gets none when ``keep_previous``. base: (H, 2) the sequence sampled around.
    current: (2,) the robot's velocity now. bound: (H, 2) the most each step's command may
    change (the first over one control period). v_min, v_max [m/s], omega_max [rad/s]: the
    robot's limits. window: (4,) v_low, v_high, omega_low, omega_high of the dynamic
    window the first command is clipped into. start: (3,) x, y, theta now. step_s: (H,)
    each rollout step's duration [s]. move_then_turn: Hahn 2025's Eq. 14 (else turn first).
    """
    k, h = unit_noise.shape[0], unit_noise.shape[1]
    limit_low = np.array([v_min, -omega_max])
    limit_high = np.array([v_max, omega_max])
    wanted_before = np.empty(2)
    change_sum = np.empty(2)
    for c in range(k):
        turned = 0.0
        moved_x = 0.0
        moved_y = 0.0
        theta_before = start[2]
        for s in range(h):
            for a in range(2):
                noise = 0.0 if (keep_previous and c == 0) else unit_noise[c, s, a] * sigma[a]
                wanted = base[s, a] + noise
                change = wanted - (current[a] if s == 0 else wanted_before[a])
                wanted_before[a] = wanted
                change = _clip_to_bounds(change, -bound[s, a], bound[s, a])
                change_sum[a] = change if s == 0 else change_sum[a] + change
                command = _clip_to_scalars(current[a] + change_sum[a], limit_low[a], limit_high[a])
                if s == 0:
                    command = _clip_to_scalars(command, window[2 * a], window[2 * a + 1])
                controls[c, s, a] = command
            v = controls[c, s, 0]
            omega = controls[c, s, 1]
            turn = omega * step_s[s]
            turned = turn if s == 0 else turned + turn
            theta_end = start[2] + turned
            heading = theta_before if move_then_turn else theta_end
            dx = v * math.cos(heading) * step_s[s]
            dy = v * math.sin(heading) * step_s[s]
            moved_x = dx if s == 0 else moved_x + dx
            moved_y = dy if s == 0 else moved_y + dy
            trajectories[c, s, 0] = start[0] + moved_x
            trajectories[c, s, 1] = start[1] + moved_y
            trajectories[c, s, 2] = theta_end
            theta_before = theta_end


@njit(cache=True, fastmath=False, nogil=True)
def squared_change_per_step(controls, current, bound, out):  # pragma: no cover - compiled
    """Fill ``out`` (K, H) with each step's squared change of command, summed over v and
    omega, each in units of ``bound`` (H, 2), the most the acceleration limits allow over
    that step, from ``current`` (2,) the velocity now before the first:
    ``control_effort``'s sum over its last axis, before the mean over steps."""
    k, h = controls.shape[0], controls.shape[1]
    for c in range(k):
        for s in range(h):
            total = 0.0
            for a in range(2):
                before = current[a] if s == 0 else controls[c, s - 1, a]
                ratio = (controls[c, s, a] - before) / bound[s, a]
                square = ratio * ratio
                total = square if a == 0 else total + square
            out[c, s] = total
