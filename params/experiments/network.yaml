# Right-sizing the Q-network (issue 43): DDQN+PER on `paper` with the hidden width 64, 128,
# 256 or 512 and 2 or 3 hidden layers (`agent.hidden`, `agent.depth`), 5 seeds each, the
# table2 budget (100,000 environment steps from 16 simulators, one gradient step per 4), the
# same 100 evaluation pairs for every arm (a seed of its own, used for nothing else), and
# A* + DWA on them for the paired time. The main row is the `tuned` profile's 2 × 512; each
# ablation row changes the network alone. Wall time to 95 % validation success is the
# training time the report gives per row.
#
#   learner experiment --config params/experiments/network.yaml          # ≈ 45 min on 2 cores
name: network
profile: tuned
worlds: [paper]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 100
eval_seed: 20261229
jobs: 2
trajectories: 8
train:
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2}
  steps: 100000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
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
    steps: 60000
