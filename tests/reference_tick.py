"""The straightforward computation of a tick's nearest-obstacle distances, verdicts and
costs over full (K, H, N) and (K, N) arrays, as the built-ins did it before the blocked
pass and the pruning: the reference the fast paths are checked against, bit for bit."""

from __future__ import annotations

import math

import numpy as np

import navkit
from navkit.plugin.components import ConstraintResult
from navkit.testing import make_context


def random_context(
    rng: np.random.Generator,
    n: int,
    covariance: bool,
    spread_m: float = 4.0,
    controls: np.ndarray | None = None,
) -> navkit.TickContext:
    """A random tick: the robot in [-1, 1]^2 m at any heading, n obstacles within
    ``spread_m`` of it on each axis with velocities in [-1, 1] m/s, radii 0.1-0.4 m, a
    growing covariance if asked; the presets' 11 x 21 grid unless ``controls`` (K, H, 2)."""
    state = navkit.RobotState(
        *rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi), rng.uniform(0, 1.5), rng.uniform(-1, 1)
    )
    positions = state.position + rng.uniform(-spread_m, spread_m, (n, 2))
    velocities = rng.uniform(-1.0, 1.0, (n, 2))
    cov = None
    if covariance:
        spread = rng.uniform(0.0, 0.05, (n, 20))[..., None, None] * np.arange(1, 21)[None, :, None, None]
        cov = spread * np.array([[1.0, 0.3], [0.3, 0.7]])
    return make_context(
        state=state,
        obstacle_positions=positions,
        obstacle_velocities=velocities,
        obstacle_radii=rng.uniform(0.1, 0.4, n),
        covariance=cov,
        goal=(6.0, 1.0),
        controls=controls,
    )


def wide_controls(rng: np.random.Generator, k: int = 120, h: int = 20) -> np.ndarray:
    """(k, h, 2) random control sequences over the default limits' whole box: rollouts that
    fan out in every direction, so each step's box is large."""
    limits = navkit.RobotLimits()
    v = rng.uniform(limits.v_min, limits.v_max, (k, h))
    w = rng.uniform(-limits.omega_max, limits.omega_max, (k, h))
    return np.stack([v, w], axis=-1)


SETTINGS = [
    dict(positions="current"),
    dict(positions="current", measure="centre"),
    dict(positions="current", between_steps=True),
    dict(positions="predicted"),
    dict(positions="predicted", measure="centre"),
    dict(positions="predicted", between_steps=True),
    dict(positions="predicted", between_steps=True, growth=1.0, growth_max_m=1.0),
    dict(positions="predicted", between_steps=True, inflation_sigmas=2.0, growth=0.5, growth_max_m=0.7),
    dict(positions="predicted", measure="centre", inflation_sigmas=1.0),
]
"""Every argument set of TickContext.nearest_obstacle the built-ins use, and more."""


def full(
    context, positions, measure="surface", between_steps=False, inflation_sigmas=0.0, growth=0.0, growth_max_m=1.0
):
    if between_steps:
        d = context.sweep_distance_to_current if positions == "current" else context.sweep_distance_to_predicted
    elif positions == "current":
        d = context.distance_to_current if measure == "surface" else context.centre_distance_to_current
    else:
        d = context.distance_to_predicted if measure == "surface" else context.centre_distance_to_predicted
    if positions == "predicted":
        d = context.widen_prediction(d, inflation_sigmas, growth, growth_max_m)
    k, h, n = d.shape
    if not n:
        return np.full((k, h), np.inf), d
    return d.min(axis=2), d


def reference_first_contact(nearest, distance, margin_m, context) -> ConstraintResult:
    k = nearest.shape[0]
    touching = nearest <= margin_m
    admissible = ~touching.any(axis=1)
    first_step = np.argmax(touching, axis=1)
    time_s = np.where(admissible, np.nan, context.time_axis[first_step])
    obstacle_id = np.full(k, -1, dtype=np.int64)
    rejected = np.flatnonzero(~admissible)
    if rejected.size:
        obstacle_id[rejected] = context.obstacles.ids[np.argmin(distance[rejected, first_step[rejected], :], axis=1)]
    return ConstraintResult(admissible, time_s, obstacle_id)


def reference_risk(context, rules) -> np.ndarray:
    """(K,) the risk term's raw cost from the full (K, N) bearing and distance arrays."""
    bearing = np.abs(context.final_bearing_to_predicted)
    distance = context.final_centre_distance_to_predicted / context.d_safe
    if bearing.shape[1] == 0:
        return np.zeros(bearing.shape[0])
    max_b, min_d, max_d = (rules[:, i, None, None] for i in range(3))
    matches = (bearing[None] <= max_b) & (distance[None] > min_d) & (distance[None] <= max_d)
    return np.where(matches.any(axis=0), rules[np.argmax(matches, axis=0), 3], 0.0).sum(axis=1)


def reference_count(context, cone_rad: float, max_distance_m: float) -> np.ndarray:
    """(K,) the count term's raw cost from the full (K, N) arrays."""
    bearing = context.final_bearing_to_predicted
    near = context.final_centre_distance_to_predicted <= max_distance_m
    left = ((bearing > 0) & (bearing < cone_rad) & near).sum(axis=1)
    right = ((bearing < 0) & (bearing > -cone_rad) & near).sum(axis=1)
    return np.abs(left - right).astype(float)
