"""Built-in constraints: ``collision`` (current positions), ``predicted_collision``
(predicted positions, time-aligned: the modified dynamic window of Hahn 2025, Eq. 5) and
``contingency`` (after one control period of a candidate, some contingency manoeuvre
must still keep the robot clear or bring it to rest before any contact)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import (
    Constraint,
    ConstraintResult,
    ManoeuvrePolicy,
    TickContext,
    branch_step,
    branched_controls,
    check_prediction_widening,
    hookimpl,
    judge,
)


def first_contact(
    nearest: NDArray[np.float64], distance: NDArray[np.float64], margin_m: float, context: TickContext
) -> ConstraintResult:
    """Reject candidates whose rollout comes within ``margin_m`` of an obstacle's surface.

    nearest: (K, H) least surface distance [m] over obstacles per rollout step.
    distance: (K, H, N) the surface distances it was taken from (read only for the
    rejected candidates, to name the obstacle).
    A candidate is admissible iff every step's distance exceeds ``margin_m`` (the paper:
    centre distance > r_robot + r_obs, i.e. margin 0). For a plugin that has the full
    array; the built-ins use :func:`first_contact_of_nearest`.
    """
    k, h = nearest.shape
    rows = np.argmin(distance, axis=2) if distance.shape[2] else np.zeros((k, h), dtype=np.int64)
    return first_contact_of_nearest(nearest, rows, margin_m, context)


def first_contact_of_nearest(
    nearest: NDArray[np.float64], rows: NDArray[np.int64], margin_m: float, context: TickContext
) -> ConstraintResult:
    """As :func:`first_contact`, from :meth:`TickContext.nearest_obstacle`'s (K, H) least
    distances [m] and (K, H) rows of the nearest obstacle."""
    k = nearest.shape[0]
    touching = nearest <= margin_m  # (K, H)
    admissible = ~touching.any(axis=1)
    first_step = np.argmax(touching, axis=1)  # (K,)
    time_s = np.where(admissible, np.nan, context.time_axis[first_step])
    obstacle_id = np.full(k, -1, dtype=np.int64)
    rejected = np.flatnonzero(~admissible)
    if rejected.size:
        obstacle_id[rejected] = context.obstacles.ids[rows[rejected, first_step[rejected]]]
    return ConstraintResult(admissible, time_s, obstacle_id)


def _check_margin(margin_m: float) -> None:
    if not (margin_m >= 0 and math.isfinite(margin_m)):
        raise ValueError(f"margin_m must be a finite number >= 0, found {margin_m!r}")


@dataclass(frozen=True)
class CollisionConstraint(Constraint):
    """Rejects rollouts that touch an obstacle at its *current* position (conventional DWA).

    A candidate is admissible iff every rollout step keeps more than ``margin_m`` between
    the robot's surface and every obstacle's (:func:`first_contact`).
    """

    name = "collision"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    rejection = "rollout touches obstacle {obstacle_id} (at its current position) by t+{time_s:.2f} s"
    margin_m: float = 0.0
    """[m] The extra clearance required beyond contact: a rollout step whose surface distance to an
    obstacle is at most this is rejected. 0 is the paper's test (centre distance > r_robot + r_obs); a
    finite number >= 0."""
    between_steps: bool = True
    """Whether to test the whole segment of each rollout step (its closest approach), so that a contact
    between two sampled poses is not missed (True), or only the sampled poses (False)."""

    def __post_init__(self) -> None:
        _check_margin(self.margin_m)

    def evaluate(self, context: TickContext) -> ConstraintResult:
        nearest, rows = context.nearest_obstacle("current", between_steps=self.between_steps, rows=True)
        return first_contact_of_nearest(nearest, rows, self.margin_m, context)


@dataclass(frozen=True)
class PredictedCollisionConstraint(Constraint):
    """Rejects rollouts that touch an obstacle's *predicted* position at the same instant
    (Hahn 2025, Eq. 5, evaluated at every rollout step).

    The surface distance of each rollout step to each predicted position, less how far the
    prediction may be off (``inflation_sigmas``, ``growth``:
    :meth:`TickContext.widen_prediction`), must exceed ``margin_m``.
    """

    name = "predicted_collision"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    rejection = "rollout touches the predicted position of obstacle {obstacle_id} by t+{time_s:.2f} s"
    margin_m: float = 0.0
    """[m] The extra clearance required beyond contact: a rollout step whose surface distance to an
    obstacle's predicted position is at most this is rejected. 0 is the paper's test (centre distance >
    r_robot + r_obs); a finite number >= 0."""
    between_steps: bool = True
    """Whether to test the closest approach during each rollout step, robot and obstacle both moving
    straight between consecutive instants (True), or only the sampled instants (False). It matters: at 1.5
    m/s against 1.05 m/s the two close 0.25 m per 0.1 s step, as much as the contact distance."""
    inflation_sigmas: float = 0.0
    """Grow each obstacle's radius by this many standard deviations of its predicted position
    (``TickContext.predicted_sigma``: the covariance's worst direction, at the step's end instant). 0
    takes the prediction as certain; it has no effect with a predictor that gives no covariance (all but
    ``kalman`` and ``kalman_batched``). A finite number >= 0."""
    growth: float = 0.0
    """Grow each obstacle's radius with look-ahead time t by this fraction of its predicted speed,
    ``min(growth * speed * t, growth_max_m)`` [m] (:meth:`TickContext.look_ahead_margin`): a prediction
    1.5 s ahead of a walker at 1 m/s is further off than one 0.1 s ahead. An obstacle that turns by phi at
    once is 2 speed t sin(phi / 2) from its linear prediction, so 1 covers turns up to 60 degrees and 2
    any turn. 0 grows nothing; a finite number >= 0."""
    growth_max_m: float = 1.0
    """[m] The most that ``growth`` adds to an obstacle's radius; a finite number >= 0."""

    def __post_init__(self) -> None:
        _check_margin(self.margin_m)
        check_prediction_widening(self.inflation_sigmas, self.growth, self.growth_max_m)

    def evaluate(self, context: TickContext) -> ConstraintResult:
        nearest, rows = context.nearest_obstacle(
            "predicted",
            between_steps=self.between_steps,
            inflation_sigmas=self.inflation_sigmas,
            growth=self.growth,
            growth_max_m=self.growth_max_m,
            rows=True,
        )
        return first_contact_of_nearest(nearest, rows, self.margin_m, context)


