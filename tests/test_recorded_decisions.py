"""The shipped compositions decide exactly as they did before trajectory generators
became plugins: 420 random ticks replayed against decisions recorded from the code at
commit 96e266d (tests/recorded/record_decisions.py says how they were drawn), but for 11
escape decisions (conventional ticks 18 and 25, conventional_map 67, 85 and 104,
enhanced_safe 240, 247, 251, 266, 272 and 287), re-recorded when the escape fallback began
to rank candidates by their first contact with the unwidened prediction before the
constraints' violation times (docs/paper-notes.md, "When nothing is admissible"): every
other decision, those 11 ticks' fallbacks and every decision of enhanced, enhanced_map and
the two files are as first recorded."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent / "recorded"
sys.path.insert(0, str(HERE))
import record_decisions  # noqa: E402

RECORDED = json.loads((HERE / "decisions.json").read_text())["decisions"]
TICKS = record_decisions.random_ticks(record_decisions.TICKS_PER_COMPOSITION * len(record_decisions.COMPOSITIONS))
BY_NAME = {Path(c).stem: c for c in record_decisions.COMPOSITIONS}


def test_the_recording_covers_every_fallback_and_composition() -> None:
    assert len(RECORDED) == 420
    assert {r["composition"] for r in RECORDED} == set(BY_NAME)
    assert {r["fallback"] for r in RECORDED} == {"", "escape", "brake"}


@pytest.mark.parametrize("composition", sorted(BY_NAME))
def test_decisions_are_those_recorded_before_trajectory_generators(composition: str) -> None:
    rows = [r for r in RECORDED if r["composition"] == composition]
    differing = []
    for row in rows:
        now = record_decisions.decide(BY_NAME[composition], TICKS[row["tick"]])
        expected = {k: row[k] for k in now}
        if now != expected:
            differing.append((row["tick"], expected, now))
    assert not differing, f"{len(differing)} of {len(rows)} decisions differ, first: {differing[0]}"
