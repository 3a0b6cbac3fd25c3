# A tiny 3 m × 1 m corridor with one pillar: start at the west end facing roughly east,
# goal at the east end. Small enough that a learning test converges in about a minute.
name: corridor
bounds: {min: [0.0, 0.0], max: [3.0, 1.0]}
walls:
  - polyline: [[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [0.0, 1.0], [0.0, 0.0]]
obstacles:
  - box: {center: [1.5, 0.15], size: [0.2, 0.3]}
start_region: {min: [0.25, 0.3], max: [0.6, 0.7]}
goal_region: {min: [2.4, 0.3], max: [2.75, 0.7]}
episode: {min_separation: 1.5, clearance: 0.05, start_yaw: [-0.6, 0.6]}
