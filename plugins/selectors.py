"""Built-in selectors, the selection stage of a local planner. ``dwa``: normalise each
term over the admissible candidates, weight, sum, and take the least. ``mppi``: weight
every sampled control sequence by exp(-cost / temperature) and command the weighted
average. When nothing is admissible
both escape (the least-bad candidate), brake, or search the contingency manoeuvres, as
their ``fallback`` says (:mod:`navkit.plugin.fallback`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from navkit.plugin import (
    CandidateEvaluation,
    Constraint,
    CostTerm,
    Fallback,
    FusedEvaluation,
    ManoeuvrePolicy,
    Selection,
    Selector,
    TickContext,
    acceleration_bounds,
    choose,
    compiled_mppi,
    fallback_selection,
    hookimpl,
)

from .fused_dwa import fused_dwa


@dataclass(frozen=True)
class DWASelector(Selector):
    """Weighted-sum selection of the Dynamic Window Approach (Fox et al. 1997; Hahn 2025).

    The admissible candidate of least total cost is commanded. Ties on the total cost go
    to the faster candidate, then the one turning least, then the first in candidate order.
    """

    name = "dwa"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    normalisation: Literal["minmax", "none"] = "minmax"
    """How each cost term is scaled before the weighted sum: ``"minmax"`` rescales it over the admissible
    candidates as (c - min) / max(max - min, span_floor), so that weights compare terms of different units
    (a term equal on all of them becomes 0; a spread below the term's span floor is not stretched to the
    full [0, 1]); ``"none"`` sums the raw costs, the paper's literal Eq. 6."""
    fallback: Fallback = "escape"
    """What to do when no candidate is admissible: ``"escape"`` drives the least-bad candidate (never into
    static geometry, then the latest first predicted contact, then the most room; the rules are in
    :mod:`navkit.plugin.fallback`); ``"brake"`` slows at the deceleration limit, which suits static surroundings
    but lets a moving obstacle run the robot over; ``"manoeuvre"`` searches the manoeuvres of
    :data:`navkit.plugin.contingency.MANOEUVRES`, begun now or after one period of a candidate, for the one
    that meets the obstacles least badly under ``manoeuvre``'s policy (:mod:`navkit.plugin.fallback`)."""
    manoeuvre: ManoeuvrePolicy = ManoeuvrePolicy()
    """The ``"manoeuvre"`` fallback's policy: what counts as a safe way out and where obstacles may be
    (``navkit.plugin.contingency.ManoeuvrePolicy``: the parameters of the ``contingency`` constraint, as a table
    ``{reachable_for_s = 1.0, ...}``); read only with ``fallback = "manoeuvre"``."""

    def fuse(self, constraints: Sequence[Constraint], cost_terms: Sequence[CostTerm]) -> FusedEvaluation | None:
        """The fused evaluation of a composition of built-in constraints and cost terms
        (:mod:`navkit_builtins.fused_dwa`), or None: for another component, or a subclass
        of this selector (which may read the costs differently)."""
        if type(self) is not DWASelector:
            return None
        return fused_dwa(constraints, cost_terms)

    def select(self, context: TickContext, evaluation: CandidateEvaluation) -> Selection:
        admissible = evaluation.admissible
        if not admissible.any():
            return nothing_admissible(self.fallback, self.manoeuvre, context, evaluation)
        normalised, total = weighted_total(evaluation, self.normalisation)
        rows = np.flatnonzero(admissible)
        best = choose(rows, context.candidates, total[rows])
        command = (float(context.candidates[best, 0]), float(context.candidates[best, 1]))
        return Selection(int(best), command, False, normalised, total)


def nothing_admissible(
    fallback: Fallback, manoeuvre: ManoeuvrePolicy, context: TickContext, evaluation: CandidateEvaluation
) -> Selection:
    """The selection of a tick with no admissible candidate: ``fallback`` (with
    ``manoeuvre``'s policy) applied, every normalised and total cost NaN."""
    nothing = np.full(evaluation.admissible.shape, np.nan)
    return fallback_selection(
        fallback, context, evaluation, np.full(evaluation.raw_costs.shape, np.nan), nothing, manoeuvre
    )


