world:
  height: 10
  width: 10
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'stop'
  control_mode: 'auto'

robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.2}
    state: [1, 1, 0]
    goal: [9, 9, 0]
    vel_max: [1.0, 1.0]
    vel_min: [0.0, -1.0]
    acce: [1.5, 3.0]

obstacle:
  - number: 4
    distribution: {name: 'manual'}
    kinematics: {name: 'omni'}
    shape:
      - {name: 'circle', radius: 0.2}
    behavior: {name: 'rvo', wander: True, range: [0, 0, 10, 10], vxmax: 0.8, vymax: 0.8, factor: 1.0}
    vel_max: [0.8, 0.8]
    vel_min: [-0.8, -0.8]
    state:
      - [5, 3, 0]
      - [3, 5, 0]
      - [6, 6, 0]
      - [7, 4, 0]
