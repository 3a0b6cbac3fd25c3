# A 4 m × 4 m room: walls only. Drive-mode tests and sanity checks.
name: empty
bounds: {min: [-2.0, -2.0], max: [2.0, 2.0]}
walls:
  - polyline: [[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0], [-2.0, -2.0]]
episode: {min_separation: 1.0, clearance: 0.1}
