# pernav's `paper` room (params/worlds/paper.yaml) for IR-SIM: the same 6 m × 6 m walls and
# 12 obstacles, a TurtleBot3-sized differential-drive robot (radius 0.105 m) with pernav's
# default lidar (360 beams over 2π, 0.12–3.5 m), one step per 0.25 s control period.
world:
  height: 6
  width: 6
  offset: [-3, -3]
  step_time: 0.25
  sample_time: 0.25
  collision_mode: stop
robot:
  - kinematics: {name: diff}
    shape: {name: circle, radius: 0.105}
    state: [-2.2, -1.0, 0]
    goal: [2.2, 1.0, 0]
    vel_max: [0.22, 2.84]
    sensors:
      - type: lidar2d
        range_min: 0.12
        range_max: 3.5
        angle_range: 6.283185307179586
        number: 360
obstacle:
  - shape: {name: linestring, vertices: [[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0], [-3.0, -3.0]]}
    state: [0, 0, 0]
  - shape: {name: linestring, vertices: [[0.0, 3.0], [0.0, 1.6]]}
    state: [0, 0, 0]
  - shape: {name: linestring, vertices: [[0.0, -3.0], [0.0, -1.6]]}
    state: [0, 0, 0]
  - shape: {name: rectangle, length: 0.6, width: 0.6}
    state: [-1.8, 1.8, 0]
  - shape: {name: rectangle, length: 0.8, width: 0.4}
    state: [1.8, -1.8, 0.4]
  - shape: {name: rectangle, length: 0.3, width: 1.4}
    state: [-1.2, -0.3, 0]
  - shape: {name: rectangle, length: 1.2, width: 0.3}
    state: [1.3, 0.5, -0.3]
  - shape: {name: circle, radius: 0.35}
    state: [-2.1, -1.9, 0]
  - shape: {name: circle, radius: 0.3}
    state: [0.6, -0.6, 0]
  - shape: {name: circle, radius: 0.4}
    state: [2.1, 2.0, 0]
  - shape: {name: circle, radius: 0.25}
    state: [-0.6, 1.0, 0]
  - shape: {name: polygon, vertices: [[0.9, 2.3], [1.5, 2.0], [1.1, 1.5]]}
    state: [0, 0, 0]
  - shape: {name: polygon, vertices: [[-2.5, 0.2], [-1.9, 0.4], [-2.0, 1.0], [-2.6, 0.8]]}
    state: [0, 0, 0]
  - shape: {name: polygon, vertices: [[-0.4, -2.0], [0.0, -1.2], [-0.9, -1.4]]}
    state: [0, 0, 0]
  - shape: {name: rectangle, length: 0.3, width: 0.9}
    state: [2.2, -0.4, 0]
