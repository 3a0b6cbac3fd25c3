# Tuning probe (session 21): `mapless_trail_paper.yaml` (trained on `paper`, progress on
# the world file, the stack of 4 and the odometry trail in 8 sectors) with a step reward
# of −1, which helped on `gen:mix`. One seed, 400 k steps as in the experiment,
# evaluated on validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_trail_paper_step.yaml   # ≈ 15 min on 1 core
name: tuning_mapless_trail_paper_step
profile: tuned
worlds: [paper]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, gen:barn, gen:clutter]
jobs: 1
trajectories: 4
baseline: false
train:
  steps: 400000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: world}
  observation: {history: 4, waypoint: false, trail: 8}
  reward: {step: -1.0}