def weighted_total(evaluation: CandidateEvaluation, normalisation: str) -> tuple[np.ndarray, np.ndarray]:
    """(T, K) the terms normalised on the admissible candidates (:func:`normalised_costs`)
    and (K,) their weighted sum, NaN where a candidate is inadmissible."""
    normalised = normalised_costs(evaluation, normalisation)
    total = np.full(evaluation.admissible.shape[0], np.nan)
    total[evaluation.admissible] = evaluation.weights @ normalised[:, evaluation.admissible]
    return normalised, total


def normalised_costs(evaluation: CandidateEvaluation, normalisation: str, everywhere: bool = False) -> np.ndarray:
    """(T, K) each term's raw costs normalised on the admissible candidates' scale:
    ``"minmax"`` (c - min) / max(max - min, span_floor), min and max over the admissible
    candidates (0 for a term equal on all of them); ``"none"`` the raw costs.

    everywhere: False gives NaN for inadmissible candidates (``dwa``); True scores them
    too, clipped to [0, 1] (a non-finite cost counts as 1; with ``"none"`` raw, a
    non-finite cost counting as the worst admissible one), for a selector that penalises
    rather than drops them (``mppi``).

    A term whose admissible costs lie more than the largest float apart (1e308 and -1e308:
    max - min overflows to inf) is normalised with every operand halved, the same ratio
    without overflow, so that no admissible candidate gets a NaN; every other term is
    computed as before, to the bit.
    """
    raw, admissible = evaluation.raw_costs, evaluation.admissible
    columns = slice(None) if everywhere else admissible
    costs = raw[:, columns]
    if normalisation == "minmax":
        low = raw[:, admissible].min(axis=1, keepdims=True)
        high = raw[:, admissible].max(axis=1, keepdims=True)
        with np.errstate(over="ignore"):
            span = high - low  # inf for finite costs more than the largest float apart (handled below)
        floors = None if evaluation.span_floors is None else np.asarray(evaluation.span_floors, dtype=float)[:, None]
        if floors is not None:
            span = np.maximum(span, floors)
        wide = ~np.isfinite(span[:, 0])
        with np.errstate(invalid="ignore", over="ignore"):
            costs = np.divide(costs - low, span, out=np.zeros_like(costs), where=span > 0)
            if wide.any():
                # The same ratio with every operand halved (exactly), which cannot overflow; other terms
                # keep their bits.
                half_low = low[wide] / 2
                half_span = high[wide] / 2 - half_low
                if floors is not None:
                    half_span = np.maximum(half_span, floors[wide] / 2)
                costs[wide] = (raw[wide][:, columns] / 2 - half_low) / half_span
        if everywhere:
            costs = np.where(np.isfinite(costs), np.clip(costs, 0.0, 1.0), 1.0)
    elif everywhere:
        worst = raw[:, admissible].max(axis=1, keepdims=True)  # a non-finite cost counts as the worst admissible one
        costs = np.where(np.isfinite(costs), costs, worst)
    if everywhere:
        return costs
    normalised = np.full(raw.shape, np.nan)
    normalised[:, admissible] = costs
    return normalised


def control_effort(context: TickContext) -> np.ndarray:
    """(K,) mean squared change of command per step, each axis in units of the most the
    acceleration limits allow over that step (:func:`navkit.plugin.acceleration_bounds`:
    the first step from the robot's current velocity, over one control period): 0 for a
    candidate that holds the current velocity, at most 2 for one that changes both v and
    omega as fast as the robot can at every step."""
    current = np.array([context.state.v, context.state.omega])
    bound = acceleration_bounds(context.limits, context.time_axis, context.control_period_s)  # (H, 2)
    compiled = compiled_mppi()
    if compiled is not None:
        # The same (K, H) squared changes, to the bit, without the (K, H, 2) temporaries; numpy's mean.
        controls = np.ascontiguousarray(context.controls, dtype=float)
        squared = np.empty(controls.shape[:2])
        compiled.squared_change_per_step(controls, current, bound, squared)
        return squared.mean(axis=1)
    steps = np.diff(
        np.concatenate([np.broadcast_to(current, (context.controls.shape[0], 1, 2)), context.controls], axis=1), axis=1
    )
    return ((steps / bound) ** 2).sum(axis=2).mean(axis=1)


