# Tuning probe (session 24), after `mapless_gaps.yaml` (each sector's minimum and maximum:
# rooms 83.5 %, paper 95.5 %): the no-map A* + DWA drives a quarter of the first half's
# episodes (`mapless_teacher.yaml`: 79.0 against 78.5 when the policy could not see the
# doorways the teacher drives to). One seed, `gen:mix`, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_gaps_teacher.yaml   # ≈ 12 min on 1 core
#
# Measured: rooms 87.0 % (24 timeouts, 2 collisions), paper 98.5 % (3 collisions), barn
# 99.0 %. Now that the doorways the teacher drives to are in the input, its episodes count.
name: tuning_mapless_gaps_teacher
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn]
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
  observation: {history: 4, waypoint: false, trail: 8, range_encoding: minmax}
  reward: {step: -1.0}
  agent: {mirror: true}
  teacher: {fraction: 0.25, until: 0.5}
