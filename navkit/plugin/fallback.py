"""What a selector does when no candidate is admissible.

Braking in place is safe among static surroundings and unsafe among moving obstacles: a
robot that stops in front of a walker that does not yield is run over. So navkit's
default fallback escapes: it drives the least-bad candidate. Any selector can call
:func:`fallback_selection`; the ``dwa`` and ``mppi`` selectors take the mode as their
``fallback`` parameter.

The ``escape`` rule, first criterion first:

1. Never a candidate that a constraint about static geometry rejects (``Constraint.static``):
   a wall does not get out of the way. If every candidate is so rejected, brake.
2. The latest first contact with the obstacles' predicted positions as predicted, without
   any widening or margin (``TickContext.nearest_obstacle("predicted", between_steps=True)``
   at or below 0 m): what the prediction itself expects, before what a widened one fears.
3. Among those equally late, the latest first violation of a constraint about obstacles
   (``violation_time_s``): the candidate that stays clear of every (predicted, widened)
   obstacle longest, so the next ticks have the most time to find an admissible one.
4. Then the largest least surface distance [m] to the obstacles' predicted positions over
   the rollout, between samples included (``TickContext.sweep_distance_to_predicted``):
   the shallowest intrusion.
5. Then the faster candidate, the one turning least, the first in candidate order.

The ``manoeuvre`` rule searches beyond constant arcs: the manoeuvres of
:data:`navkit.plugin.contingency.MANOEUVRES` begun now (brake, brake then turn, accelerate away,
hard turn then go, hold), and every candidate for one control period followed by each of
them. Each sequence is judged by the selector's :class:`~navkit.plugin.contingency.ManoeuvrePolicy`
(the same one a ``contingency`` constraint applies) against the obstacles' predicted
positions and, where the predictor knows a speed bound, their reachable sets; first
criterion first:

1. Never a sequence that meets static geometry; if every one does, brake.
2. Safe under the policy first (:meth:`~navkit.plugin.contingency.ManoeuvrePolicy.verdict`: clear
   of every guarded obstacle over the horizon, or at rest before it can arrive).
3. The fewest expected contacts (:func:`navkit.plugin.contingency.contact_risk`): the share of
   :data:`MANOEUVRE_HEADINGS` headings on the edge of each guarded obstacle's reachable
   disc that meet the sequence, summed over obstacles. Only guarded obstacles count (those
   with a known speed bound, :attr:`~navkit.plugin.contingency.ObstacleSets.guarded`); without
   any, every sequence expects none and the next criteria decide.
4. The fewest of those while the robot moves: a contact, if one follows, should find the
   robot at rest.
5. The shallowest intrusion into the widest set an obstacle can reach
   (``ManoeuvreOutcomes.possible_room``, [m]), then the most room [m] to the prediction
   over the horizon.
6. The first in order: the manoeuvres begun now in library order, then the candidates'.

The explanation names the manoeuvre, the candidate it follows (if any) and why.
``brake`` slows towards standstill and stops turning at the acceleration limits
(:meth:`navkit.plugin.window.DynamicWindow.brake`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.plugin.context import TickContext
from navkit.plugin.contingency import (
    MANOEUVRES,
    ManoeuvrePolicy,
    branch_step,
    branched_controls,
    contact_risk,
    judge,
    manoeuvres_from,
)
from navkit.plugin.explanation import CandidateEvaluation, Selection
from navkit.plugin.rollout import rollout_controls

FALLBACKS = ("escape", "brake", "manoeuvre")
Fallback = Literal["escape", "brake", "manoeuvre"]

#: [s] The turn phase of the ``manoeuvre`` fallback's ``turn_..._then_go`` sequences.
MANOEUVRE_TURN_S = 0.5
#: [m] The ``manoeuvre`` fallback measures room to the obstacles within this distance.
MANOEUVRE_ROOM_WITHIN_M = 5.0
#: Headings of each guarded obstacle the ``manoeuvre`` fallback counts contacts over
#: (:func:`navkit.plugin.contingency.contact_risk`).
MANOEUVRE_HEADINGS = 16


def choose(rows: np.ndarray, candidates: np.ndarray, *keys: np.ndarray) -> int:
    """The row of ``rows`` (indices into ``candidates`` (K, 2)) that sorts first by ``keys``
    (each over ``rows``, most significant first, lower first), ties going to the faster
    candidate, then the one turning least, then the first row: the ``dwa`` selector's
    choice and the escape's."""
    v, omega = candidates[rows, 0], candidates[rows, 1]
    return int(rows[np.lexsort((rows, np.abs(omega), -v, *reversed(keys)))[0]])


