"""Built-in cost terms (lower is better), each evaluated on every candidate's rollout.

``heading``, ``velocity``, ``goal_distance``, ``clearance``, ``future_clearance``,
``risk`` and ``count``: Hahn 2025, Eq. 6-12, as restated in the paper notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from navkit.plugin import (
    CostTerm,
    TickContext,
    check_prediction_widening,
    hookimpl,
    steps_within,
    wrap_angle,
)

# exp() of anything above this overflows float64; clearance costs saturate there.
_MAX_EXPONENT = 700.0


def exponential_proximity(distance: NDArray[np.float64], d_safe: float, gain: float) -> NDArray[np.float64]:
    """exp(gain * (d_safe - distance)): about 1 at d_safe, rising steeply closer in (Eq. 9-10).

    distance: (K,) [m] (may be +inf where no obstacle exists: cost 0). gain [1/m].
    """
    return np.exp(np.minimum(gain * (d_safe - distance), _MAX_EXPONENT))


def _check_positive(name: str, value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite positive number, found {value!r}")


@dataclass(frozen=True)
class HeadingCost(CostTerm):
    """|angle| [rad] between the rollout's final heading and the bearing from its final
    position to the goal, in [0, pi] (Eq. 7)."""

    name = "heading"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    unit = "rad"
    arrival_radius_m: float = 0.0
    """[m] A rollout that passes within this distance of the goal has arrived and costs 0 (its heading
    beyond the goal is irrelevant); 0 turns this off, the paper's literal reading. A finite number >= 0."""

    def __post_init__(self) -> None:
        if not (self.arrival_radius_m >= 0 and math.isfinite(self.arrival_radius_m)):
            raise ValueError(f"arrival_radius_m must be a finite number >= 0, found {self.arrival_radius_m!r}")

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        closest = context.closest_goal_distance if self.arrival_radius_m > 0 else None
        return heading_error(context.final_poses, context.goal, closest, self.arrival_radius_m)


def heading_error(
    final: NDArray[np.float64],
    goal: NDArray[np.float64],
    closest_goal: NDArray[np.float64] | None,
    arrival_radius_m: float,
) -> NDArray[np.float64]:
    """(K,) ``heading``'s cost [rad]: |angle| between each final heading and the bearing from
    its final position to the goal. final: (K, 3) final poses; goal: (2,) [m];
    closest_goal: (K,) each rollout's closest approach to the goal [m], read where
    ``arrival_radius_m`` > 0 (a rollout that came within it costs 0)."""
    bearing = np.arctan2(goal[1] - final[:, 1], goal[0] - final[:, 0])
    error = np.abs(wrap_angle(bearing - final[:, 2]))
    if arrival_radius_m > 0:
        assert closest_goal is not None
        error = np.where(closest_goal <= arrival_radius_m, 0.0, error)
    return error


@dataclass(frozen=True)
class VelocityCost(CostTerm):
    """v_max - v [m/s]: the conventional DWA's preference for speed. v is the candidate's
    mean commanded speed over the horizon (``TickContext.mean_speed``): its one speed for a
    candidate that holds one command."""

    name = "velocity"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    unit = "m/s"

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        return context.limits.v_max - context.mean_speed


@dataclass(frozen=True)
class GoalDistanceCost(CostTerm):
    """Distance [m] from the rollout to the goal (Eq. 8: the enhanced DWA's replacement of
    the velocity term)."""

    name = "goal_distance"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    unit = "m"
    measure: Literal["closest", "final"] = "closest"
    """Which distance is the cost: ``"closest"`` takes the rollout's closest approach to the goal, so that
    a rollout that passes through the goal is not penalised for carrying on beyond it; ``"final"`` takes
    the distance from its final position, the paper's literal reading."""

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        if self.measure == "final":
            final = context.final_poses
            return np.hypot(context.goal[0] - final[:, 0], context.goal[1] - final[:, 1])
        return context.closest_goal_distance


def _least(distance: NDArray[np.float64], steps: str) -> NDArray[np.float64]:
    """(K,) least of per-step distances (K, H) [m] over the rollout (or its last step)."""
    return distance[:, -1] if steps == "final" else distance.min(axis=1)


