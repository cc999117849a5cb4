"""What an episode counts as it runs, and the metrics it reports (docs/formats.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from navkit.sim.contact import STATIONARY_BELOW_M_S
from navkit.sim.trace import ExactSum

#: [m] A tick whose least surface distance to a moving obstacle is below this is a tick of
#: discomfort: CrowdNav's ``discomfort_dist`` (Chen et al. 2019, env.config).
DISCOMFORT_M = 0.2
#: [m] Hall's proxemic zones, as SEAN 2.0 and HuNavSim name them: a person whose disc is
#: nearer the robot's than INTIMATE_M (surface to surface) is in its intimate zone, nearer
#: than PERSONAL_M (and not nearer than INTIMATE_M) in its personal zone. Surface distances,
#: not centre distances: with people of 0.3 m and a robot of 0.3 m, a centre distance below
#: 0.45 m is already a collision, and the intimate zone would never be entered.
INTIMATE_M, PERSONAL_M = 0.45, 1.2


@dataclass
class EpisodeMetrics:
    """The counters of one episode, tick by tick, with a control period of ``dt_s`` [s].

    Each tick the episode calls :meth:`decided` (what the planner decided), :meth:`cleared`
    (how near the robot came to anything), :meth:`touched` for a new contact, and
    :meth:`moved` (the command it followed); :meth:`as_dict` is the metrics of the
    episode's result, in the order docs/formats.md lists them.
    """

    dt_s: float
    outcome: str = "timeout"
    arrival_time_s: float | None = None
    path_length_m: float = 0.0
    min_clearance_m: float = math.inf
    time_near_s: float = 0.0
    collisions: int = 0
    ticks: int = 0
    braking_ticks: int = 0
    fallback_ticks: int = 0
    no_admissible_ticks: int = 0
    no_admissible_run: int = 0
    """Consecutive ticks with nothing admissible, ending with the latest."""
    stationary_ticks: int = 0
    stationary_admissible_ticks: int = 0
    discomfort_ticks: int = 0
    intimate_ticks: int = 0
    personal_ticks: int = 0
    contacts: list[dict[str, Any]] = field(default_factory=list)
    left_arena_s: float | None = None
    in_contact: bool = False
    omega_before: float = 0.0
    """[rad/s] The turn rate of the tick before (the robot starts at rest)."""
    angular_acceleration: ExactSum = field(default_factory=ExactSum)
    """The sum of |omega_k - omega_{k-1}| / dt, correctly rounded. (The mean of the whole
    list by numpy sums pairwise; the two can differ in the last bit, 1e-16 relative, far
    below the 9 decimals the metric keeps; see docs/memory.md.)"""

    def decided(self, braking: bool, fallback: str, n_admissible: int, speed_m_s: float) -> None:
        """A tick's decision: braking or not, its fallback ("" for none), how many candidates
        were admissible, with the robot at ``speed_m_s`` [m/s] when it planned."""
        self.braking_ticks += braking
        self.fallback_ticks += fallback != ""
        self.no_admissible_ticks += n_admissible == 0
        self.no_admissible_run = self.no_admissible_run + 1 if n_admissible == 0 else 0
        self.stationary_ticks += abs(speed_m_s) < STATIONARY_BELOW_M_S
        self.stationary_admissible_ticks += abs(speed_m_s) < STATIONARY_BELOW_M_S and n_admissible > 0

    def cleared(self, nearest_m: float, d_safe_m: float) -> bool:
        """The least surface distance [m] of the tick, to anything; whether the robot touched
        something that it was not touching the tick before (a new contact)."""
        self.min_clearance_m = min(self.min_clearance_m, nearest_m)
        if nearest_m < d_safe_m:
            self.time_near_s += self.dt_s
        touching = nearest_m < 0
        new = touching and not self.in_contact
        self.in_contact = touching
        return new

    def near_people(self, nearest_surface_m: float, nearest_at_start_m: float) -> None:
        """The tick's least surface distance to a moving obstacle over the tick [m], and the
        least surface distance to one at the tick's start [m] (inf when there is none): a
        tick of discomfort (:data:`DISCOMFORT_M`), and of an obstacle in the intimate or the
        personal zone (:data:`INTIMATE_M`, :data:`PERSONAL_M`)."""
        self.discomfort_ticks += nearest_surface_m < DISCOMFORT_M
        self.intimate_ticks += nearest_at_start_m < INTIMATE_M
        self.personal_ticks += INTIMATE_M <= nearest_at_start_m < PERSONAL_M

    def touched(self, contact: dict[str, Any]) -> None:
        """A new contact and its record (:func:`navkit.sim.contact.contact_record`)."""
        self.collisions += 1
        self.contacts.append(contact)

    def moved(self, v: float, omega: float) -> None:
        """The command [m/s, rad/s] the robot followed through the tick."""
        self.path_length_m += abs(v) * self.dt_s
        self.ticks += 1
        self.angular_acceleration.add(abs(omega - self.omega_before) / self.dt_s)
        self.omega_before = omega

    def as_dict(self) -> dict[str, Any]:
        """The episode's metrics (docs/formats.md, "Episode metrics"), rounded to 9 decimals."""
        dt, ticks = self.dt_s, self.ticks
        return {
            "outcome": self.outcome,
            "arrival_time_s": self.arrival_time_s,
            "path_length_m": round(self.path_length_m, 9),
            "min_clearance_m": None if math.isinf(self.min_clearance_m) else round(self.min_clearance_m, 9),
            "time_near_s": round(self.time_near_s, 9),
            "discomfort_frequency": round(int(self.discomfort_ticks) / ticks if ticks else 0.0, 9),
            "time_intimate_s": round(int(self.intimate_ticks) * dt, 9),
            "time_personal_s": round(int(self.personal_ticks) * dt, 9),
            "collisions": self.collisions,
            "collisions_at_fault": sum(contact["fault"] == "at_fault" for contact in self.contacts),
            "collisions_at_rest": sum(contact["fault"] == "at_rest" for contact in self.contacts),
            "collisions_robot_on_person": sum(contact["closed_by"] == "robot" for contact in self.contacts),
            "collisions_person_on_robot": sum(contact["closed_by"] == "obstacle" for contact in self.contacts),
            "mean_abs_angular_acceleration": round(self.angular_acceleration.value() / ticks if ticks else 0.0, 9),
            "ticks": ticks,
            "braking_ticks": int(self.braking_ticks),
            "fallback_ticks": int(self.fallback_ticks),
            "time_no_admissible_s": round(self.no_admissible_ticks * dt, 9),
            "time_stationary_s": round(int(self.stationary_ticks) * dt, 9),
            "time_stationary_admissible_s": round(int(self.stationary_admissible_ticks) * dt, 9),
            "contacts": self.contacts,
            "left_arena_s": self.left_arena_s,
        }
