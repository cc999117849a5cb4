"""Contact geometry, exact within a tick: the closest approach of two straight segments,
the first touch, the exit from the arena, the touch of the static geometry (shapely), and
the record and fault class of each contact.

Relative motion is linear within a tick, so the closest approach is exact, and a fast
crossing cannot pass through an obstacle between two ticks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray

from navkit.plugin.angles import wrap_angle
from navkit.sim.motion import ObstacleMotion, since_motion_change_s

STATIONARY_BELOW_M_S = 0.05
"""The robot counts as stationary while its speed |v| [m/s] is below this: ``time_stationary_s``
counts the ticks that start so, and a contact at a commanded speed below it is at standstill."""


def closest_approach(
    robot_start: NDArray[np.float64],
    robot_end: NDArray[np.float64],
    obstacle_start: NDArray[np.float64],
    obstacle_end: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least centre distance during one tick between the robot and each obstacle, both moving
    linearly: robot (2,) -> (2,), obstacles (M, 2) -> (M, 2). Returns the distances (M,) [m]
    and the fraction of the tick (M,) in [0, 1] at which each occurs."""
    d0 = robot_start - obstacle_start  # (M, 2)
    dd = (robot_end - robot_start) - (obstacle_end - obstacle_start)
    denom = np.einsum("ij,ij->i", dd, dd)
    s = np.where(denom > 0, -np.einsum("ij,ij->i", d0, dd) / np.where(denom > 0, denom, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    closest = d0 + s[:, None] * dd
    return np.hypot(closest[:, 0], closest[:, 1]), s


def first_contact_fraction(
    robot_start: NDArray[np.float64],
    robot_end: NDArray[np.float64],
    obstacle_start: NDArray[np.float64],
    obstacle_end: NDArray[np.float64],
    contact_m: float,
) -> float:
    """The first fraction of a tick in [0, 1] at which the centre distance of the robot and one
    obstacle, both moving linearly (all (2,)), drops to ``contact_m`` [m] (the sum of the radii):
    the smaller root of |d0 + s dd|^2 = contact_m^2. 0 if they already overlap at the tick's
    start; the closest approach's fraction if they never come that close."""
    r0, r1 = np.asarray(robot_start, dtype=float), np.asarray(robot_end, dtype=float)
    o0, o1 = np.asarray(obstacle_start, dtype=float), np.asarray(obstacle_end, dtype=float)
    d0, dd = r0 - o0, (r1 - r0) - (o1 - o0)
    c = float(d0 @ d0) - contact_m**2
    if c <= 0:
        return 0.0
    a, b = float(dd @ dd), float(d0 @ dd)
    disc = b * b - a * c
    if a == 0 or b >= 0 or disc < 0:
        return float(closest_approach(r0, r1, o0[None], o1[None])[1][0])
    # The smaller root (-b - sqrt(disc)) / a, written as c / (-b + sqrt(disc)) (no cancellation; b < 0).
    return min(1.0, c / (-b + math.sqrt(disc)))


def arena_exit_fraction(
    start: NDArray[np.float64], end: NDArray[np.float64], low: NDArray[np.float64], high: NDArray[np.float64]
) -> float | None:
    """The first fraction of a tick in [0, 1] at which the robot's centre, moving straight
    from ``start`` (2,) inside the rectangle [low, high] (each (2,) x, y [m]) to ``end`` (2,),
    reaches the side it leaves by; None if ``end`` lies inside too (a rectangle is convex,
    so the segment stays inside)."""
    below, above = end < low, end > high
    if not (below.any() or above.any()):
        return None
    step = end - start
    # Per axis, the fraction at which the centre crosses the side it is heading out of.
    fractions = np.concatenate([(low - start)[below] / step[below], (high - start)[above] / step[above]])
    return float(np.clip(fractions.min(), 0.0, 1.0))


def _static_contact_fraction(
    start: NDArray[np.float64], end: NDArray[np.float64], radius_m: float, geometry: Any
) -> float:
    """The first fraction of a tick at which the robot, moving start -> end, comes within
    ``radius_m`` of the static geometry: the first of 65 evenly spaced fractions (and the swept
    segment's closest point) inside, refined by bisection against the one before it."""

    def inside(s: float) -> bool:
        return float(shapely.distance(shapely.Point(start + s * (end - start)), geometry)) < radius_m

    if inside(0.0) or not np.any(end != start):
        return 0.0
    swept = shapely.LineString([start, end])
    closest = shapely.get_coordinates(shapely.shortest_line(swept, geometry))[0]
    s_min = float(shapely.line_locate_point(swept, shapely.Point(closest), normalized=True))
    grid = np.array(sorted({*np.linspace(0.0, 1.0, 65).tolist(), s_min}))
    points = shapely.points(start[None, :] + grid[:, None] * (end - start)[None, :])
    hits = np.flatnonzero(shapely.distance(points, geometry) < radius_m)
    if not hits.size:
        return s_min
    lo, hi = float(grid[hits[0] - 1]), float(grid[hits[0]])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if inside(mid) else (mid, hi)
    return hi


def trailing_run(flags: Sequence[bool]) -> int:
    """How many entries at the end of ``flags`` are true in a row (0 if the last is false)."""
    run = 0
    for flag in reversed(flags):
        if not flag:
            break
        run += 1
    return run


FAULT_CLOSING_ABOVE_M_S = 0.1
"""A moving robot drove into what it touched when its closing speed at contact,
``robot_closing_m_s`` [m/s], exceeds this (:func:`contact_fault`). 0.1 m/s separates a robot
that drives into an obstacle from one that is merely not moving away from it (a closing
speed near 0: side-on or from behind)."""

FAULTS = ("at_rest", "at_fault", "not_closing")
"""The fault classes of a contact (:func:`contact_fault`), in the order its rule tries them."""


def contact_fault(robot_speed_m_s: float, robot_closing_m_s: float) -> str:
    """The fault class of a contact (one of :data:`FAULTS`), from the commanded speed of the
    contact tick ``robot_speed_m_s`` [m/s] and the robot's velocity towards what it touched at
    the contact ``robot_closing_m_s`` [m/s] (the contact record's fields, docs/formats.md):

    - ``"at_rest"`` if |robot_speed_m_s| < :data:`STATIONARY_BELOW_M_S`: the robot stood and
      was hit (rammed at rest; passive safety holds);
    - else ``"at_fault"`` if robot_closing_m_s > :data:`FAULT_CLOSING_ABOVE_M_S`: the robot drove
      into the obstacle (or into static geometry);
    - else ``"not_closing"``: the robot was moving, but not into the obstacle (hit side-on or
      from behind)."""
    if abs(robot_speed_m_s) < STATIONARY_BELOW_M_S:
        return "at_rest"
    if robot_closing_m_s > FAULT_CLOSING_ABOVE_M_S:
        return "at_fault"
    return "not_closing"


def contact_record(
    *,
    now: float,
    dt: float,
    tick: int,
    theta: float,
    v: float,
    start: NDArray[np.float64],
    end: NDArray[np.float64],
    radius_m: float,
    motion: ObstacleMotion,
    obstacle: int | None,
    geometry: Any,
    decision: Any,
    ticks_without_admissible: int,
) -> dict[str, Any]:
    """The record of a contact that began during tick ``tick``: with obstacle row ``obstacle``,
    or with the static geometry if None (see docs/formats.md, ``contacts``).
    ticks_without_admissible: the run of ticks with nothing admissible ending with this one
    (:func:`trailing_run` of the episode's flags so far). Its ``fault`` is :func:`contact_fault`
    of the record's own (rounded) speed and closing speed, so the record reclassifies to itself."""
    if obstacle is not None:
        p0, p1 = motion.positions[obstacle, tick], motion.positions[obstacle, tick + 1]
        s = first_contact_fraction(start, end, p0, p1, radius_m + float(motion.radii[obstacle]))
        time_s = now + s * dt
        towards = (p0 + s * (p1 - p0)) - (start + s * (end - start))  # robot -> obstacle
        velocity = (p1 - p0) / dt
        obstacle_id: int | None = int(motion.ids[obstacle])
        since = since_motion_change_s(motion, obstacle, tick, time_s)
    else:
        s = _static_contact_fraction(start, end, radius_m, geometry)
        time_s = now + s * dt
        here = start + s * (end - start)
        nearest = shapely.get_coordinates(shapely.shortest_line(shapely.Point(here), geometry))[-1]
        towards = nearest - here
        velocity = np.zeros(2)
        obstacle_id, since = None, None
    heading = np.array([math.cos(theta), math.sin(theta)])
    length = float(np.hypot(*towards))
    unit = towards / length if length > 0 else heading
    robot_closing = float(v * heading @ unit)
    obstacle_closing = float(-(velocity @ unit))
    bearing = float(wrap_angle(math.atan2(unit[1], unit[0]) - theta))
    record = {
        "time_s": round(time_s, 9),
        "obstacle_id": obstacle_id,
        "robot_speed_m_s": round(float(v), 9),
        "braking": bool(decision.braking),
        "fallback": str(decision.fallback),
        "ticks_without_admissible": int(ticks_without_admissible),
        "robot_closing_m_s": round(robot_closing, 9),
        "obstacle_closing_m_s": round(obstacle_closing, 9),
        "closed_by": "robot" if robot_closing > obstacle_closing else "obstacle",
        "bearing_rad": round(bearing, 9),
        "since_heading_change_s": None if since is None else round(since, 9),
    }
    record["fault"] = contact_fault(record["robot_speed_m_s"], record["robot_closing_m_s"])
    return record


def tick_clearance(
    start: NDArray[np.float64],
    end: NDArray[np.float64],
    obstacles_now: NDArray[np.float64],
    obstacles_next: NDArray[np.float64],
    obstacle_radii: NDArray[np.float64],
    radius_m: float,
    geometry: Any,
    moving: bool,
) -> tuple[float, int, float]:
    """How near the robot, a disc of ``radius_m`` [m] moving from ``start`` to ``end`` (2,)
    [m] over a tick, comes to anything, continuously over the tick: (nearest_obstacle_m,
    closest_row, nearest_static_m), the least surface distance [m] to the obstacles moving
    from ``obstacles_now`` to ``obstacles_next`` (M, 2) [m] (NaN rows, absent at either
    end, left out), the row of the one it belongs to (-1 with none), and the least surface
    distance [m] to the static ``geometry`` (shapely, prepared; None: none). +inf where
    there is nothing to measure. moving: whether the robot moves at all this tick (a robot
    at rest is measured as a point, not as a segment of no length)."""
    nearest_obstacle = nearest_static = math.inf
    closest_row = -1
    both = np.isfinite(obstacles_now[:, 0]) & np.isfinite(obstacles_next[:, 0])
    if both.any():
        distance, _ = closest_approach(start, end, obstacles_now[both], obstacles_next[both])
        surface = distance - radius_m - obstacle_radii[both]
        closest = int(np.argmin(surface))
        nearest_obstacle = float(surface[closest])
        closest_row = int(np.flatnonzero(both)[closest])
    if geometry is not None:
        swept = shapely.LineString([start, end]) if moving else shapely.Point(start)
        nearest_static = float(shapely.distance(swept, geometry)) - radius_m
    return nearest_obstacle, closest_row, nearest_static


def goal_fraction(
    start: NDArray[np.float64], end: NDArray[np.float64], goal: NDArray[np.float64], tolerance_m: float
) -> float | None:
    """The fraction s in [0, 1] of the segment from ``start`` to ``end`` (2,) [m] at which
    it passes nearest to ``goal`` (2,) [m], if that is within ``tolerance_m`` [m]; None if
    the segment never comes that near."""
    seg = end - start
    length2 = float(np.dot(seg, seg))
    s = float(np.clip(np.dot(goal - start, seg) / length2, 0.0, 1.0)) if length2 > 0 else 0.0
    if np.hypot(*(start + s * seg - goal)) <= tolerance_m:
        return s
    return None
