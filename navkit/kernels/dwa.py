"""The fused evaluation of the built-in DWA constraints and cost terms (``navkit[fast]``,
numba): one compiled call per tick for what the per-component path computes in some forty
numpy calls on small arrays. Imported only by :mod:`navkit.plugin.fused`, which documents
what it computes and when it is used; every value below is computed by the same float64
operations in the same order as the built-in components' numpy code, so the two give the
same bits (``tests/test_fused.py`` checks them against each other on every preset it can
fuse, and ``tests/test_checks.py`` on whole ticks).

What stays with numpy, called by :mod:`navkit.plugin.fused` around this pass: ``arctan2``
and ``exp`` (numpy's SIMD versions differ from the C library's in the last bit on some
CPUs) and the risk term's sum over obstacles (numpy's pairwise summation).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from navkit.kernels.compiled import closest_approach_compiled, nearest_pass_compiled

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _wrap(a):  # pragma: no cover - compiled
    """``navkit.plugin.wrap_angle``'s value, (a + pi) % (2 pi) - pi with numpy's remainder:
    C's fmod, then 2 pi added to a result of the other sign than 2 pi, and a zero made +0.
    Where x = a + pi lies within 4 pi of 0, fmod is x, or x less or plus 2 pi once, exactly
    (Sterbenz), so no division is needed; elsewhere numba's float remainder, which is
    Python's and numpy's."""
    x = a + math.pi
    if -_FOUR_PI < x < _FOUR_PI:
        f = x - _TWO_PI if x >= _TWO_PI else (x + _TWO_PI if x <= -_TWO_PI else x)
        m = f + _TWO_PI if f < 0.0 else f + 0.0  # + 0.0 makes a zero +0
        return m - math.pi
    return x % _TWO_PI - math.pi


@njit(cache=True, fastmath=False, nogil=True)
def dwa_pass(
    trajectories,
    controls,
    here,
    obstacle_now,
    paths,
    contact,
    request_path,
    request_surface,
    request_sweep,
    request_widen,
    request_widen_count,
    request_rows,
    request_from,
    exact_below,
    slack,
    constraint_request,
    constraint_margin,
    time_axis,
    ids,
    admissible,
    violation_time,
    obstacle_id,
    goal,
    closest_goal,
    proximity_request,
    proximity_steps,
    proximity_final,
    proximity_least,
    absolute_bearing,
    risk_rules,
    risk_rule_count,
    d_safe,
    risk_penalty,
    count_cone,
    count_max_m,
    count_imbalance,
):  # pragma: no cover - compiled
    """Fill the output arrays for one tick of K candidates, H steps, N >= 1 obstacles.

    Inputs: trajectories (K, H, 3); controls (K, H, 2); here (2,); obstacle_now (N, 2);
    paths (P, H, N, 2), each obstacle path step-major (P: current, predicted); contact (N,).
    Requests (R of them, as ``TickContext.nearest_obstacle``): request_path (R,) index
    into paths, request_surface, request_sweep, request_rows (R,) bool, request_widen
    (R, W, H, N) the widening terms, the first request_widen_count (R,) of them used;
    request_from (R,): the sweep request whose pass also gives this sampled surface
    minimum (as ``nearest_pass``'s ``sampled``), or -1.
    Constraints (C): constraint_request (C,) their request, constraint_margin (C,) [m];
    time_axis (H,) [s]; ids (N,) the obstacles' ids. Proximity terms (Q): their request
    (Q,), proximity_steps (Q,) how many steps they read (the first ones), proximity_final
    (Q,) whether only the last of those counts.
    absolute_bearing (K, N) numpy's arctan2 of each obstacle's final offset. Risk terms
    (S): risk_rules (S, M, 4) rows of max bearing, min and max distance [d_safe], beta,
    the first risk_rule_count (S,) used; d_safe [m]. Count terms (U): count_cone (U,)
    [rad], count_max_m (U,) [m].

    Outputs: admissible, violation_time, obstacle_id (C, K) as ``first_contact_of_nearest``;
    closest_goal (K,) [m] (empty: not needed); proximity_least (Q, K) [m]; risk_penalty
    (S, K, N); count_imbalance (U, K) as floats."""
    k, h = trajectories.shape[0], trajectories.shape[1]
    n = obstacle_now.shape[0]
    r_count = request_path.shape[0]
    # TickContext._half_step of each path: half of (the fastest commanded speed x the
    # longest step + the longest obstacle step), as its numpy code computes it.
    longest_dt = 0.0
    for s in range(h):
        dt = time_axis[s] - (time_axis[s - 1] if s > 0 else 0.0)
        longest_dt = dt if dt > longest_dt else longest_dt
    fastest = 0.0
    for i in range(k):
        for s in range(h):
            v = abs(controls[i, s, 0])
            fastest = v if v > fastest else fastest
    robot_step = fastest * longest_dt
    half_steps = np.empty(paths.shape[0])
    for p in range(paths.shape[0]):
        longest = 0.0
        for s in range(h):
            for j in range(n):
                if s == 0:
                    step = math.hypot(paths[p, 0, j, 0] - obstacle_now[j, 0], paths[p, 0, j, 1] - obstacle_now[j, 1])
                else:
                    step = math.hypot(
                        paths[p, s, j, 0] - paths[p, s - 1, j, 0], paths[p, s, j, 1] - paths[p, s - 1, j, 1]
                    )
                longest = step if step > longest else longest
        half_steps[p] = 0.5 * (robot_step + longest)
    nearest = np.empty((r_count, k, h))
    rows = np.zeros((r_count, k, h), dtype=np.int64)
    for r in range(r_count):
        if request_from[r] >= 0:
            continue  # filled by its sweep's pass below
        # Each request exactly as nearest_pass computes it (the same compiled loop).
        fills = -1
        for other in range(r_count):
            if request_from[other] == r:
                fills = other
        distance, row, least_sampled = nearest_pass_compiled(
            trajectories,
            here,
            obstacle_now,
            paths[request_path[r]],
            contact,
            request_widen[r, : request_widen_count[r]],
            request_surface[r],
            request_sweep[r],
            half_steps[request_path[r]],
            request_rows[r],
            fills >= 0,
            exact_below,
        )
        nearest[r] = distance
        rows[r] = row
        if fills >= 0:
            nearest[fills] = least_sampled
    # Constraints: first_contact_of_nearest.
    for c in range(constraint_request.shape[0]):
        r = constraint_request[c]
        margin = constraint_margin[c]
        for i in range(k):
            first = -1
            for s in range(h):
                if nearest[r, i, s] <= margin:
                    first = s
                    break
            if first < 0:
                admissible[c, i] = True
                violation_time[c, i] = np.nan
                obstacle_id[c, i] = -1
            else:
                admissible[c, i] = False
                violation_time[c, i] = time_axis[first]
                obstacle_id[c, i] = ids[rows[r, i, first]]
    # The rollouts' closest approach to the goal, as TickContext.closest_goal_distance.
    if closest_goal.shape[0]:
        closest_approach_compiled(trajectories, goal, slack, closest_goal)
    # Proximity terms: the least over the steps read (numpy's min: NaN-free here).
    for q in range(proximity_request.shape[0]):
        r = proximity_request[q]
        steps = proximity_steps[q]
        for i in range(k):
            if proximity_final[q]:
                proximity_least[q, i] = nearest[r, i, steps - 1]
            else:
                best = np.inf
                for s in range(steps):
                    if nearest[r, i, s] < best:
                        best = nearest[r, i, s]
                proximity_least[q, i] = best
    # Final pairs: wrapped bearing and centre distance of every (candidate, obstacle) pair.
    if risk_rules.shape[0] or count_cone.shape[0]:
        # A pair's centre distance (a hypot, the slow part) is measured only where a rule
        # can match it: within some risk rule's bearing, or a count cone with a distance.
        widest = -1.0
        for t in range(risk_rules.shape[0]):
            for m in range(risk_rule_count[t]):
                widest = max(widest, risk_rules[t, m, 0])
        h_last = h - 1
        for i in range(k):
            x = trajectories[i, h_last, 0]
            y = trajectories[i, h_last, 1]
            heading = trajectories[i, h_last, 2]
            for j in range(n):
                dx = paths[1, h_last, j, 0] - x
                dy = paths[1, h_last, j, 1] - y
                bearing = _wrap(absolute_bearing[i, j] - heading)
                size = abs(bearing)
                measured = size <= widest
                for u in range(count_cone.shape[0]):
                    measured |= count_max_m[u] < np.inf and 0.0 < size < count_cone[u]
                centre = math.hypot(dx, dy) if measured else np.inf
                for t in range(risk_rules.shape[0]):
                    distance = centre / d_safe  # inf where not measured: no rule within its bearing reads it
                    penalty = 0.0
                    for m in range(risk_rule_count[t]):  # the first match wins
                        if (
                            size <= risk_rules[t, m, 0]
                            and distance > risk_rules[t, m, 1]
                            and distance <= risk_rules[t, m, 2]
                        ):
                            penalty = risk_rules[t, m, 3]
                            break
                    risk_penalty[t, i, j] = penalty
                for u in range(count_cone.shape[0]):
                    if count_max_m[u] == np.inf or centre <= count_max_m[u]:
                        if bearing > 0 and bearing < count_cone[u]:
                            count_imbalance[u, i] += 1.0
                        elif bearing < 0 and bearing > -count_cone[u]:
                            count_imbalance[u, i] -= 1.0
        for u in range(count_cone.shape[0]):
            for i in range(k):
                count_imbalance[u, i] = abs(count_imbalance[u, i])
