# Right-sizing the Q-network on the generalist's task (issue 43): the `generalisation`
# experiment's training (DDQN+PER on `gen:mix`, a new generated world every episode, its
# reward and route from the map, 200,000 environment steps from 16 simulators) with the
# hidden width 64, 128, 256 or 512 and 2 or 3 hidden layers (`agent.hidden`,
# `agent.depth`), 5 seeds each, evaluated on the same 500 held-out trials a world for
# every arm (an evaluation seed of its own, used for nothing else) beside A* + DWA. The
# main row is the `tuned` profile's 2 × 512; each ablation row changes the network alone.
#
#   learner experiment --config params/experiments/network_gen.yaml      # ≈ 60 min on 2 cores
name: network-gen
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 500
eval_seed: 20261231
held_out: [gen:barn, gen:rooms, gen:clutter, paper, deadzones, empty, corridor]
policy: ddqn_per_gen
jobs: 2
trajectories: 0
train:
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2}
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
ablations:
  - name: w64_d2
    description: "2 × 64"
    train: {agent: {hidden: 64, depth: 2}}
  - name: w128_d2
    description: "2 × 128"
    train: {agent: {hidden: 128, depth: 2}}
  - name: w256_d2
    description: "2 × 256"
    train: {agent: {hidden: 256, depth: 2}}
  - name: w64_d3
    description: "3 × 64"
    train: {agent: {hidden: 64, depth: 3}}
  - name: w128_d3
    description: "3 × 128"
    train: {agent: {hidden: 128, depth: 3}}
  - name: w256_d3
    description: "3 × 256"
    train: {agent: {hidden: 256, depth: 3}}
  - name: w512_d3
    description: "3 × 512"
    train: {agent: {hidden: 512, depth: 3}}
quick:
  seeds: 2
  eval_trials: 50
  ablations: []
  train:
    steps: 30000