def fallback_selection(
    mode: Fallback,
    context: TickContext,
    evaluation: CandidateEvaluation,
    normalised: np.ndarray,
    total: np.ndarray,
    policy: ManoeuvrePolicy | None = None,
) -> Selection:
    """The selection when nothing in ``evaluation`` is admissible.

    mode: ``"escape"``, ``"brake"`` or ``"manoeuvre"`` (see the module's rules); policy: the
    ``manoeuvre`` rule's :class:`~navkit.plugin.contingency.ManoeuvrePolicy` (default: its defaults).
    normalised (T, K) and total (K,) are passed through into the selection (NaN: nothing
    was scored).
    """
    if mode == "brake":
        return _brake(context, normalised, total, "no admissible candidate: braking")
    if mode == "manoeuvre":
        return _manoeuvre(context, normalised, total, policy or ManoeuvrePolicy())
    if mode != "escape":
        raise ValueError(f"unknown fallback {mode!r}; valid fallbacks: {', '.join(FALLBACKS)}")
    k = context.candidates.shape[0]
    static = evaluation.static_violation if evaluation.static_violation is not None else np.zeros(k, dtype=bool)
    if static.all():
        return _brake(
            context, normalised, total, "no admissible candidate and every one meets static geometry: braking"
        )
    time = evaluation.violation_time_s if evaluation.violation_time_s is not None else np.full(k, np.nan)
    # NaN: no time known (an evaluation built without violation times) ranks as never in contact.
    latest = np.where(np.isnan(time), np.inf, time)
    swept = context.nearest_obstacle("predicted", between_steps=True)[0]  # (K, H) [m], unwidened
    touching = swept <= 0.0
    contact = np.where(touching.any(axis=1), context.time_axis[np.argmax(touching, axis=1)], np.inf)  # (K,) [s]
    room = swept.min(axis=1)  # (K,) shallowest intrusion [m]
    rows = np.flatnonzero(~static)
    best = choose(rows, context.candidates, -contact[rows], -latest[rows], -room[rows])
    command = (float(context.candidates[best, 0]), float(context.candidates[best, 1]))
    obstacle = -1 if evaluation.obstacle_id is None else int(evaluation.obstacle_id[best])
    when = "no contact with an obstacle" if np.isinf(latest[best]) else f"first violation at t+{latest[best]:.2f} s"
    of = f" (obstacle {obstacle})" if obstacle >= 0 else ""
    touch = "no predicted contact" if np.isinf(contact[best]) else f"predicted contact at t+{contact[best]:.2f} s"
    reason = (
        f"no admissible candidate: escaping on ({command[0]:.3f} m/s, {command[1]:.3f} rad/s), {touch}, {when}{of}: "
        f"the latest predicted contact, then the latest violation, then the most room, of {rows.size} candidates "
        "clear of static geometry"
    )
    return Selection(best, command, False, normalised, total, fallback="escape", fallback_reason=reason)


