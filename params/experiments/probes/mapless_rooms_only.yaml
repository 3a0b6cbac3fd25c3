# Tuning probe (session 22): how far the lidar-only policy (trail + step −1) gets on
# `gen:rooms` trained on rooms alone, held-out world seeds (the ceiling of a mix that gives
# rooms more weight). One seed, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_rooms_only.yaml   # ≈ 12 min on 1 core
name: tuning_mapless_rooms_only
profile: tuned
worlds: [gen:rooms]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn, gen:clutter]
jobs: 1
trajectories: 0
baseline: false
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  observation: {history: 4, waypoint: false, trail: 8}
  reward: {step: -1.0}