@dataclass(frozen=True)
class MPPISelector(Selector):
    """Model-predictive path integral control (Williams et al. 2017; Nav2's MPPI): score
    every sampled control sequence, weight each by exp(-cost / temperature) and command the
    first step of the weighted average sequence.

    The score of a sample is the composition's weighted, normalised cost terms plus
    ``effort_weight`` times its control effort plus ``violation_cost`` if a constraint
    rejects it: a large finite cost, as Nav2's MPPI does, rather than a dropped sample.

    The selector's solution is the whole weighted-average sequence
    (``Selection.control_sequence``); the local planner hands it to the trajectory
    generator at the next tick (``mppi_sampler`` samples around it, shifted by one step)
    and forgets it at each episode's start. When every sample violates a constraint, the
    ``fallback`` is ``dwa``'s (:mod:`navkit.plugin.fallback`) and the explanation says so.

    The average of admissible sequences need not be admissible itself (two samples
    passing an obstacle on either side average to one through it); a low temperature makes
    that rare. navkit does not re-check the average against the constraints.
    """

    name = "mppi"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    temperature: float = 0.1
    """MPPI's lambda (Williams et al. 2017), in units of the score: lower follows the best samples more
    closely (0.02 is close to taking the best one), higher averages more of them. A finite positive
    number."""
    effort_weight: float = 0.1
    """The weight of a sample's control effort in its score (:func:`control_effort`: the mean squared
    change of command per step, in units of what the acceleration limits allow); 0 ignores effort. A
    finite number >= 0."""
    violation_cost: float = 1000.0
    """What a constraint's rejection adds to a sample's score, in units of the score: a large finite cost
    instead of a dropped sample. A finite positive number."""
    normalisation: Literal["minmax", "none"] = "minmax"
    """How each cost term is scaled before the weighted sum, as ``dwa``'s: ``"minmax"`` rescales it over
    the admissible samples as (c - min) / max(max - min, span_floor), so that weights compare terms of
    different units, a rejected sample's terms clipped to [0, 1]; ``"none"`` sums the raw costs, a
    non-finite cost counting as the worst admissible one."""
    fallback: Fallback = "escape"
    """What to do when every sample violates a constraint, as ``dwa``'s: ``"escape"`` drives the least-bad
    candidate (never into static geometry, then the latest first predicted contact, then the most room;
    :mod:`navkit.plugin.fallback`); ``"brake"`` slows at the deceleration limit; ``"manoeuvre"`` searches the
    manoeuvres of the contingency library under ``manoeuvre``'s policy, as ``dwa``'s. The explanation says
    which was done."""
    manoeuvre: ManoeuvrePolicy = ManoeuvrePolicy()
    """The ``"manoeuvre"`` fallback's policy, as ``dwa``'s; read only with ``fallback = "manoeuvre"``."""

    def __post_init__(self) -> None:
        for key in ("temperature", "violation_cost"):
            value = getattr(self, key)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{key} must be a finite positive number, found {value!r}")
        if not (self.effort_weight >= 0 and math.isfinite(self.effort_weight)):
            raise ValueError(f"effort_weight must be a finite number >= 0, found {self.effort_weight!r}")

    def fuse(self, constraints: Sequence[Constraint], cost_terms: Sequence[CostTerm]) -> FusedEvaluation | None:
        """As ``dwa``'s: the fused evaluation of a composition of built-ins, or None."""
        if type(self) is not MPPISelector:
            return None
        return fused_dwa(constraints, cost_terms)

    def select(self, context: TickContext, evaluation: CandidateEvaluation) -> Selection:
        admissible = evaluation.admissible
        if not admissible.any():
            return nothing_admissible(self.fallback, self.manoeuvre, context, evaluation)
        normalised = normalised_costs(evaluation, self.normalisation, everywhere=True)
        total = (
            evaluation.weights @ normalised
            + self.effort_weight * control_effort(context)
            + np.where(admissible, 0.0, self.violation_cost)
        )
        weights = np.exp(-(total - total.min()) / self.temperature)
        weights /= weights.sum()
        # A weighted average lies within the range of the samples at each step, and so within
        # the window and the limits they keep; the clip removes rounding beyond that range.
        sequence = np.einsum("k,khc->hc", weights, context.controls)
        np.clip(sequence, context.controls.min(axis=0), context.controls.max(axis=0), out=sequence)
        command = (float(sequence[0, 0]), float(sequence[0, 1]))
        return Selection(-1, command, False, normalised, total, control_sequence=sequence)


@hookimpl
def register_selectors() -> list[type[Selector]]:
    return [DWASelector, MPPISelector]
