"""Summaries of trials and their intervals: means with percentile-bootstrap intervals,
Clopper-Pearson and Wilson intervals of rates, contact classes, and paired ratios between
two planners.

Which interval where (docs/formats.md, "Intervals"): a mean of positive quantities
(arrival times, arrival / T*) gets a 95% percentile bootstrap (:func:`bootstrap_interval`),
which lies within the values observed and so never below zero, where a t interval at n = 2
spans +-12.7 standard errors; a paired ratio is the geometric mean of the per-trial ratios,
with the same bootstrap; a rate keeps its exact intervals (:func:`clopper_pearson`,
:func:`wilson_interval`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from navkit.experiments.records import RECENT_HEADING_CHANGE_S, bearing_sector
from navkit.sim.contact import STATIONARY_BELOW_M_S, contact_fault

#: Resamples of every bootstrap interval, and the seed of their draws: the same values
#: always give the same interval.
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0
#: The fewest values a bootstrap interval is given for. A percentile bootstrap of fewer
#: covers well short of 95% (of two values, it is their range); fewer give null, which the
#: tables print as "n < 10".
BOOTSTRAP_MIN_VALUES = 10

#: What results.json and a sweep's summary.json say of their intervals.
INTERVALS = {
    "arrival": "95% percentile bootstrap of the mean (scipy.stats.bootstrap, 9999 resamples, seed 0); "
    "null with fewer than 10 values",
    "arrival_time_ratio": "geometric mean of the per-trial ratios; 95% percentile bootstrap of it (as arrival)",
    "rates": "ci95_collision_rate: exact (Clopper-Pearson); *_wilson: Wilson score",
}


def _geometric_mean(values: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    return np.exp(np.mean(np.log(values), axis=axis))


def bootstrap_interval(values: Sequence[float], statistic: Callable[..., Any] = np.mean) -> list[float] | None:
    """[low, high], the 95% percentile-bootstrap interval of ``statistic`` (vectorised over
    ``axis``) of ``values``, rounded to 6 decimals; None with fewer than
    :data:`BOOTSTRAP_MIN_VALUES` values.

    The percentile interval is made of values the statistic takes on resamples of the
    data, so for a mean or a geometric mean it lies within [min, max] of the values:
    never below zero for positive quantities. Deterministic: :data:`BOOTSTRAP_SEED`."""
    return _rounded(_bootstrap_bounds(values, statistic))


def _rounded(bounds: tuple[float, float] | None, scale: float = 1.0) -> list[float] | None:
    """``bounds`` times ``scale``, rounded to 6 decimals as every interval of a summary."""
    return None if bounds is None else [round(bounds[0] * scale, 6), round(bounds[1] * scale, 6)]


def _bootstrap_bounds(values: Sequence[float], statistic: Callable[..., Any] = np.mean) -> tuple[float, float] | None:
    """The unrounded ends of :func:`bootstrap_interval`."""
    if len(values) < BOOTSTRAP_MIN_VALUES:
        return None
    a = np.asarray(values, dtype=float)
    if np.all(a == a[0]):  # every resample is the data itself
        point = float(statistic(a, axis=-1))
        return point, point
    result = stats.bootstrap(
        (a,),
        statistic,
        n_resamples=BOOTSTRAP_RESAMPLES,
        confidence_level=0.95,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    low, high = result.confidence_interval
    return float(low), float(high)


def interval_text(interval: Sequence[float] | None, number: str = "{:.3f}") -> str:
    """An interval as printed: ``[low, high]`` with each end formatted by ``number``, or
    ``n < 10`` where there were too few values for one (:data:`BOOTSTRAP_MIN_VALUES`)."""
    if interval is None:
        return f"n < {BOOTSTRAP_MIN_VALUES}"
    return "[" + ", ".join(number.format(x) for x in interval) + "]"


def _mean_or_none(values: Sequence[float]) -> float | None:
    return round(float(np.mean(values)), 6) if values else None


def clopper_pearson(k: int, n: int) -> list[float]:
    """Exact (Clopper-Pearson) 95% confidence interval of a rate of k events in n trials."""
    low = 0.0 if k == 0 else float(stats.beta.ppf(0.025, k, n - k + 1))
    high = 1.0 if k == n else float(stats.beta.ppf(0.975, k + 1, n - k))
    return [round(low, 6), round(high, 6)]


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> list[float]:
    """Wilson score interval [low, high] of a rate of k events in n trials (n >= 1), 95% with
    the default z (the normal distribution's 97.5th percentile): with p = k / n,
    (p + z^2 / (2 n) -+ z sqrt(p (1 - p) / n + z^2 / (4 n^2))) / (1 + z^2 / n), rounded to 6
    decimals as :func:`clopper_pearson`."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: expected 0 <= k <= n and n >= 1, found k = {k}, n = {n}")
    p = k / n
    scale = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / scale
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / scale
    # Within [0, 1] exactly, but for the last bit at k = 0 or k = n (never a "-0.0").
    return [round(max(0.0, centre - half), 6), round(min(1.0, centre + half), 6)]


