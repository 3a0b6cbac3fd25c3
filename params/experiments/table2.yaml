# The paper's Table II and Fig. 3 under the project's best settings (the `tuned` profile):
# DQN, DDQN, DQN+PER and DDQN+PER, 5 seeds each, on the cluttered `paper` room; DDQN+PER on
# `deadzones` (U-traps where greedy driving oscillates); an ablation row per lever the
# profile keeps; the classical A* + DWA baseline on the same pairs. Every run has the same
# budget in environment steps and is evaluated on the same 100 seeded start/goal pairs
# (an evaluation seed used nowhere else: not for tuning, not for validation).
#
#   learner experiment --config params/experiments/table2.yaml           # ≈ 60 min on 2 cores
#   learner experiment --config params/experiments/table2.yaml --quick   # ≈ 3.5 min
#
# `train` is laid over the `tuned` profile; each entry is one of the learner's parameters.
# Everything that differs from Table I is a deviation, with the reason in docs/src/exp-table2.md.
name: table2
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
ablations:
  - name: no_inflation
    description: "route without the inflation cost (only cells the collision rule forbids blocked)"
    train: {reward: {path_inflation: 0.0}}
  - name: no_waypoint
    description: "no path waypoint in the state (goal distance and heading only)"
    train: {observation: {waypoint: false}}
  - name: euclidean_progress
    description: "progress reward on straight-line instead of path distance"
    train: {reward: {progress_metric: euclidean}}
  - name: no_proximity
    description: "no proximity warning (collision penalty alone)"
    train: {reward: {proximity: 0.0}}
  - name: no_velocity
    description: "no odometry velocity in the state"
    train: {observation: {velocity: false}}
  - name: one_step
    description: "one-step instead of 3-step returns"
    train: {agent: {n_step: 1}}
  - name: constant_lr
    description: "constant learning rate 5e-4 (no decay to 5e-5)"
    train: {agent: {learning_rate_end: 0.0}}
  - name: no_shield
    description: "no safety shield (forward actions kept)"
    train: {shield: {greedy: false, training: false}}
  - name: shield_greedy_only
    description: "the shield on greedy actions only, not on training's"
    train: {shield: {training: false}}
  - name: standstill
    description: "the paper's 25 actions, standstill (0, 0) and turning in place included"
    train: {actions: {linear: [0.0, 0.055, 0.11, 0.165, 0.22]}}
  # Refinements the profile does not keep, measured the same way.
  - name: dueling
    description: "the dueling head (not kept)"
    train: {agent: {dueling: true}}
  - name: polyak
    description: "Polyak target updates, τ 0.005, instead of a hard copy every 250 (not kept)"
    train: {agent: {target_update: polyak, tau: 0.005}}
  - name: batch_128
    description: "batch 128 instead of 64 (not kept)"
    train: {batch_size: 128}
quick:
  seeds: 2
  eval_trials: 50
  worlds: [paper]
  ablations: []
  train:
    steps: 60000
