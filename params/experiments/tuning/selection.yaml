# Tuning probe (session 7): does a steadier policy, or a steadier choice of the kept
# policy, lift DDQN+PER on `paper` at the 100 k-step budget? Evaluated on 200 pairs of the
# tuning seed 777, never on the Table II evaluation seed.
#
#   learner experiment --config params/experiments/tuning/selection.yaml   # ≈ 30 min on 2 cores
name: tuning_selection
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
  - name: polyak
    description: "Polyak target updates, tau 0.005, instead of a hard copy every 250"
    train: {agent: {target_update: polyak, tau: 0.005}}
  - name: validation_100
    description: "validation on 100 pairs every 50 episodes instead of 50 every 100"
    train: {eval_every: 50, eval_trials: 100}
  - name: epsilon_001
    description: "epsilon decays to 0.01 instead of 0.05"
    train: {epsilon_end: 0.01}
