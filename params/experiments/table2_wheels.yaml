# Table II retrained under the wheel limit (issue 40): table2.yaml's four methods, seeds,
# budget and evaluation pairs (eval seed 20261215), with the worlds' drive now limiting each
# wheel's rim speed to 0.22 m/s (per-wheel clipping, as the TurtleBot3's firmware does).
# The ablations are left out (table2.yaml has them, before the limit).
#
#   learner experiment --config params/experiments/table2_wheels.yaml           # 37 min on 2 cores, shared
#   learner experiment --config params/experiments/table2_wheels.yaml --quick
name: table2-wheels
profile: tuned
worlds: [paper, deadzones]
methods: [dqn, ddqn, dqn_per, ddqn_per]
other_world_methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 100
eval_seed: 20261215
# Two runs at a time, one libtorch thread each: both cores busy.
jobs: 2
trajectories: 8
train:
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2}
  # 100,000 environment steps a run from 16 simulators in lockstep, one gradient step per 4.
  steps: 100000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
quick:
  seeds: 2
  eval_trials: 50
  worlds: [paper]
  ablations: []
  train:
    steps: 60000
