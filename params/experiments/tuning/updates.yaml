# Tuning probe (session 7), after `selection.yaml` found nothing: more learning per
# environment step, or a longer return, at the 100 k-step budget. DDQN+PER on `paper`,
# evaluated on 200 pairs of the tuning seed 777 (never the Table II evaluation seed).
#
#   learner experiment --config params/experiments/tuning/updates.yaml   # ≈ 30 min on 2 cores
name: tuning_updates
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
  - name: replay_ratio_05
    description: "a gradient step per 2 environment steps instead of per 4"
    train: {replay_ratio: 0.5}
  - name: five_step
    description: "5-step instead of 3-step returns"
    train: {agent: {n_step: 5}}
  - name: target_500
    description: "hard target copy every 500 updates instead of 250"
    train: {agent: {target_update_every: 500}}
