# A cluttered 6 m × 6 m room in the spirit of the paper's Fig. 2: 12 obstacles of mixed
# shapes, with passages down to about 0.45 m (twice the robot's diameter).
name: paper
bounds: {min: [-3.0, -3.0], max: [3.0, 3.0]}
walls:
  - polyline: [[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0], [-3.0, -3.0]]
  # Two wall stubs that make narrow doorways between the west and east halves.
  - segment: [[0.0, 3.0], [0.0, 1.6]]
  - segment: [[0.0, -3.0], [0.0, -1.6]]
obstacles:
  - box: {center: [-1.8, 1.8], size: [0.6, 0.6]}
  - box: {center: [1.8, -1.8], size: [0.8, 0.4], yaw: 0.4}
  - box: {center: [-1.2, -0.3], size: [0.3, 1.4]}
  - box: {center: [1.3, 0.5], size: [1.2, 0.3], yaw: -0.3}
  - circle: {center: [-2.1, -1.9], radius: 0.35}
  - circle: {center: [0.6, -0.6], radius: 0.3}
  - circle: {center: [2.1, 2.0], radius: 0.4}
  - circle: {center: [-0.6, 1.0], radius: 0.25}
  - polygon: {points: [[0.9, 2.3], [1.5, 2.0], [1.1, 1.5]]}
  - polygon: {points: [[-2.5, 0.2], [-1.9, 0.4], [-2.0, 1.0], [-2.6, 0.8]]}
  - polygon: {points: [[-0.4, -2.0], [0.0, -1.2], [-0.9, -1.4]]}
  - box: {center: [2.2, -0.4], size: [0.3, 0.9]}
episode: {min_separation: 2.0, clearance: 0.1}