def _manoeuvre(context: TickContext, normalised: np.ndarray, total: np.ndarray, policy: ManoeuvrePolicy) -> Selection:
    """The ``manoeuvre`` rule of the module's docstring."""
    time_axis, limits = context.time_axis, context.limits
    k, h = context.candidates.shape[0], time_axis.shape[0]
    now = manoeuvres_from(
        context.state, MANOEUVRES, time_axis, context.control_period_s, limits, policy.turn_s, context.window
    )  # (C, H, 2)
    branch = branch_step(time_axis, context.control_period_s)
    after = branched_controls(context.controls, time_axis, branch, MANOEUVRES, limits, policy.turn_s)  # (K, C, H, 2)
    sequences = np.concatenate([now, after.reshape(-1, h, 2)])  # (C + K C, H, 2)
    c = len(MANOEUVRES)
    candidate = np.concatenate([np.full(c, -1), np.repeat(np.arange(k), c)])  # the candidate each follows, -1: none
    manoeuvre = np.tile(np.arange(c), k + 1)
    usable = np.ones(sequences.shape[0], dtype=bool)
    if context.static_geometry is not None:
        usable = _clear_of_static(context, sequences)
        if not usable.any():
            return _brake(
                context, normalised, total, "no admissible candidate and every manoeuvre meets static geometry: braking"
            )
    sets = policy.obstacle_sets(context)
    outcome = judge(sets, context.state, sequences, time_axis, policy.margin_m, room_within_m=MANOEUVRE_ROOM_WITHIN_M)
    safe = policy.verdict(outcome)[0]
    risk, moving = contact_risk(sets, context.state, sequences, time_axis, policy.margin_m, MANOEUVRE_HEADINGS)
    rows = np.flatnonzero(usable)
    order = np.lexsort((rows, -outcome.room[rows], -outcome.possible_room[rows], moving[rows], risk[rows], ~safe[rows]))
    best = int(rows[order[0]])
    sequence = sequences[best]
    command = (float(sequence[0, 0]), float(sequence[0, 1]))
    name = MANOEUVRES[manoeuvre[best]]
    follows = int(candidate[best])
    what = (
        f"'{name}' now"
        if follows < 0
        else f"candidate {follows} ({command[0]:.3f} m/s, {command[1]:.3f} rad/s), then '{name}'"
    )
    how = (
        "safe under its policy"
        if safe[best]
        else f"{risk[best]:.3g} expected contacts ({moving[best]:.3g} while moving)"
    )
    if outcome.first_possible[best] < h:
        worst = (
            f"first possible contact at t+{time_axis[outcome.first_possible[best]]:.2f} s "
            f"(obstacle {int(context.obstacles.ids[outcome.possible_row[best]])})"
        )
    else:
        worst = "no possible contact over the horizon"
    reason = (
        f"no admissible candidate: manoeuvre {what}: {how}, {worst}; the best of {rows.size} sequences: safe first, "
        "then the fewest expected contacts, the fewest while moving, the shallowest intrusion, the most room"
    )
    return Selection(
        follows,
        command,
        False,
        normalised,
        total,
        fallback="manoeuvre",
        fallback_reason=reason,
        control_sequence=sequence,
    )


def _clear_of_static(context: TickContext, sequences: np.ndarray) -> np.ndarray:
    """(M,) whether each control sequence (M, H, 2), rolled out from now, keeps the robot's
    surface off the static geometry at every step (shapely's distance of each step's segment)."""
    m, h = sequences.shape[:2]
    ends = rollout_controls(context.state, sequences, context.time_axis)[..., :2]
    starts = np.concatenate([np.broadcast_to(context.state.position, (m, 1, 2)), ends[:, :-1]], axis=1)
    segments = shapely.linestrings(np.stack([starts, ends], axis=2).reshape(m * h, 2, 2))
    distance = shapely.distance(segments, context.static_geometry).reshape(m, h)
    clear: NDArray[np.bool_] = (distance > context.limits.radius_m).all(axis=1)
    return clear


def _brake(context: TickContext, normalised: np.ndarray, total: np.ndarray, reason: str) -> Selection:
    return Selection(-1, context.window.brake(), True, normalised, total, fallback="brake", fallback_reason=reason)
