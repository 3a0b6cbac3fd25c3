# Tuning probe (session 24), after `mapless_gaps_teacher_share.yaml` (minmax, the teacher on
# half the episodes all through: rooms 90.0 %, paper 97.5 %): the teacher on three quarters
# of them, and the half for twice the steps. One seed, `gen:mix`, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_gaps_teacher_more.yaml   # ≈ 10 min on 2 cores
name: tuning_mapless_gaps_teacher_more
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
  teacher: {fraction: 0.75, until: 1.0}
ablations:
  - name: half_400k
    description: "the teacher on half the episodes all through, 400 k steps"
    train: {steps: 400000, teacher: {fraction: 0.5, until: 1.0}}
