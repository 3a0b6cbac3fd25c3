# Tuning probe (session 24), after `mapless_gaps.yaml`: each sector's minimum and maximum
# with the experiment's own training (`mapless.yaml`: `paper`, 400 k steps, progress on the
# world file; its settings, without minmax and not acting on the mirror, gave rooms 71.5 %,
# paper 99.0 % on these pairs), acting on the mirror as the `gen:mix` probes do.
# One seed, validation seed 777001 (`paper`'s own pairs are the experiment's eval world).
#
#   learner experiment --config params/experiments/probes/mapless_gaps_paper.yaml   # ≈ 15 min on 1 core
#
# Measured: paper 99.5 %, rooms 74.0 % (51 timeouts), barn 99.5 %, clutter 99.0 %. Trained
# on `paper` alone the doorways are few; `gen:mix` is where minmax pays (83.5 % on rooms).
name: tuning_mapless_gaps_paper
profile: tuned
worlds: [paper]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, gen:barn, gen:clutter]
jobs: 1
trajectories: 0
baseline: false
train:
  steps: 400000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: world}
  observation: {history: 4, waypoint: false, trail: 8, range_encoding: minmax}
  reward: {step: -1.0}
  agent: {mirror: true}
