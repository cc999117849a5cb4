"""The records of one episode as the outputs hold them: the episode document, its CSV
columns and the contact cells, and the sentences that tell a contact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from navkit.sim.episode import EpisodeResult
from navkit.sim.scenario import Scenario

EPISODE_FIELDS = (
    "outcome",
    "arrival_time_s",
    "path_length_m",
    "min_clearance_m",
    "collisions",
    "collisions_at_fault",
    "collisions_at_rest",
    "collisions_robot_on_person",
    "collisions_person_on_robot",
    "time_near_s",
    "discomfort_frequency",
    "time_intimate_s",
    "time_personal_s",
    "mean_abs_angular_acceleration",
    "ticks",
    "braking_ticks",
    "fallback_ticks",
    "time_no_admissible_s",
    "time_stationary_s",
    "time_stationary_admissible_s",
    "left_arena_s",
)
"""The scalar fields of an episode, in the order of results.json and trials.csv; an episode
also carries ``contacts``, one record per contact (:data:`CONTACT_FIELDS`)."""

CONTACT_FIELDS = (
    "time_s",
    "obstacle_id",
    "robot_speed_m_s",
    "braking",
    "fallback",
    "ticks_without_admissible",
    "robot_closing_m_s",
    "obstacle_closing_m_s",
    "closed_by",
    "bearing_rad",
    "since_heading_change_s",
    "fault",
)
"""The keys of a contact record (docs/formats.md); ``fault`` is one of :data:`navkit.sim.contact.FAULTS`."""

RECENT_HEADING_CHANGE_S = 0.5
"""A contact follows a recent change of the obstacle's course if ``since_heading_change_s`` is at most this [s]."""


def contact_csv_columns() -> tuple[str, ...]:
    """trials.csv's columns for an episode's first contact: ``contact_`` and the contact field,
    the bearing in degrees (``contact_bearing_deg``)."""
    return tuple("contact_bearing_deg" if k == "bearing_rad" else f"contact_{k}" for k in CONTACT_FIELDS)


def first_contact_columns(contacts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The first contact's fields under their table columns (:func:`contact_csv_columns`),
    the bearing in degrees rounded to 6 decimals; every value None without a contact."""
    first = contacts[0] if contacts else None
    columns = {}
    for k, column in zip(CONTACT_FIELDS, contact_csv_columns(), strict=True):
        value = None if first is None else first[k]
        if k == "bearing_rad" and value is not None:
            value = round(math.degrees(value), 6)
        columns[column] = value
    return columns


def contact_csv_cells(contacts: Sequence[dict[str, Any]]) -> list[Any]:
    return ["" if value is None else value for value in first_contact_columns(contacts).values()]


def bearing_sector(bearing_rad: float) -> str:
    """``"front"`` for |bearing| <= 45 deg, ``"side"`` up to 135 deg, ``"rear"`` beyond."""
    b = abs(math.degrees(bearing_rad))
    return "front" if b <= 45.0 else "side" if b <= 135.0 else "rear"


def contact_sentence(contact: Mapping[str, Any]) -> str:
    """One contact record (docs/formats.md, ``contacts``) in words: when, with what, and how
    fast: ``"collision with obstacle 3 at 12.43 s (robot at 0.80 m/s, obstacle closing at
    1.02 m/s)"``."""

    def speed(value: float) -> str:
        return f"{0.0 if abs(value) < 0.005 else value:.2f} m/s"  # never "-0.00"

    what = "static geometry" if contact.get("obstacle_id") is None else f"obstacle {contact['obstacle_id']}"
    closing = (
        "" if contact.get("obstacle_id") is None else f", obstacle closing at {speed(contact['obstacle_closing_m_s'])}"
    )
    return f"collision with {what} at {contact['time_s']:.2f} s (robot at {speed(contact['robot_speed_m_s'])}{closing})"


def episode_document(
    scenario: Scenario, scenario_source: str, label: str, source: str, seed: int, result: EpisodeResult
) -> dict[str, Any]:
    """The reproducible part of one episode, for episode.json (sources as the user gave them,
    so that the file does not depend on where the checkout lies)."""
    return {
        "scenario": scenario.name,
        "scenario_source": str(scenario_source),
        "planner": label,
        "composition": source,
        "seed": seed,
        "sensors": [spec.label for spec in scenario.sensors],
        **result.metrics,
    }
