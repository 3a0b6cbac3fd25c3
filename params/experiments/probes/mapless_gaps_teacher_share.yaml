# Tuning probe (session 24), after `mapless_gaps_teacher.yaml` (minmax, the teacher on a
# quarter of the first half's episodes: rooms 87.0 %, paper 98.5 %): more of the teacher, on
# half the episodes all through training, and on half those of the first half. One seed,
# `gen:mix`, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_gaps_teacher_share.yaml   # ≈ 6 min on 2 cores
#
# Measured: half all through rooms 90.0 % (19 timeouts, 1 collision), paper 97.5 %, barn
# 99.0 %; half of the first half rooms 87.0, paper 97.5, barn 99.0.
name: tuning_mapless_gaps_teacher_share
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn]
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
  observation: {history: 4, waypoint: false, trail: 8, range_encoding: minmax}
  reward: {step: -1.0}
  agent: {mirror: true}
  teacher: {fraction: 0.5, until: 1.0}
ablations:
  - name: half_first_half
    description: "the teacher on half the episodes of the first half"
    train: {teacher: {fraction: 0.5, until: 0.5}}
