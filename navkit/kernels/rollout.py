"""The compiled rollout of held commands (``navkit[fast]``, numba): what
:func:`navkit.plugin.rollout.rollout` computes with numpy, in one pass without temporaries.
Used by that function when :func:`navkit.kernels.selected_kernel` is ``"numba"``.

Every value is the same float64 operations in the same order as the numpy code: the
heading after each step omega t + theta0, the heading a step moves along theta0 +
omega t_before (``"move_then_turn"``) or the heading after it, the step (cos or sin of
it) x v x dt, the steps summed in step order as ``np.cumsum`` does, then the start
added; ``cos`` and ``sin`` from the C library, as numpy's are (checked in
``tests/test_rollout.py``, bit for bit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False, nogil=True)
def held_rollout(x0, y0, theta0, candidates, time_axis, dt, elapsed_before, move_then_turn):  # pragma: no cover
    """(K, H, 3) poses x [m], y [m], theta [rad] of holding each candidate's (v [m/s],
    omega [rad/s]) of ``candidates`` (K, 2) from (x0, y0, theta0) at ``time_axis`` (H,) [s];
    dt (H,) each step's duration, elapsed_before (H,) the time [s] at each step's start."""
    k = candidates.shape[0]
    h = time_axis.shape[0]
    poses = np.empty((k, h, 3))
    for c in range(k):
        v = candidates[c, 0]
        omega = candidates[c, 1]
        x = 0.0
        y = 0.0
        for s in range(h):
            theta_end = omega * time_axis[s] + theta0
            theta_move = theta0 + omega * elapsed_before[s] if move_then_turn else theta_end
            step_x = math.cos(theta_move) * v * dt[s]
            step_y = math.sin(theta_move) * v * dt[s]
            x = step_x if s == 0 else x + step_x
            y = step_y if s == 0 else y + step_y
            poses[c, s, 0] = x + x0
            poses[c, s, 1] = y + y0
            poses[c, s, 2] = theta_end
    return poses
