# A navground 0.7 experiment with navkit's enhanced DWA (Hahn 2025) on one agent, a
# two-wheel differential-drive robot, crossing navground's Cross scenario among four
# ORCA agents. Run it with navground's own command (navkit installed beside it):
#   navground_py run docs/navground/cross_enhanced.yaml
# or from Python, docs/navground/run_cross.py, which prints the table of docs/navground.md.
steps: 600
time_step: 0.1
runs: 10
record_pose: true
record_twist: true
record_collisions: true
record_safety_violation: true
record_efficacy: true
scenario:
  type: Cross
  side: 8
  target_margin: 0.5
  tolerance: 0.5
  groups:
    - number: 1
      type: thymio
      kinematics: {type: 2WDiff, wheel_axis: 0.1, max_speed: 1.0}
      behavior:
        type: Navkit           # navkit.adapters.navground.NavkitBehavior
        planner: enhanced      # any navkit preset or composition file
      state_estimation:
        type: NavkitBounded    # neighbours with their agents' unique ids, for navkit's tracks
        range: 5.0
      radius: 0.25
    - number: 4
      kinematics: {type: 2WDiff, wheel_axis: 0.1, max_speed: 1.0}
      behavior: {type: ORCA}
      state_estimation: {type: Bounded, range: 5.0}
      radius: 0.25
