# Wall time to the generalist's goal (issue 43): training on `gen:mix` as the generalist
# does (params/experiments/generalisation.yaml) until validation first reaches 95 %
# success, one run at a time on both cores (`threads: 2`), so that the gradient steps
# beside acting (`parallel_updates`) have a core of their own. The main row is the
# generalist as it was trained before issue 43 (2 × 512, learning in turn); the rows
# change the network to the tuned profile's new 3 × 64, the loop to learning beside
# acting, or both. 100,000 environment steps a run: the slowest 2 × 512 seed of the sweep
# reached 95 % at 84,000.
#
#   learner experiment --config params/experiments/network_gen_speed.yaml   # ≈ 15 min on 2 cores
name: network-gen-speed
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 100
eval_seed: 20261232
jobs: 1
trajectories: 0
train:
  steps: 100000
  episodes: 0
  envs: 16
  threads: 2
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
  agent: {hidden: 512, depth: 2}
ablations:
  - name: beside
    description: "2 × 512, learning beside acting"
    train: {parallel_updates: true}
  - name: w64_d3
    description: "3 × 64 (the new tuned default), learning in turn"
    train: {agent: {hidden: 64, depth: 3}}
  - name: w64_d3_beside
    description: "3 × 64, learning beside acting"
    train: {agent: {hidden: 64, depth: 3}, parallel_updates: true}
quick:
  seeds: 1
  eval_trials: 20
  ablations: []
  train:
    steps: 20000
