# The lidar-only policy trained on `paper` alone: `params/experiments/mapless.yaml` as it was
# at revision 2db10fc, whose run is committed at `results/mapless-paper/` (it ran under the
# name `mapless`). `mapless.yaml` now trains on `gen:mix` with more (docs/src/exp-mapless.md).
#
# Lidar only, the paper's claim (issue 21): "this method only requires the unmanned
# vehicle's lidar sensor as input". DDQN+PER whose observation holds no route waypoint:
# the lidar sectors, the goal's distance and bearing from odometry, the velocity, the
# robot's own odometry trail in 8 sectors around it (`observation.trail: 8`, where it has
# been; no obstacle is in it), and the last 4 of them with the actions between
# (`observation.history: 4`). At deployment it needs no map: `learner drive` plans
# nothing for it.
#
# The reward still uses the map in training: progress is measured along the shortest
# route on the map (geodesic), a training-time signal the policy never sees.
#
#   learner experiment --config params/experiments/mapless_paper.yaml           # ≈ 30 min on 2 cores (5 runs)
#   learner experiment --config params/experiments/mapless_paper.yaml --quick   # ≈ 20 s
#
# Trained on `paper`; evaluated on `paper`'s held-out pairs, and on generated worlds of
# three families it never saw (a new world every trial). The run committed before
# (revision d4c2db2: no trail, the profile's step reward −0.02) met the same pairs and
# worlds; docs/src/exp-mapless.md has both.
name: mapless_paper
profile: tuned
worlds: [paper]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 200
# Held apart: not used for tuning (the probes use 777001). A new one since the first run
# (20261218, route from the map), whose results were seen before this file changed.
eval_seed: 20261219
held_out: [gen:barn, gen:clutter, gen:rooms]
policy: ddqn_per_mapless
# Beside A* + DWA with the map, A* + DWA with none (`learner baseline --mapless`: A* on
# the lidar's hits so far, unknown space free): the classical row a lidar-only policy
# is held to.
baseline_mapless: true
jobs: 2
trajectories: 8
train:
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2}
  steps: 400000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  # Geodesic progress on the world file's own distance field, not on the 5 cm grid
  # (probe, validation seed 777001, seed 0: 99.0 % against 81.5 % with `source: map`).
  # Held-out generated worlds, which have no file, take their route from the map.
  route: {source: world}
  # The trail and a time term: probes on validation seed 777001 (docs/src/exp-mapless.md).
  # Trained on `gen:mix`, the trail took `rooms` from 51 to 67 % and a step reward of −1
  # (a lap of a dead-end room costs almost nothing at the profile's −0.02) to 77.5 %;
  # trained here, both together gave 99.0 % on `paper` and 71.5 % on `rooms`.
  observation: {history: 4, waypoint: false, trail: 8}
  reward: {step: -1.0}
quick:
  seeds: 1
  eval_trials: 20
  held_out: [gen:barn]
  train:
    steps: 20000
