"""Built-in planner ``dwa``: normalise each term over the admissible candidates, weight,
sum, and take the least; when nothing is admissible, escape (the least-bad candidate) or
brake, as its ``fallback`` says (:mod:`navkit.fallback`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

import navkit
from navkit.components import Planner
from navkit.context import TickContext
from navkit.explanation import CandidateEvaluation, Selection
from navkit.fallback import Fallback, choose, fallback_selection


@dataclass(frozen=True)
class DWAPlanner(Planner):
    """Weighted-sum selection of the Dynamic Window Approach (Fox et al. 1997; Hahn 2025).

    normalisation: ``"minmax"`` rescales each term over the admissible candidates as
    (c - min) / max(max - min, span_floor), so weights compare terms of different units
    (a term equal on all of them becomes 0; a spread below the term's span floor is not
    stretched to the full [0, 1]); ``"none"`` sums raw costs (the paper's literal Eq. 6).
    Ties on the total cost go to the faster candidate, then the one turning least,
    then the first in candidate order.

    fallback: what to do when no candidate is admissible. ``"escape"`` (default) drives
    the least-bad candidate: never into static geometry, the latest first predicted
    contact, then the most room (rules in :mod:`navkit.fallback`); ``"brake"`` slows at
    the deceleration limit, which suits static surroundings but lets a moving obstacle
    run the robot over.
    """

    name = "dwa"
    normalisation: Literal["minmax", "none"] = "minmax"
    fallback: Fallback = "escape"

    def select(self, context: TickContext, evaluation: CandidateEvaluation) -> Selection:
        raw = evaluation.raw_costs
        admissible = evaluation.admissible
        normalised = np.full(raw.shape, np.nan)
        total = np.full(raw.shape[1], np.nan)
        if not admissible.any():
            return fallback_selection(self.fallback, context, evaluation, normalised, total)
        costs = raw[:, admissible]
        if self.normalisation == "minmax":
            low = costs.min(axis=1, keepdims=True)
            span = costs.max(axis=1, keepdims=True) - low
            if evaluation.span_floors is not None:
                span = np.maximum(span, np.asarray(evaluation.span_floors, dtype=float)[:, None])
            costs = np.divide(costs - low, span, out=np.zeros_like(costs), where=span > 0)
        normalised[:, admissible] = costs
        total[admissible] = evaluation.weights @ costs
        rows = np.flatnonzero(admissible)
        best = choose(rows, context.candidates, total[rows])
        command = (float(context.candidates[best, 0]), float(context.candidates[best, 1]))
        return Selection(int(best), command, False, normalised, total)


@navkit.hookimpl
def register_planners() -> list[type[Planner]]:
    return [DWAPlanner]
