# Tuning probe (session 22), after `mapless_trail_step.yaml` (trail + step −1: rooms 77.5 %,
# paper 93.5 %). The rooms failures are the robot lapping a dead-end room it has already
# seen. A count-based exploration term (`reward.revisit`): each step costs this much times
# how densely the odometry trail covers the place the robot is at; a training-time signal
# only. One seed, `gen:mix`, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_revisit.yaml   # ≈ 12 min on 2 cores
name: tuning_mapless_revisit
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper]
jobs: 2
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
  reward: {step: -1.0, revisit: -0.5}
ablations:
  - name: revisit_2
    description: "a revisit cost of 2"
    train: {reward: {revisit: -2.0}}
