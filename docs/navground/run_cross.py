"""Run docs/navground/cross_enhanced.yaml with navground and print, per behaviour of the
robot agent (navkit's enhanced and conventional, navground's HL and ORCA), its collisions
and its efficacy over the runs: the table of docs/navground.md.

usage: python docs/navground/run_cross.py   (needs navkit[navground])
The runs use navground's seeds 0-9 (its experiment's own default seeds); nothing here
was tuned on them.
"""

from pathlib import Path

import navground.sim as sim
import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
BEHAVIORS = {
    "navkit enhanced": {"type": "Navkit", "planner": "enhanced"},
    "navkit conventional": {"type": "Navkit", "planner": "conventional"},
    "navground HL": {"type": "HL"},
    "navground ORCA": {"type": "ORCA"},
}


def main() -> None:
    sim.load_plugins()
    base = yaml.safe_load((HERE / "cross_enhanced.yaml").read_text())
    print("| robot agent's behaviour | runs | runs with a collision of the robot | mean efficacy | mean path [m] |")
    print("| --- | --- | --- | --- | --- |")
    for label, behavior in BEHAVIORS.items():
        spec = dict(base)
        spec["scenario"] = dict(base["scenario"])
        spec["scenario"]["groups"] = [dict(g) for g in base["scenario"]["groups"]]
        spec["scenario"]["groups"][0]["behavior"] = behavior
        if behavior["type"] != "Navkit":
            spec["scenario"]["groups"][0]["state_estimation"] = {"type": "Bounded", "range": 5.0}
        experiment = sim.load_experiment(yaml.safe_dump(spec))
        experiment.run()
        collided, efficacy, path = 0, [], []
        for run in experiment.runs.values():
            collisions = np.asarray(run.collisions) if run.collisions is not None else np.zeros((0, 3))
            collided += bool(len(collisions) and ((collisions[:, 1] == 0) | (collisions[:, 2] == 0)).any())
            efficacy.append(float(np.mean(np.asarray(run.efficacy)[:, 0])))
            poses = np.asarray(run.poses)
            path.append(float(np.hypot(*np.diff(poses[:, 0, :2], axis=0).T).sum()))
        runs = len(experiment.runs)
        print(f"| {label} | {runs} | {collided} | {np.mean(efficacy):.3f} | {np.mean(path):.1f} |")


if __name__ == "__main__":
    main()
