# Cramped corners and U-traps where greedy, goal-seeking driving oscillates (the paper's
# "dead zones"): each U opens away from the far side of the room, so the direct heading
# to a goal behind it leads into a pocket.
name: deadzones
bounds: {min: [-3.0, -3.0], max: [3.0, 3.0]}
walls:
  - polyline: [[-3.0, -3.0], [3.0, -3.0], [3.0, 3.0], [-3.0, 3.0], [-3.0, -3.0]]
  # U-trap in the middle, open to the west.
  - polyline: [[-0.6, 0.8], [0.6, 0.8], [0.6, -0.8], [-0.6, -0.8]]
  # U-trap in the north-east, open to the south.
  - polyline: [[1.2, 1.4], [1.2, 2.4], [2.4, 2.4], [2.4, 1.4]]
  # U-trap in the south-west, open to the north.
  - polyline: [[-2.4, -1.2], [-2.4, -2.3], [-1.3, -2.3], [-1.3, -1.2]]
  # A cramped corner in the north-west: a wedge against the walls.
  - polyline: [[-3.0, 1.8], [-1.9, 1.8], [-1.9, 3.0]]
  # A cramped corner in the south-east.
  - polyline: [[3.0, -1.6], [1.9, -1.6], [1.9, -2.2]]
obstacles:
  - circle: {center: [-1.6, 0.6], radius: 0.25}
  - box: {center: [1.6, -0.2], size: [0.3, 0.8]}
episode: {min_separation: 2.5, clearance: 0.1}
