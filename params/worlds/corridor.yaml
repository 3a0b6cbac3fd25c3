# A tiny 3 m × 0.9 m corridor with one pillar: start at the west end, goal at the east
# end. Small enough that a learning test converges in seconds.
name: corridor
bounds: {min: [0.0, 0.0], max: [3.0, 0.9]}
walls:
  - polyline: [[0.0, 0.0], [3.0, 0.0], [3.0, 0.9], [0.0, 0.9], [0.0, 0.0]]
obstacles:
  - box: {center: [1.5, 0.2], size: [0.2, 0.4]}
start_region: {min: [0.25, 0.25], max: [0.6, 0.65]}
goal_region: {min: [2.4, 0.25], max: [2.75, 0.65]}
episode: {min_separation: 1.5, clearance: 0.05, start_yaw: [-0.6, 0.6]}
