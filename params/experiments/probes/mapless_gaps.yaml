# Tuning probe (session 24): a sector's minimum hides a doorway behind the wall beside it,
# and the tuned profile's 1 m scale hides everything past 1 m; with
# `observation.range_encoding: minmax` each sector also carries its longest range over
# range_max, so a doorway 3 m off is in the input. Base: `mapless_mirror.yaml` (trail + stack
# of 4 + step −1 + acting on the mirror: rooms 78.5, paper 98.5, barn 99.0). One seed,
# `gen:mix`, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_gaps.yaml   # ≈ 13 min on 2 cores
#
# Measured (200 validation worlds or pairs each): minmax rooms 83.5 % (31 timeouts, 2
# collisions), paper 95.5 % (8 collisions), barn 99.5 %; with 30 sectors rooms 82.0, paper
# 96.0, barn 99.5. Both past the base's 78.5 and every rooms probe before (74–79 a seed).
name: tuning_mapless_gaps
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
ablations:
  - name: sectors_30
    description: "30 sectors (12°), each its minimum and maximum"
    train: {observation: {sectors: 30}}
