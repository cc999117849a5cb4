"""What a planner does when no candidate is admissible.

Braking in place is safe among static surroundings and unsafe among moving obstacles: a
robot that stops in front of a walker that does not yield is run over. So navkit's
default fallback escapes: it drives the least-bad candidate. Any planner can call
:func:`fallback_selection`; the ``dwa`` planner takes the mode as its ``fallback``
parameter.

The ``escape`` rule, first criterion first:

1. Never a candidate that a constraint about static geometry rejects (``Constraint.static``):
   a wall does not get out of the way. If every candidate is so rejected, brake.
2. The latest first violation of a constraint about obstacles (``violation_time_s``):
   the candidate that stays clear of every (predicted) obstacle longest, so the next ticks
   have the most time to find an admissible one.
3. Among those equally late, the largest least surface distance [m] to the obstacles'
   predicted positions over the rollout, between samples included
   (``TickContext.sweep_distance_to_predicted``): the shallowest intrusion.
4. Then the faster candidate, the one turning least, the first in candidate order.

``brake`` slows towards standstill and stops turning at the acceleration limits
(:meth:`navkit.window.DynamicWindow.brake`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from navkit.context import TickContext
from navkit.explanation import CandidateEvaluation, Selection

FALLBACKS = ("escape", "brake")
Fallback = Literal["escape", "brake"]


def choose(rows: np.ndarray, candidates: np.ndarray, *keys: np.ndarray) -> int:
    """The row of ``rows`` (indices into ``candidates`` (K, 2)) that sorts first by ``keys``
    (each over ``rows``, most significant first, lower first), ties going to the faster
    candidate, then the one turning least, then the first row: the ``dwa`` planner's
    choice and the escape's."""
    v, omega = candidates[rows, 0], candidates[rows, 1]
    return int(rows[np.lexsort((rows, np.abs(omega), -v, *reversed(keys)))[0]])


def fallback_selection(
    mode: Fallback, context: TickContext, evaluation: CandidateEvaluation, normalised: np.ndarray, total: np.ndarray
) -> Selection:
    """The selection when nothing in ``evaluation`` is admissible.

    mode: ``"escape"`` or ``"brake"`` (see the module's rules). normalised (T, K) and
    total (K,) are passed through into the selection (NaN: nothing was scored).
    """
    if mode == "brake":
        return _brake(context, normalised, total, "no admissible candidate: braking")
    if mode != "escape":
        raise ValueError(f"unknown fallback {mode!r}; valid fallbacks: {', '.join(FALLBACKS)}")
    k = context.candidates.shape[0]
    static = evaluation.static_violation if evaluation.static_violation is not None else np.zeros(k, dtype=bool)
    if static.all():
        return _brake(context, normalised, total, "no admissible candidate and every one meets static geometry: braking")
    time = evaluation.violation_time_s if evaluation.violation_time_s is not None else np.full(k, np.nan)
    # NaN: no time known (an evaluation built without violation times) ranks as never in contact.
    latest = np.where(np.isnan(time), np.inf, time)
    room = context.nearest_obstacle("predicted", between_steps=True)[0].min(axis=1)  # (K,) shallowest intrusion [m]
    rows = np.flatnonzero(~static)
    best = choose(rows, context.candidates, -latest[rows], -room[rows])
    command = (float(context.candidates[best, 0]), float(context.candidates[best, 1]))
    obstacle = -1 if evaluation.obstacle_id is None else int(evaluation.obstacle_id[best])
    when = "no contact with an obstacle" if np.isinf(latest[best]) else f"first contact at t+{latest[best]:.2f} s"
    of = f" (obstacle {obstacle})" if obstacle >= 0 else ""
    reason = (
        f"no admissible candidate: escaping on ({command[0]:.3f} m/s, {command[1]:.3f} rad/s), {when}{of}: "
        f"the latest first contact, then the most room, of {rows.size} candidates clear of static geometry"
    )
    return Selection(best, command, False, normalised, total, fallback="escape", fallback_reason=reason)


def _brake(context: TickContext, normalised: np.ndarray, total: np.ndarray, reason: str) -> Selection:
    return Selection(-1, context.window.brake(), True, normalised, total, fallback="brake", fallback_reason=reason)
