# Tuning probe (session 22). The committed lidar-only policy on `gen:rooms` (200 validation
# worlds, seed 777001) reaches 69.0 % within the 300-step limit, 82.0 % within 600 and
# 91.5 % within 1200: it gets out of the dead-end rooms, slowly. Here training episodes run
# to 600 steps, so the late part of a search (a dense trail) is trained on; evaluate the
# policy at the usual 300 with `learner eval -p reward.max_steps:=300`. Trail + step −1,
# one seed, `gen:mix`, 200 k steps.
#
#   learner experiment --config params/experiments/probes/mapless_long.yaml   # ≈ 12 min on 1 core
name: tuning_mapless_long
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper]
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
  reward: {step: -1.0, max_steps: 600}
