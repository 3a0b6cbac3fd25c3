# Tuning probe (session 24): two of the mapless experiment's five seeds (3 and 4) collapse in
# the middle of training (seed 3's validation on `gen:mix`: 96 % at episode 1300, 4 % at
# 1600) and end on `rooms` at 80.0 and 85.5 % where the others reach 89.5–90.5. Seed 3
# with the experiment's settings (`mapless.yaml`) and a slower target (every 1000 updates,
# not 250), or half the learning rate. Validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_stability.yaml   # ≈ 11 min on 2 cores
#
# Measured (seed 3's `best/` from the experiment, same pairs: rooms 82.5 %, paper 96.5, barn 99.5): target every
# 1000 rooms 91.0 %, paper 97.5, barn 98.5 (validation still dips to 56 %); half the
# learning rate rooms 92.5 %, paper 97.5, barn 99.0 (validation never below 80 %, ≥ 90 from
# episode 300 on).
name: tuning_mapless_stability
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 3
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn]
jobs: 2
trajectories: 0
baseline: false
train:
  steps: 400000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  observation: {history: 4, waypoint: false, trail: 8, range_encoding: minmax}
  reward: {step: -1.0}
  agent: {mirror: true, target_update_every: 1000}
  teacher: {fraction: 0.5, until: 1.0}
ablations:
  - name: half_lr
    description: "the target every 250 updates as the experiment, half the learning rate"
    train: {agent: {target_update_every: 250, learning_rate: 0.00025}}
