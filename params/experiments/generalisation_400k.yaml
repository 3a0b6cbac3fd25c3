# The generalist's main row at twice the budget (400 k environment steps a run), to see
# whether the time gap to A* + DWA closes with training (docs/src/exp-generalisation.md).
# Everything else is generalisation.yaml's: the same reward, seeds and held-out trials.
#
#   learner experiment --config params/experiments/generalisation_400k.yaml   # ≈ 20 min on 2 cores
#
name: generalisation-400k
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 500
# Held apart: not used for tuning (the probes used 777001) nor by validation.
eval_seed: 20261217
held_out: [gen:barn, gen:rooms, gen:clutter, paper, deadzones, empty, corridor]
policy: ddqn_per_gen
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
  route: {source: map}
  # Time is where learning should win, so the reward asks for it (probes on 200 new worlds
  # a family, validation seed 777001, docs/src/exp-generalisation.md): a time term of −1 a step instead of −0.02
  # (the progress reward alone pays the same whether the robot is fast or slow), and a
  # proximity warning and route inflation that start at 0.25 m instead of 0.35 m (the
  # wide ones kept the robot on longer paths than A* + DWA's).
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
quick:
  seeds: 2
  eval_trials: 50
  ablations: []
  train:
    steps: 30000
