"""The ``dwa`` selector's fused evaluation (``Selector.fuse``): a composition whose every
constraint and cost term is a built-in of this package is measured in one compiled pass
(:mod:`navkit.plugin.fused`) instead of component by component, with the same bits.

The costs are built from the pass's arrays by the terms' own rules (``heading_error``,
``exponential_proximity``, the risk sum); a built-in that the pass does not measure
(``velocity``, ``goal_distance`` at the final pose, the static map's ``static_collision``
and ``static_clearance``) is asked for its verdict or cost as usual, unchecked as in
declared checks (it passes the conformance suite).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import (
    Constraint,
    ConstraintResult,
    CostTerm,
    FusedArrays,
    FusedPass,
    FusedSpec,
    NearestRequest,
    Proximity,
    TickContext,
    fuses,
    steps_within,
)

from .constraints import CollisionConstraint, PredictedCollisionConstraint
from .cost_terms import (
    ClearanceCost,
    CountCost,
    FutureClearanceCost,
    GoalDistanceCost,
    HeadingCost,
    RiskCost,
    VelocityCost,
    exponential_proximity,
    heading_error,
)
from .static_map import StaticClearanceCost, StaticCollisionConstraint

#: Built-ins the fused evaluation calls as they are, in composition order.
_CALLED_AS_THEY_ARE = (VelocityCost, StaticCollisionConstraint, StaticClearanceCost)


def _constraint_request(constraint: Constraint) -> NearestRequest | None:
    if type(constraint) is CollisionConstraint:
        return NearestRequest("current", between_steps=constraint.between_steps)
    if type(constraint) is PredictedCollisionConstraint:
        return NearestRequest(
            "predicted",
            between_steps=constraint.between_steps,
            inflation_sigmas=constraint.inflation_sigmas,
            growth=constraint.growth,
            growth_max_m=constraint.growth_max_m,
        )
    return None


def _proximity(term: CostTerm) -> Proximity | None:
    if type(term) is ClearanceCost:
        return Proximity(NearestRequest("current", measure=term.distance), final=term.steps == "final")
    if type(term) is FutureClearanceCost:
        request = NearestRequest(
            "predicted",
            measure=term.distance,
            inflation_sigmas=term.inflation_sigmas,
            growth=term.growth,
            growth_max_m=term.growth_max_m,
        )
        return Proximity(request, final=term.steps == "final")
    return None


class FusedDWA:
    """The fused evaluation of one composition's constraints and cost terms
    (:meth:`evaluate`), made by :func:`fused_dwa` where every one is a built-in it knows."""

    def __init__(self, constraints: Sequence[Constraint], cost_terms: Sequence[CostTerm], spec: FusedSpec) -> None:
        self.constraints = tuple(constraints)
        self.cost_terms = tuple(cost_terms)
        self.spec = spec
        self._pass = FusedPass(spec)
        self._proximity_terms = [t for t in self.cost_terms if _proximity(t) is not None]
        # Where each term's cost comes from: (kind, row of its kind in the pass's arrays).
        rows = {"proximity": 0, "risk": 0, "count": 0}
        self._slots: list[tuple[str, int]] = []
        for term in self.cost_terms:
            kind = type(term)
            slot = (
                "proximity"
                if kind in (ClearanceCost, FutureClearanceCost)
                else "risk"
                if kind is RiskCost
                else "count"
                if kind is CountCost
                else "heading"
                if kind is HeadingCost
                else "closest_goal"
                if kind is GoalDistanceCost and term.measure == "closest"
                else "own"
            )
            self._slots.append((slot, rows.get(slot, 0)))
            if slot in rows:
                rows[slot] += 1

    def evaluate(self, context: TickContext) -> tuple[list[ConstraintResult], NDArray[np.float64]] | None:
        """Each constraint's result and the (T, K) raw costs of this tick, the bits of the
        components' own ``evaluate`` and ``cost``; None where the fused pass does not apply
        (:func:`navkit.plugin.fused.fuses`), for the per-component path."""
        if not fuses(context):
            return None
        steps = np.array(
            [
                steps_within(context.time_axis, t.look_ahead_s if type(t) is ClearanceCost else np.inf)
                for t in self._proximity_terms
            ],
            dtype=np.int64,
        )
        arrays = self._pass(context, steps)
        results, fused_row = [], 0
        for constraint in self.constraints:
            if type(constraint) in _CALLED_AS_THEY_ARE:
                results.append(constraint.evaluate(context))
                continue
            results.append(
                ConstraintResult(
                    arrays.admissible[fused_row], arrays.violation_time_s[fused_row], arrays.obstacle_id[fused_row]
                )
            )
            fused_row += 1
        raw = np.empty((len(self.cost_terms), context.candidates.shape[0]))
        for t, (term, (slot, row)) in enumerate(zip(self.cost_terms, self._slots, strict=True)):
            raw[t] = self._cost(term, slot, row, context, arrays)
        return results, raw

    @staticmethod
    def _cost(term: CostTerm, slot: str, row: int, context: TickContext, arrays: FusedArrays) -> NDArray[np.float64]:
        if slot == "heading":
            assert isinstance(term, HeadingCost)
            closest = arrays.closest_goal if term.arrival_radius_m > 0 else None
            return heading_error(context.final_poses, context.goal, closest, term.arrival_radius_m)
        if slot == "closest_goal":
            return arrays.closest_goal
        if slot == "proximity":
            assert isinstance(term, (ClearanceCost, FutureClearanceCost))
            return exponential_proximity(arrays.proximity_least[row], context.d_safe, term.gain)
        if slot == "risk":
            return arrays.risk_penalty[row].sum(axis=1)  # the term's own sum, over the same (K, N) layout
        if slot == "count":
            return arrays.count_imbalance[row]
        return term.cost(context)  # velocity, goal_distance at the final pose, static_clearance: their own


def fused_dwa(constraints: Sequence[Constraint], cost_terms: Sequence[CostTerm]) -> FusedDWA | None:
    """The fused evaluation of these components, or None unless each is exactly a
    built-in class this module knows (a subclass may change any rule). A composition
    whose constraints the pass does not measure (only the static map's) is fused too."""
    requests = []
    for constraint in constraints:
        if type(constraint) in _CALLED_AS_THEY_ARE:
            continue
        request = _constraint_request(constraint)
        if request is None:
            return None
        requests.append((request, constraint.margin_m))
    proximity, risk_rules, counts, closest_goal = [], [], [], False
    for term in cost_terms:
        kind = type(term)
        near = _proximity(term)
        if near is not None:
            proximity.append(near)
        elif kind is HeadingCost:
            closest_goal |= term.arrival_radius_m > 0
        elif kind is GoalDistanceCost:
            closest_goal |= term.measure == "closest"
        elif kind is RiskCost:
            risk_rules.append(np.array(term.active_rules, dtype=float))
        elif kind is CountCost:
            counts.append((float(term.cone_rad), float(term.max_distance_m)))
        elif kind not in _CALLED_AS_THEY_ARE:
            return None
    spec = FusedSpec(tuple(requests), tuple(proximity), closest_goal, tuple(risk_rules), tuple(counts))
    return FusedDWA(constraints, cost_terms, spec)
