"""Record the decisions of navkit's shipped compositions on random ticks.

Run once, on the code before trajectory generators became plugins (commit 96e266d), to
write ``decisions.json``; ``tests/test_recorded_decisions.py`` replays the same ticks on
today's code and requires every decision to be identical. 11 escape decisions were
re-recorded since, when the escape fallback's ranking changed (the test's docstring names
them). The ticks are drawn from
``numpy.random.default_rng(2026)``: robot anywhere in a 10 m square at any heading, speed
and turn rate; a goal 2-10 m away; 0-14 obstacles within 5 m moving at up to 1.3 m/s,
observed twice, 0.1 s apart (so the linear predictor has a velocity); and, for the
compositions with a static map, two boxes near the robot.

    python tests/recorded/record_decisions.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely

HERE = Path(__file__).parent
ROOT = HERE.parent.parent
COMPOSITIONS = [
    "conventional",
    "conventional_map",
    "enhanced",
    "enhanced_map",
    "enhanced_safe",
    str(ROOT / "docs/reproduction/conventional_full_box.toml"),
    str(ROOT / "docs/reproduction/enhanced_brake.toml"),
]
TICKS_PER_COMPOSITION = 60


def random_ticks(count: int, seed: int = 2026) -> list[dict]:
    rng = np.random.default_rng(seed)
    ticks = []
    for _ in range(count):
        x, y = rng.uniform(-5, 5, 2)
        theta = rng.uniform(-np.pi, np.pi)
        v = rng.uniform(0.0, 1.5)
        omega = rng.uniform(-1.0, 1.0)
        distance, bearing = rng.uniform(2, 10), rng.uniform(-np.pi, np.pi)
        goal = [x + distance * np.cos(bearing), y + distance * np.sin(bearing)]
        n = int(rng.integers(0, 15))
        rho, phi = rng.uniform(0.4, 5.0, n), rng.uniform(-np.pi, np.pi, n)
        positions = np.column_stack([x + rho * np.cos(phi), y + rho * np.sin(phi)])
        speed, course = rng.uniform(0, 1.3, n), rng.uniform(-np.pi, np.pi, n)
        velocity = np.column_stack([speed * np.cos(course), speed * np.sin(course)])
        radii = rng.uniform(0.1, 0.4, n)
        boxes = []
        for _ in range(2):
            cx, cy = x + rng.uniform(-3, 3), y + rng.uniform(-3, 3)
            w, h = rng.uniform(0.2, 1.0, 2)
            boxes.append([cx - w, cy - h, cx + w, cy + h])
        ticks.append(
            {
                "state": [x, y, theta, v, omega],
                "goal": goal,
                "before": (positions - 0.1 * velocity).tolist(),
                "now": positions.tolist(),
                "radii": radii.tolist(),
                "boxes": boxes,
            }
        )
    return ticks


def decide(composition: str, tick: dict) -> dict:
    import navkit

    geometry = shapely.union_all([shapely.box(*b) for b in tick["boxes"]]) if composition.endswith("_map") else None
    planner = navkit.build_local_planner(composition, static_geometry=geometry)
    state = navkit.RobotState(*tick["state"])
    ids = list(range(len(tick["radii"])))
    planner.plan(state, tick["goal"], navkit.observations(np.reshape(tick["before"], (-1, 2)), tick["radii"], 0.0, ids))
    decision = planner.plan(
        state, tick["goal"], navkit.observations(np.reshape(tick["now"], (-1, 2)), tick["radii"], 0.1, ids)
    )
    return {
        "command": [float(c) for c in decision.command],
        "index": int(decision.index),
        "braking": bool(decision.braking),
        "fallback": decision.explanation.fallback,
        "candidates": int(decision.explanation.candidates.shape[0]),
    }


def main() -> None:
    records = []
    ticks = random_ticks(TICKS_PER_COMPOSITION * len(COMPOSITIONS))
    for c, composition in enumerate(COMPOSITIONS):
        name = Path(composition).stem
        for i in range(c * TICKS_PER_COMPOSITION, (c + 1) * TICKS_PER_COMPOSITION):
            records.append({"composition": name, "tick": i, **decide(composition, ticks[i])})
    (HERE / "decisions.json").write_text(json.dumps({"recorded_at": "96e266d", "decisions": records}, indent=1) + "\n")
    print(f"{len(records)} decisions recorded")


if __name__ == "__main__":
    main()