@dataclass(frozen=True)
class ContingencyConstraint(ManoeuvrePolicy, Constraint):
    """Admits a candidate only if, after executing it for one control period, at least one
    contingency manoeuvre (:mod:`navkit.plugin.contingency`: brake, brake then turn, accelerate
    away, hard turn then go, or carry on) still keeps the robot safe: it never comes within
    ``margin_m`` of where an obstacle can possibly be before the robot is at rest. So it
    either keeps clear over the whole horizon, or brings the robot to rest first, and a
    contact, if one follows, finds the robot at rest (passive safety, Bouraine et al. 2012).

    Where an obstacle can possibly be, and the rest of the policy (the fields, shared with
    the ``manoeuvre`` fallback): :class:`navkit.plugin.contingency.ManoeuvrePolicy`. With
    ``stand_in_reach = False``, coming to rest inside a guarded reachable disc is no way out:
    a robot at rest where an obstacle can arrive cannot get out of its way.

    So an admitted candidate never commits the robot to a state from which every way out
    meets an obstacle. Manoeuvres are judged against moving obstacles only: static
    geometry is the ``static_collision`` constraint's. Vectorised over candidates x steps
    x obstacles, one manoeuvre of the library at a time (a handful), each judged only for
    the candidates that the ones before it failed. A rejected candidate's violation time
    is that of its best manoeuvre: the latest instant at which its test fails.
    """

    name = "contingency"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    rejection = "after one period every contingency manoeuvre meets obstacle {obstacle_id} by t+{time_s:.2f} s"

    def evaluate(self, context: TickContext) -> ConstraintResult:
        k, h = context.candidates.shape[0], context.time_axis.shape[0]
        admissible = np.ones(k, dtype=bool)
        time_s = np.full(k, np.nan)
        obstacle_id = np.full(k, -1, dtype=np.int64)
        if not len(context.obstacles):
            return ConstraintResult(admissible, time_s, obstacle_id)
        sets = self.obstacle_sets(context)
        branch = branch_step(context.time_axis, context.control_period_s)
        pending = np.arange(k)  # the candidates no manoeuvre has passed yet
        latest = np.full(k, -1, dtype=np.intp)  # their best manoeuvre's failing step so far
        latest_row = np.full(k, -1, dtype=np.intp)
        for name in self.manoeuvres:  # the library, one manoeuvre at a time, for the candidates still pending
            if not pending.size:
                break
            controls = branched_controls(
                context.controls[pending], context.time_axis, branch, (name,), context.limits, self.turn_s
            )
            outcome = judge(sets, context.state, controls[:, 0], context.time_axis, self.margin_m)
            safe, fails_at, row = self.verdict(outcome)
            later = fails_at > latest[pending]
            latest[pending[later]] = fails_at[later]
            latest_row[pending[later]] = row[later]
            pending = pending[~safe]
        admissible[pending] = False
        step = np.minimum(latest[pending], h - 1)
        time_s[pending] = context.time_axis[step]
        obstacle_id[pending] = np.where(
            latest_row[pending] >= 0, context.obstacles.ids[np.maximum(latest_row[pending], 0)], -1
        )
        return ConstraintResult(admissible, time_s, obstacle_id)


@hookimpl
def register_constraints() -> list[type[Constraint]]:
    return [CollisionConstraint, PredictedCollisionConstraint, ContingencyConstraint]
