# Lidar only, the paper's claim (issue 21): "this method only requires the unmanned
# vehicle's lidar sensor as input". DDQN+PER whose observation holds no route waypoint:
# the lidar sectors, each its minimum and its longest range (`observation.range_encoding:
# minmax`: a doorway beside a wall is hidden in the minimum), the goal's distance and
# bearing from odometry, the velocity, the robot's own odometry trail in 8 sectors around
# it (`observation.trail: 8`, where it has been; no obstacle is in it), and the last 4 of
# them with the actions between (`observation.history: 4`). It acts on Q averaged with its
# left-right mirror (`agent.mirror`). At deployment it needs no map: `learner drive` plans
# nothing for it.
#
# Two training-time aids the policy never sees: the reward's progress is measured along
# the shortest route on each episode's map (geodesic), and A* + DWA with no map (A* on the
# lidar's hits so far, `learner baseline --mapless`) drives half of the training episodes
# (`teacher.fraction: 0.5`, `until: 1.0`), its steps stored as demonstrations.
#
#   learner experiment --config params/experiments/mapless.yaml           # ≈ 30 min on 2 cores (5 runs)
#   learner experiment --config params/experiments/mapless.yaml --quick   # ≈ 30 s
#
# Trained on `gen:mix` (a new barn, clutter or rooms world each episode); evaluated on
# `paper`'s held-out pairs, which it never trained on, and on generated worlds of the three
# families from world seeds training never draws (a new world every trial). The runs
# committed before (revision 2db10fc: trained on `paper`, no minmax, no teacher, acting on Q
# alone) are in docs/src/exp-mapless.md.
name: mapless
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 200
# Held apart: not used for tuning (the probes use 777001). A new one for this run: the
# results of 20261218, 20261219 and 20261222 were seen before this file changed.
eval_seed: 20261223
held_out: [paper, gen:barn, gen:clutter, gen:rooms]
policy: ddqn_per_mapless
# Beside A* + DWA with the map, A* + DWA with none (`learner baseline --mapless`: A* on
# the lidar's hits so far, unknown space free): the classical row a lidar-only policy
# is held to.
baseline_mapless: true
jobs: 2
trajectories: 8
train:
  steps: 400000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  # Geodesic progress on each episode's map (a generated world has no file).
  route: {source: map}
  # Probes on validation seed 777001, one seed each (docs/src/exp-mapless.md,
  # params/experiments/probes/mapless_gaps*.yaml): from trail + stack + step −1 + mirror
  # (rooms 78.5 %), minmax 83.5 %; with the teacher on a quarter of the first half 87.0 %,
  # on half all through 90.0 % (paper 97.5 % at 200 k steps, 99.0 % at 400 k). Half the
  # profile's learning rate (2.5e-4, not 5e-4): seed 3, which collapsed mid-training with
  # 5e-4 (validation 96 → 4 %) and ended at 82.5 % on rooms, trained steadily to 92.5 %.
  observation: {history: 4, waypoint: false, trail: 8, range_encoding: minmax}
  reward: {step: -1.0}
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2, mirror: true, learning_rate: 0.00025}
  teacher: {fraction: 0.5, until: 1.0}
quick:
  seeds: 1
  eval_trials: 20
  held_out: [gen:barn]
  train:
    steps: 20000
