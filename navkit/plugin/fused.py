"""The fused pass: one compiled call that measures what a composition of the built-in DWA
constraints and cost terms reads, for a selector that offers it (``Selector.fuse``; the
built-in ``dwa`` does, for a composition of built-ins only).

At a few obstacles a tick's arithmetic is small and its time goes to calling some forty
numpy functions on arrays of a few thousand elements, each with its own overhead. The
fused pass (:mod:`navkit.kernels.dwa`, ``navkit[fast]``) computes in one call every
nearest-obstacle request of the composition (as :meth:`TickContext.nearest_obstacle`), the
constraints' first contacts (as ``first_contact_of_nearest``), the rollouts' closest
approach to the goal, the proximity terms' least distances, and the risk penalties and
count imbalances of every (candidate, obstacle) pair at the final instant. What depends on
numpy's own transcendental functions (``arctan2``, ``exp``) and summation order stays with
numpy, so the costs that the selector builds from :class:`FusedArrays` are the
per-component path's bits.

:class:`FusedPass` runs it. It applies to small ticks only (:func:`fuses`): fewer than
:data:`~navkit.plugin.context.FINAL_PAIRS_FROM_OBSTACLES` obstacles and fewer candidate x
step x obstacle elements than the compiled kernel's pruning threshold
(:data:`~navkit.plugin.context.PRUNE_FROM_ELEMENTS`), where the per-component path reads
every pair too. Larger ticks, ticks without obstacles, the numpy kernel and full checks
(``NAVKIT_CHECKS=full``) take the per-component path. Above that size the per-component
path first leaves out the obstacles that cannot be nearest, which pays: measured on
``enhanced_mppi_nav2`` at 12 obstacles (1000 x 56 x 12 elements), the fused pass over every
obstacle took 3.5 ms a tick, the pruned components 2.7 ms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from navkit import kernels
from navkit.plugin.context import FINAL_PAIRS_FROM_OBSTACLES, PRUNE_FROM_ELEMENTS, TickContext

if TYPE_CHECKING:
    from navkit.plugin.components import ConstraintResult


class FusedEvaluation(Protocol):
    """What ``Selector.fuse`` returns: an evaluation of the composition's constraints and
    cost terms for the ticks it applies to."""

    def evaluate(self, context: TickContext) -> tuple[Sequence[ConstraintResult], NDArray[np.float64]] | None:
        """Each constraint's result, in composition order, and the (T, K) raw costs, the
        bits the components' own ``evaluate`` and ``cost`` give; or None for a tick it does
        not apply to (the local planner then calls each component)."""


@dataclass(frozen=True)
class NearestRequest:
    """One call of :meth:`TickContext.nearest_obstacle`, by its arguments (rows always)."""

    positions: Literal["current", "predicted"]
    measure: Literal["surface", "centre"] = "surface"
    between_steps: bool = False
    inflation_sigmas: float = 0.0
    growth: float = 0.0
    growth_max_m: float = 1.0


@dataclass(frozen=True)
class Proximity:
    """A term that reads the least of one request's distances over its first ``steps``
    rollout steps (all when None), or only the last of them (``final``)."""

    request: NearestRequest
    final: bool = False


@dataclass(frozen=True)
class FusedSpec:
    """What one fused pass measures, in composition order within each kind.

    constraints: (request, margin_m [m]) of each collision constraint.
    proximity: the proximity terms' requests (``clearance``, ``future_clearance``).
    closest_goal: whether the rollouts' closest approach to the goal is needed.
    risk_rules: each risk term's (M, 4) rows: max |bearing| [rad], min and max centre
    distance [d_safe], penalty; the first match wins.
    counts: each count term's (cone half-width [rad], max centre distance [m]).
    """

    constraints: tuple[tuple[NearestRequest, float], ...] = ()
    proximity: tuple[Proximity, ...] = ()
    closest_goal: bool = False
    risk_rules: tuple[NDArray[np.float64], ...] = ()
    counts: tuple[tuple[float, float], ...] = ()

    @property
    def requests(self) -> tuple[NearestRequest, ...]:
        """Every distinct request, in order of first use."""
        seen: dict[NearestRequest, None] = {}
        for request, _ in self.constraints:
            seen.setdefault(request)
        for term in self.proximity:
            seen.setdefault(term.request)
        return tuple(seen)


@dataclass(frozen=True)
class FusedArrays:
    """What a fused pass measured for one tick of K candidates and N obstacles.

    admissible, violation_time_s, obstacle_id: (C, K) each constraint's verdict, as
    ``ConstraintResult``'s fields. closest_goal: (K,) [m], empty unless asked for.
    proximity_least: (Q, K) [m] each proximity term's least distance over its steps.
    risk_penalty: (S, K, N) each risk term's penalty per pair. count_imbalance: (U, K)
    each count term's |left - right|, as floats.
    """

    admissible: NDArray[np.bool_]
    violation_time_s: NDArray[np.float64]
    obstacle_id: NDArray[np.int64]
    closest_goal: NDArray[np.float64]
    proximity_least: NDArray[np.float64]
    risk_penalty: NDArray[np.float64]
    count_imbalance: NDArray[np.float64]


def fuses(context: TickContext) -> bool:
    """Whether the fused pass applies to this tick: the compiled kernel selected, at least
    one obstacle, fewer than :data:`FINAL_PAIRS_FROM_OBSTACLES`, and fewer elements than
    the compiled kernel's pruning threshold (so that the per-component path, too, reads
    every obstacle)."""
    if kernels.selected_kernel() != "numba":
        return False
    k, h, n = context.candidates.shape[0], context.time_axis.shape[0], len(context.obstacles)
    return 0 < n < FINAL_PAIRS_FROM_OBSTACLES and k * h * n < PRUNE_FROM_ELEMENTS["numba"]


class FusedPass:
    """The fused pass of one :class:`FusedSpec`, its fixed arrays laid out once: call it on
    a tick for which :func:`fuses` holds."""

    def __init__(self, spec: FusedSpec) -> None:
        self.spec = spec
        requests = spec.requests
        self.requests = requests
        index = {request: i for i, request in enumerate(requests)}
        with_rows = [any(r == request for r, _ in spec.constraints) for request in requests]
        # A sampled surface minimum of the same positions comes with a sweep's pass.
        source = [-1] * len(requests)
        for i, request in enumerate(requests):
            if request.between_steps:
                for j, other in enumerate(requests):
                    if source[j] < 0 and not with_rows[j] and other == NearestRequest(request.positions):
                        source[j] = i
                        break
        self._widened = any(r.inflation_sigmas > 0 or r.growth > 0 for r in requests)
        most_rules = max((len(r) for r in spec.risk_rules), default=0)
        rules = np.zeros((len(spec.risk_rules), most_rules, 4))
        for i, table in enumerate(spec.risk_rules):
            rules[i, : len(table)] = table
        self._fixed = dict(
            request_path=np.array([0 if r.positions == "current" else 1 for r in requests], dtype=np.int64),
            request_surface=np.array([r.measure == "surface" for r in requests], dtype=bool),
            request_sweep=np.array([r.between_steps for r in requests], dtype=bool),
            request_rows=np.array(with_rows, dtype=bool),
            request_from=np.array(source, dtype=np.int64),
            constraint_request=np.array([index[r] for r, _ in spec.constraints], dtype=np.int64),
            constraint_margin=np.array([m for _, m in spec.constraints], dtype=float),
            proximity_request=np.array([index[p.request] for p in spec.proximity], dtype=np.int64),
            proximity_final=np.array([p.final for p in spec.proximity], dtype=bool),
            risk_rules=rules,
            risk_rule_count=np.array([len(r) for r in spec.risk_rules], dtype=np.int64),
            count_cone=np.array([cone for cone, _ in spec.counts], dtype=float),
            count_max_m=np.array([m for _, m in spec.counts], dtype=float),
        )
        self._pairs = bool(spec.risk_rules or spec.counts)

    def __call__(self, context: TickContext, proximity_steps: NDArray[np.int64]) -> FusedArrays:
        """The pass's arrays for this tick. proximity_steps: (Q,) how many rollout steps
        each proximity term reads (the first ones; at least 1)."""
        from navkit.kernels import dwa  # noqa: PLC0415 (optional: navkit[fast], numba)

        spec, fixed = self.spec, self._fixed
        k, h, n = context.candidates.shape[0], context.time_axis.shape[0], len(context.obstacles)
        now = context.obstacles.positions
        paths = np.empty((2, h, n, 2))
        paths[0] = now[None, :, :]
        paths[1] = context.prediction.positions.transpose(1, 0, 2)
        if self._widened:
            widen_terms = [
                context._widening(r.inflation_sigmas, r.growth, r.growth_max_m) if r.positions == "predicted" else []
                for r in self.requests
            ]
            widen = np.zeros((len(self.requests), max(len(t) for t in widen_terms), h, n))
            for i, terms in enumerate(widen_terms):
                for j, term in enumerate(terms):
                    widen[i, j] = term[0]
            widen_count = np.array([len(t) for t in widen_terms], dtype=np.int64)
        else:
            widen = np.zeros((len(self.requests), 0, h, n))
            widen_count = np.zeros(len(self.requests), dtype=np.int64)
        c = len(spec.constraints)
        admissible = np.empty((c, k), dtype=bool)
        violation_time = np.empty((c, k))
        obstacle_id = np.empty((c, k), dtype=np.int64)
        closest_goal = np.empty(k if spec.closest_goal else 0)
        proximity_least = np.empty((len(spec.proximity), k))
        if self._pairs:  # numpy's arctan2 of TickContext.final_bearing_to_predicted, before its wrap
            final = context.trajectories[:, -1, :2]
            target = context.prediction.positions[:, -1, :]
            absolute = np.arctan2(target[None, :, 1] - final[:, None, 1], target[None, :, 0] - final[:, None, 0])
        else:
            absolute = np.empty((0, 0))
        risk_penalty = np.empty((len(spec.risk_rules), k, n))
        count_imbalance = np.zeros((len(spec.counts), k))
        dwa.dwa_pass(
            context.trajectories,
            context.controls,
            context.state.position,
            now,
            paths,
            context.contact_distance,
            fixed["request_path"],
            fixed["request_surface"],
            fixed["request_sweep"],
            widen,
            widen_count,
            fixed["request_rows"],
            fixed["request_from"],
            kernels.SWEEP_EXACT_BELOW_M,
            kernels.PRUNE_SLACK_M,
            fixed["constraint_request"],
            fixed["constraint_margin"],
            context.time_axis,
            context.obstacles.ids,
            admissible,
            violation_time,
            obstacle_id,
            context.goal,
            closest_goal,
            fixed["proximity_request"],
            proximity_steps,
            fixed["proximity_final"],
            proximity_least,
            absolute,
            fixed["risk_rules"],
            fixed["risk_rule_count"],
            float(context.d_safe),
            risk_penalty,
            fixed["count_cone"],
            fixed["count_max_m"],
            count_imbalance,
        )
        return FusedArrays(
            admissible, violation_time, obstacle_id, closest_goal, proximity_least, risk_penalty, count_imbalance
        )


def steps_within(time_axis: NDArray[np.float64], look_ahead_s: float) -> int:
    """How many rollout instants of ``time_axis`` lie within ``look_ahead_s`` [s] (at least
    the first; all where it is inf)."""
    if not math.isfinite(look_ahead_s):
        return int(time_axis.shape[0])
    return max(1, int(np.searchsorted(time_axis, look_ahead_s + 1e-9)))