def fault_of(contact: Mapping[str, Any]) -> str:
    """A contact record's fault class: its ``fault``, or, for a record saved before navkit
    recorded one, :func:`navkit.sim.contact.contact_fault` of its recorded speeds (the same rule)."""
    fault = contact.get("fault")
    return fault if fault is not None else contact_fault(contact["robot_speed_m_s"], contact["robot_closing_m_s"])


def summarise_contacts(contacts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """How a set of contacts came about (the ``contacts`` block of a summary, docs/formats.md)."""
    runs = [c["ticks_without_admissible"] for c in contacts]
    sectors = [bearing_sector(c["bearing_rad"]) for c in contacts]
    return {
        "count": len(contacts),
        "at_standstill": sum(abs(c["robot_speed_m_s"]) < STATIONARY_BELOW_M_S for c in contacts),
        "braking": sum(bool(c["braking"]) for c in contacts),
        "under_fallback": sum(c["fallback"] != "" for c in contacts),
        "median_ticks_without_admissible": float(np.median(runs)) if runs else None,
        "closed_by": {who: sum(c["closed_by"] == who for c in contacts) for who in ("obstacle", "robot")},
        "bearing_sector": {sector: sectors.count(sector) for sector in ("front", "side", "rear")},
        "heading_change_within_0_5_s": sum(
            c["since_heading_change_s"] is not None and c["since_heading_change_s"] <= RECENT_HEADING_CHANGE_S
            for c in contacts
        ),
    }


def summarise(episodes: Sequence[dict[str, Any]], *, t_star_s: float | None = None) -> dict[str, Any]:
    """Rates of each outcome (the collision rate with its exact and its Wilson 95% interval),
    the rates of trials with a contact at fault and at rest (each contact's ``fault``) with
    their Wilson intervals, and the mean arrival time over successful trials with its 95%
    confidence interval (Student's t; null with fewer than two successes); with ``t_star_s``,
    the scenario's obstacle-free time T* [s] (:func:`navkit.sim.scenario.obstacle_free_time_s`),
    the mean over successful trials of arrival_time_s / T* with its Student's t interval
    (all three null without ``t_star_s``, the ratios null without a success or with T* = 0);
    the mean times with nothing admissible and stationary, and how every contact of the
    episodes came about. docs/formats.md defines each key."""
    n = len(episodes)
    arrivals = [e["arrival_time_s"] for e in episodes if e["outcome"] == "goal"]
    collided = sum(e["outcome"] == "collision" for e in episodes)
    at_fault = sum(any(fault_of(c) == "at_fault" for c in e["contacts"]) for e in episodes)
    at_rest = sum(any(fault_of(c) == "at_rest" for c in e["contacts"]) for e in episodes)
    over_t_star = [a / t_star_s for a in arrivals] if t_star_s else []
    arrival_bounds = _bootstrap_bounds(arrivals)
    return {
        "success_rate": round(sum(e["outcome"] == "goal" for e in episodes) / n, 6),
        "collision_rate": round(collided / n, 6),
        "ci95_collision_rate": clopper_pearson(collided, n),
        "ci95_collision_rate_wilson": wilson_interval(collided, n),
        "at_fault_rate": round(at_fault / n, 6),
        "ci95_at_fault_rate_wilson": wilson_interval(at_fault, n),
        "at_rest_rate": round(at_rest / n, 6),
        "ci95_at_rest_rate_wilson": wilson_interval(at_rest, n),
        "timeout_rate": round(sum(e["outcome"] == "timeout" for e in episodes) / n, 6),
        "collisions": sum(e["outcome"] == "collision" for e in episodes),
        "collisions_at_fault": at_fault,
        "collisions_at_rest": at_rest,
        "successes": len(arrivals),
        "mean_arrival_time_s": round(float(np.mean(arrivals)), 6) if arrivals else None,
        "ci95_arrival_time_s": _rounded(arrival_bounds),
        "t_star_s": None if t_star_s is None else round(t_star_s, 6),
        "mean_arrival_over_t_star": _mean_or_none(over_t_star),
        # The mean of arrival / T* is the mean arrival / T*, resample by resample: one bootstrap.
        "ci95_arrival_over_t_star": _rounded(arrival_bounds, 1.0 / t_star_s) if t_star_s else None,
        "mean_min_clearance_m": _mean_or_none(
            [e["min_clearance_m"] for e in episodes if e["min_clearance_m"] is not None]
        ),
        "mean_time_no_admissible_s": _mean_or_none([e["time_no_admissible_s"] for e in episodes]),
        "mean_time_stationary_s": _mean_or_none([e["time_stationary_s"] for e in episodes]),
        "mean_time_stationary_admissible_s": _mean_or_none([e["time_stationary_admissible_s"] for e in episodes]),
        # episodes recorded before navkit counted these have none: they are left out
        "mean_discomfort_frequency": _mean_or_none(
            [e["discomfort_frequency"] for e in episodes if e.get("discomfort_frequency") is not None]
        ),
        "mean_time_intimate_s": _mean_or_none([e["time_intimate_s"] for e in episodes if "time_intimate_s" in e]),
        "mean_time_personal_s": _mean_or_none([e["time_personal_s"] for e in episodes if "time_personal_s" in e]),
        "contacts": summarise_contacts([c for e in episodes for c in e["contacts"]]),
    }


def pair(a: Sequence[dict[str, Any]], b: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Paired statistics over the trials both planners finished: how many, each one's mean
    arrival time there, and the geometric mean of the per-trial ratios b / a with its 95%
    percentile-bootstrap interval (:func:`bootstrap_interval`). A geometric mean treats a
    trial twice as fast and one twice as slow alike, and its interval never goes below 0."""
    both = [
        (x["arrival_time_s"], y["arrival_time_s"])
        for x, y in zip(a, b, strict=True)
        if x["outcome"] == "goal" and y["outcome"] == "goal"
    ]
    ratios = [y / x for x, y in both if x > 0]
    return {
        "both_succeeded": len(both),
        "mean_arrival_time_s": [
            round(float(np.mean([x for x, _ in both])), 6),
            round(float(np.mean([y for _, y in both])), 6),
        ]
        if both
        else None,
        "arrival_time_ratio": round(float(_geometric_mean(np.asarray(ratios))), 6) if ratios else None,
        "ci95_arrival_time_ratio": bootstrap_interval(ratios, _geometric_mean),
        "only_first_collided": sum(
            x["outcome"] == "collision" and y["outcome"] != "collision" for x, y in zip(a, b, strict=True)
        ),
        "only_second_collided": sum(
            y["outcome"] == "collision" and x["outcome"] != "collision" for x, y in zip(a, b, strict=True)
        ),
    }
