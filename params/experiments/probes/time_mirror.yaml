# Tuning probe (session 22) for the generalist's time (issue 20). Read off the paths on
# `empty`: where the goal starts nearly behind, the policy turns the long way round, and it
# weaves where A* + DWA holds a heading; a bias toward one side. The task is left-right
# symmetric, so the policy acts on Q averaged over the observation and its mirror image
# (`agent.mirror`). The committed generalist, acting so with no retraining (`learner eval
# -p agent.mirror:=true`, 300 validation pairs): 1.007 → 1.001 on `empty`, 1.018 → 0.998
# on `corridor`, 1.001 → 0.996 on `barn`. Here it acts so in training too. Two seeds,
# generalisation.yaml's training, validation seed 777001 beside A* + DWA; the reference row
# is `time.yaml`'s main row.
#
#   learner experiment --config params/experiments/probes/time_mirror.yaml   # ≈ 15 min on 2 cores
name: tuning_time_mirror
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 2
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:barn, gen:rooms, gen:clutter, paper, empty, corridor]
jobs: 2
trajectories: 0
baseline: true
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
  agent: {mirror: true}
