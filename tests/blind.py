"""BLIND, the composition of the tests that must not depend on what a planner chooses: no
constraints, heading and speed costs only, the static predictor. With the goal straight
ahead it drives straight at the largest speed the window allows, every candidate
admissible: from rest 0.15 (k + 1) m/s on tick k, 1.5 m/s from tick 9 on (with the default
limits and a 0.1 s period). Used by tests/test_simulation.py, tests/test_fault_metrics.py and tests/test_diagnosis.py.
"""

TEMPLATE = """\
[trajectories]
name = "dwa_grid"
horizon_s = 2.0
step_s = 0.1
linear_samples = 11
angular_samples = 21

[predictor]
name = "static"

[selector]
name = "dwa"
normalisation = "minmax"
{fallback}
{constraints}
[[cost_terms]]
name = "heading"
weight = 0.5

[[cost_terms]]
name = "velocity"
weight = 0.5
"""


def blind(fallback: str = "", constraints: str = "") -> str:
    """BLIND with a line added to its ``[planner]`` (``fallback = "brake"``) and constraint
    tables before its cost terms (the WARY compositions of tests/test_diagnosis.py)."""
    return TEMPLATE.format(fallback=fallback, constraints=constraints)


BLIND = blind()
