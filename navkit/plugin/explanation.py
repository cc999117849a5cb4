"""What a planning tick decided and why: arrays that plots and tests can read.

This plays the role of Nav2 DWB's evaluation message: for every candidate, its raw and
weighted cost per term, whether it was admissible, and which constraint rejected it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navkit.plugin.obstacles import Prediction
from navkit.plugin.window import DynamicWindow


@dataclass(frozen=True, eq=False)
class CandidateEvaluation:
    """Inputs of the selection step, as the local planner computed them.

    term_names: (T,) cost-term names in composition order.
    weights: (T,) the composition's weights.
    raw_costs: (T, K) each term's raw cost per candidate.
    admissible: (K,) bool, True where every constraint accepted the candidate.
    span_floors: (T,) each term's normalisation floor (see ``CostTerm.span_floor``), in
        the term's raw unit; None means 0 for every term.
    violation_time_s: (K,) earliest instant [s after now] at which any constraint about
        obstacles (not about static geometry) rejects the candidate; NaN where none does.
    obstacle_id: (K,) the obstacle of that earliest violation, -1 if none.
    static_violation: (K,) bool, True where a constraint about static geometry (see
        ``Constraint.static``) rejects the candidate.
    The last three are what a fallback (:mod:`navkit.plugin.fallback`) reads when nothing is
    admissible; None where a caller does not provide them.
    """

    term_names: tuple[str, ...]
    weights: NDArray[np.float64]
    raw_costs: NDArray[np.float64]
    admissible: NDArray[np.bool_]
    span_floors: NDArray[np.float64] | None = None
    violation_time_s: NDArray[np.float64] | None = None
    obstacle_id: NDArray[np.int64] | None = None
    static_violation: NDArray[np.bool_] | None = None


@dataclass(frozen=True, eq=False)
class Selection:
    """The selector's choice.

    index: the chosen candidate's row; -1 when braking, or when the command is the
        selector's own (a blend of candidates, as MPPI's weighted average), not a row.
    command: (v [m/s], omega [rad/s]) to send to the robot.
    braking: True when the robot brakes (index -1): towards standstill as fast as the
        window allows, at the deceleration limit (at once with ``[window] bounds = "limits"``).
    normalised_costs: (T, K) each term after normalisation (NaN where inadmissible).
    total_cost: (K,) weighted sum (NaN where inadmissible).
    fallback: ``""`` when an admissible candidate was chosen; otherwise the fallback
        that chose the command when nothing was admissible (``"escape"``, ``"brake"`` or
        ``"manoeuvre"``).
    fallback_reason: a sentence saying why the fallback chose what it did (``""`` if none).
    control_sequence: (H, 2) the selector's whole plan, v [m/s], omega [rad/s] per rollout
        step, whose first row is ``command``; None: the chosen candidate's sequence (the
        braking command held, when braking). The local planner hands it to the trajectory
        generator at the next tick, as the previous solution.
    """

    index: int
    command: tuple[float, float]
    braking: bool
    normalised_costs: NDArray[np.float64]
    total_cost: NDArray[np.float64]
    fallback: str = ""
    fallback_reason: str = ""
    control_sequence: NDArray[np.float64] | None = None


@dataclass(frozen=True, eq=False)
class TickExplanation:
    """Everything about one tick's candidates.

    candidates: (K, 2) each candidate's first command, v [m/s], omega [rad/s].
    trajectories: (K, H, 3) rolled-out poses.
    term_names: (T,) cost-term names; weights (T,).
    raw_costs, normalised_costs, weighted_costs: (T, K); the last two NaN where inadmissible.
    total_cost: (K,) sum of weighted costs, NaN where inadmissible.
    admissible: (K,) bool.
    rejected_by: (K,) name of the first constraint (in composition order) that rejected
        the candidate, "" where admissible.
    violation_time_s: (K,) that constraint's first violation instant [s after now], NaN if none.
    obstacle_id: (K,) the obstacle involved, -1 if none.
    fallback: ``""`` when an admissible candidate was chosen, else the fallback used when
        nothing was admissible (``"escape"``: the least-bad candidate; ``"brake"``;
        ``"manoeuvre"``: a contingency manoeuvre, its sequence in ``solution``).
    fallback_reason: why the fallback chose what it did, ``""`` if no fallback ran.
    controls: (K, H, 2) each candidate's control sequence (None: each holds its command).
    solution: (H, 2) the plan the selector chose, first row the command.
    generator: the label of the trajectory generator that supplied the candidates.
    """

    candidates: NDArray[np.float64]
    trajectories: NDArray[np.float64]
    term_names: tuple[str, ...]
    weights: NDArray[np.float64]
    raw_costs: NDArray[np.float64]
    normalised_costs: NDArray[np.float64]
    weighted_costs: NDArray[np.float64]
    total_cost: NDArray[np.float64]
    admissible: NDArray[np.bool_]
    rejected_by: NDArray[np.str_]
    violation_time_s: NDArray[np.float64]
    obstacle_id: NDArray[np.int64]
    rejection_templates: Mapping[str, str]
    fallback: str = ""
    fallback_reason: str = ""
    controls: NDArray[np.float64] | None = None
    solution: NDArray[np.float64] | None = None
    generator: str = ""

    def __post_init__(self) -> None:
        # Observers (the tick hook, recorders) share these arrays: nobody may write to them.
        for _name, value in vars(self).items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    def raw(self, term: str) -> NDArray[np.float64]:
        """(K,) raw cost of the named term."""
        raw: NDArray[np.float64] = self.raw_costs[self._term_index(term)]
        return raw

    def weighted(self, term: str) -> NDArray[np.float64]:
        """(K,) weighted, normalised cost of the named term."""
        weighted: NDArray[np.float64] = self.weighted_costs[self._term_index(term)]
        return weighted

    def reason(self, k: int) -> str:
        """A sentence saying why candidate ``k`` was rejected, or ``""`` if it was admissible."""
        constraint = str(self.rejected_by[k])
        if not constraint:
            return ""
        text = self.rejection_templates[constraint].format(
            obstacle_id=int(self.obstacle_id[k]), time_s=float(self.violation_time_s[k])
        )
        return f"{constraint}: {text}"

    def find(self, v: float, omega: float) -> int:
        """Row of the candidate nearest to (v, omega)."""
        return int(np.argmin(np.hypot(self.candidates[:, 0] - v, self.candidates[:, 1] - omega)))

    def _term_index(self, term: str) -> int:
        try:
            return self.term_names.index(term)
        except ValueError:
            raise KeyError(f"no cost term {term!r} in this tick; terms: {', '.join(self.term_names)}") from None


@dataclass(frozen=True, eq=False)
class Decision:
    """The outcome of one planning tick.

    command: (v [m/s], omega [rad/s]), within the dynamic window and the robot's limits.
    braking: True when the robot brakes at its deceleration limit (nothing was admissible
        and the fallback braked).
    index: the chosen candidate's row in ``explanation.candidates``; -1 when braking or
        when the command is the selector's own blend (see :attr:`Selection.index`).
    fallback: see :attr:`TickExplanation.fallback`.
    window: the dynamic window the candidates were drawn from.
    explanation: per-candidate costs and verdicts.
    prediction: what the predictor expected of the obstacles.
    """

    command: tuple[float, float]
    braking: bool
    index: int
    window: DynamicWindow
    explanation: TickExplanation
    prediction: Prediction

    @property
    def fallback(self) -> str:
        """``""`` when an admissible candidate was chosen, else ``"escape"``, ``"brake"`` or ``"manoeuvre"``."""
        return self.explanation.fallback
