# Tuning probe (session 8), after `actions.yaml`. Dropping the standstill turned timeouts
# into collisions; a safety shield under the greedy policy (each action's arc predicted
# 0.5 s against the scan, the best action that keeps 0.2 m from every scan point taken)
# took those collisions away in evaluation of the same policies. Here it is trained with:
# validation picks `best/` under the shield, and in one row training's own actions are
# shielded too. DDQN+PER on `paper`, evaluated on 200 pairs of the tuning seed 777.
#
#   learner experiment --config params/experiments/tuning/shield.yaml   # ≈ 12 min on 2 cores
name: tuning_shield
profile: tuned
worlds: [paper]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 200
eval_seed: 777
jobs: 2
trajectories: 0
baseline: false
train:
  steps: 100000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  # The `tuned` profile as it stood before session 8: the paper's 25 actions, no shield.
  actions: {linear: [0.0, 0.055, 0.11, 0.165, 0.22]}
  shield: {greedy: false, training: false}
ablations:
  - name: forward_shield
    description: "20 forward actions, the shield on greedy actions (validation and evaluation)"
    train: {actions: {linear: [0.055, 0.11, 0.165, 0.22]}, shield: {greedy: true, margin: 0.07}}
  - name: forward_shield_training
    description: "20 forward actions, the shield on greedy and training actions alike"
    train: {actions: {linear: [0.055, 0.11, 0.165, 0.22]}, shield: {greedy: true, training: true, margin: 0.07}}