@dataclass(frozen=True)
class _ProximityCost(CostTerm):
    """exp(gain (d_safe - d)), d the least distance [m] between the rollout and the obstacles:
    the fields and rule that ``clearance`` (Eq. 9) and ``future_clearance`` (Eq. 10) share."""

    span_floor = 1.0  # the cost at d = d_safe
    gain: float = 5.0
    """[1/m] The paper's alpha_c (``clearance``) or alpha_f (``future_clearance``), inside the exponent: the
    cost is about 1 at d_safe and multiplies by e for every 1 / gain metres nearer. A finite positive number."""
    distance: Literal["surface", "centre"] = "surface"
    """How a distance to an obstacle is measured: ``"surface"`` is the centre distance minus both radii
    (the robot's and the obstacle's), ``"centre"`` the distance between centres."""
    steps: Literal["all", "final"] = "all"
    """Which rollout instants count: ``"all"`` takes the least distance over the whole rollout (within
    ``look_ahead_s`` for ``clearance``), ``"final"`` only its last instant (the last within ``look_ahead_s``;
    the paper's t+1 when the horizon is one step)."""

    def __post_init__(self) -> None:
        _check_positive("gain", self.gain)


@dataclass(frozen=True)
class ClearanceCost(_ProximityCost):
    """exp(gain (d_safe - c)), c the least distance [m] between the rollout and the
    obstacles' *current* positions (Eq. 9)."""

    name = "clearance"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    look_ahead_s: float = math.inf
    """[s] Read only the rollout instants at most this far ahead (at least the first). Where a moving
    obstacle is now says little about where it will be seconds later: over a 2 s rollout, a robot that
    moves at all comes closer to some obstacle's present position and pays for it, so among moving
    obstacles the term rewards standing still. inf, the default, reads the whole rollout, the paper's
    reading; a positive number."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.look_ahead_s > 0:
            raise ValueError(
                "look_ahead_s must be a positive number of seconds (inf: the whole rollout), "
                f"found {self.look_ahead_s!r}"
            )

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        per_step = context.nearest_obstacle("current", measure=self.distance)[0]
        if math.isfinite(self.look_ahead_s):
            per_step = per_step[:, : steps_within(context.time_axis, self.look_ahead_s)]
        return exponential_proximity(_least(per_step, self.steps), context.d_safe, self.gain)


@dataclass(frozen=True)
class FutureClearanceCost(_ProximityCost):
    """exp(gain (d_safe - f)), f the least distance [m] between the rollout and the
    obstacles' *predicted* positions at the same instants (Eq. 10, time-aligned).

    Each distance is taken less how far the prediction may be off (``inflation_sigmas``,
    ``growth``: :meth:`TickContext.widen_prediction`, as for ``predicted_collision``).
    """

    name = "future_clearance"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    inflation_sigmas: float = 0.0
    """Subtract this many standard deviations of each predicted position (``TickContext.predicted_sigma``:
    the covariance's worst direction) from each distance. 0 ignores the covariance; it has no effect with
    a predictor that gives none (all but ``kalman`` and ``kalman_batched``). A finite number >= 0."""
    growth: float = 0.0
    """Subtract ``min(growth * speed * t, growth_max_m)`` [m] from each distance at look-ahead time t,
    speed the obstacle's predicted speed: how far a prediction t seconds ahead may be off, as for
    ``predicted_collision``. 0 subtracts nothing; a finite number >= 0."""
    growth_max_m: float = 1.0
    """[m] The most that ``growth`` subtracts; a finite number >= 0."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_prediction_widening(self.inflation_sigmas, self.growth, self.growth_max_m)

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        per_step = context.nearest_obstacle(
            "predicted",
            measure=self.distance,
            inflation_sigmas=self.inflation_sigmas,
            growth=self.growth,
            growth_max_m=self.growth_max_m,
        )[0]
        return exponential_proximity(_least(per_step, self.steps), context.d_safe, self.gain)


@dataclass(frozen=True)
class RiskRule:
    """One row of the risk table: an obstacle whose bearing satisfies |theta| <= max_bearing_rad
    and whose distance d satisfies min_distance_dsafe * d_safe < d <= max_distance_dsafe * d_safe
    costs ``beta``."""

    max_bearing_rad: float
    """[rad] The largest |bearing| from the rollout's final heading that matches, inclusive; in [0, pi]."""
    beta: float
    """The penalty a matching obstacle adds; a finite number >= 0."""
    max_distance_dsafe: float = math.inf
    """The largest centre distance that matches, inclusive, in units of d_safe."""
    min_distance_dsafe: float = -math.inf
    """The distance, in units of d_safe, that a match must exceed; below ``max_distance_dsafe``."""

    def __post_init__(self) -> None:
        if not (0 <= self.max_bearing_rad <= math.pi):
            raise ValueError(f"max_bearing_rad must lie in [0, pi], found {self.max_bearing_rad!r}")
        if not (self.beta >= 0 and math.isfinite(self.beta)):
            raise ValueError(f"beta must be a finite number >= 0, found {self.beta!r}")
        if not self.min_distance_dsafe < self.max_distance_dsafe:
            raise ValueError(
                f"min_distance_dsafe ({self.min_distance_dsafe}) must be below "
                f"max_distance_dsafe ({self.max_distance_dsafe})"
            )


_PI12, _PI6 = math.pi / 12, math.pi / 6


def risk_table(table: str, betas: tuple[float, ...]) -> tuple[RiskRule, ...]:
    """The named rule tables, first match wins. ``betas`` = (beta1, ..., beta5).

    ``default``: navkit's reading of Eq. 11, the penalty rising as the obstacle nears
    the heading and the robot. ``paper_literal``: the rows exactly as printed.
    """
    b1, b2, b3, b4, b5 = betas
    if table == "default":
        return (
            RiskRule(_PI12, b5, max_distance_dsafe=1.0),
            RiskRule(_PI6, b4, max_distance_dsafe=1.0),
            RiskRule(_PI6, b3, max_distance_dsafe=2.0),
            RiskRule(_PI6, b2, max_distance_dsafe=3.0),
            RiskRule(_PI12, b1, min_distance_dsafe=3.0),
        )
    if table == "paper_literal":
        return (
            RiskRule(_PI12, b1, min_distance_dsafe=1.0),
            RiskRule(_PI12, b2, max_distance_dsafe=1.0),
            RiskRule(_PI6, b3, max_distance_dsafe=1.0),
            RiskRule(_PI6, b4, max_distance_dsafe=2.0),
            RiskRule(_PI6, b5, max_distance_dsafe=3.0),
        )
    raise ValueError(f"unknown risk table {table!r}")


@dataclass(frozen=True)
class RiskCost(CostTerm):
    """Sum over obstacles of a penalty by bearing and distance (Eq. 11).

    Bearing and centre distance are taken from the rollout's final pose to each obstacle's
    predicted position at that instant. The rules of the table are read in order, the
    first match wins, and an obstacle no rule matches costs 0.
    """

    name = "risk"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    span_floor = 1.0  # about one close obstacle straight ahead (beta4..beta5)
    table: Literal["default", "paper_literal", "custom"] = "default"
    """Which rule table: ``"default"`` is navkit's reading of Eq. 11, the penalty rising as the obstacle
    nears the heading and the robot; ``"paper_literal"`` has the rows exactly as printed; both take their
    penalties from ``betas``. ``"custom"`` takes its rows from ``rules``."""
    betas: tuple[float, ...] = (0.1, 0.2, 0.4, 0.8, 1.6)
    """The paper's beta1 to beta5, the penalties of the ``"default"`` and ``"paper_literal"`` tables: five
    finite numbers >= 0 (not read with ``"custom"``)."""
    rules: tuple[RiskRule, ...] = ()
    """The rows of a ``"custom"`` table, each a :class:`RiskRule`, first match wins; at least one with
    ``table = "custom"``, and only accepted with it."""

    def __post_init__(self) -> None:
        if self.table == "custom":
            if not self.rules:
                raise ValueError("table 'custom' needs at least one entry in 'rules'")
        else:
            if self.rules:
                raise ValueError(f"'rules' is only read with table = 'custom' (table is {self.table!r})")
            if len(self.betas) != 5 or any(not (b >= 0 and math.isfinite(b)) for b in self.betas):
                raise ValueError(f"betas must be five finite numbers >= 0, found {self.betas!r}")
        rules = self.rules if self.table == "custom" else risk_table(self.table, self.betas)
        object.__setattr__(
            self,
            "_rules",
            np.array(
                [(r.max_bearing_rad, r.min_distance_dsafe, r.max_distance_dsafe, r.beta) for r in rules], dtype=float
            ),
        )

    @property
    def active_rules(self) -> NDArray[np.float64]:
        """(R, 4) rows of max_bearing_rad, min_distance_dsafe, max_distance_dsafe, beta."""
        return self._rules  # type: ignore[attr-defined]

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        # Only the (candidate, obstacle) pairs that some rule may match are evaluated (the
        # others cost 0 exactly: context.final_matches); their penalties are put back in
        # place, so the sum over obstacles adds the same numbers in the same order.
        rules = self.active_rules
        d_safe = context.d_safe
        kk, nn, bearing, centre = context.final_matches(
            [(b, lo * d_safe, hi * d_safe) for b, lo, hi, _ in rules]
        )  # (P,)
        bearing = np.abs(bearing)
        distance = centre / d_safe  # in d_safe
        matched = np.zeros(bearing.shape)
        for max_b, min_d, max_d, beta in rules[::-1]:  # the last rule first, so the first match wins
            matched = np.where((bearing <= max_b) & (distance > min_d) & (distance <= max_d), beta, matched)
        shape = (context.candidates.shape[0], len(context.obstacles))
        if kk is None:  # every pair, row-major
            penalty = matched.reshape(shape)
        else:
            penalty = np.zeros(shape)
            penalty[kk, nn] = matched
        return penalty.sum(axis=1)


@dataclass(frozen=True)
class CountCost(CostTerm):
    """|left - right|: the imbalance of obstacles within ``cone_rad`` either side of the
    rollout's final heading (Eq. 12).

    Obstacles are taken at their predicted positions at the rollout's final instant; one
    straight ahead (bearing 0) counts on neither side."""

    name = "count"
    per_tick_checks = "light"  # passes navkit's conformance suite (tests/test_conformance.py)
    span_floor = 1.0  # one obstacle of imbalance
    cone_rad: float = math.pi / 9
    """[rad] The half-width of the counting cone either side of the rollout's final heading: an obstacle
    counts when its bearing lies strictly between 0 and this (left) or 0 and minus this (right). The
    paper's pi/9 (20 degrees) by default; in (0, pi]."""
    max_distance_m: float = math.inf
    """[m] Only obstacles within this centre distance of the rollout's final position count; inf, the
    default, counts every one (the paper's reading). A positive number."""

    def __post_init__(self) -> None:
        if not (0 < self.cone_rad <= math.pi):
            raise ValueError(f"cone_rad must lie in (0, pi], found {self.cone_rad!r}")
        if not self.max_distance_m > 0:
            raise ValueError(f"max_distance_m must be positive, found {self.max_distance_m!r}")

    def cost(self, context: TickContext) -> NDArray[np.float64]:
        # Only the (candidate, obstacle) pairs that may count are evaluated (context.final_matches).
        kk, nn, bearing, centre = context.final_matches([(self.cone_rad, -math.inf, self.max_distance_m)])  # (P,)
        near = centre <= self.max_distance_m
        k = context.candidates.shape[0]
        left = (bearing > 0) & (bearing < self.cone_rad) & near
        right = (bearing < 0) & (bearing > -self.cone_rad) & near
        if kk is None:  # every pair, row-major
            imbalance = left.reshape(k, -1).sum(axis=1) - right.reshape(k, -1).sum(axis=1)
        else:
            imbalance = np.bincount(kk[left], minlength=k) - np.bincount(kk[right], minlength=k)
        return np.abs(imbalance).astype(float)


@hookimpl
def register_cost_terms() -> list[type[CostTerm]]:
    return [HeadingCost, VelocityCost, GoalDistanceCost, ClearanceCost, FutureClearanceCost, RiskCost, CountCost]
