# Tuning probe (session 8). The failure report of the five `tuned` policies on 300
# diagnostic pairs (seed 4242) found most timeouts standing still: v = ω = 0 at the
# step limit, often from the first step, some 0.4 m from the goal. Standing still repeats
# the observation, so a greedy policy that prefers (0, 0) once prefers it forever. Two
# action tables without the standstill, at the 100 k-step budget. DDQN+PER on `paper`,
# evaluated on 200 pairs of the tuning seed 777 (never the Table II evaluation seed).
#
#   learner experiment --config params/experiments/tuning/actions.yaml   # ≈ 15 min on 2 cores
name: tuning_actions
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
  - name: no_stop
    description: "24 actions: the standstill (0, 0) left out; turning in place kept"
    train: {actions: {stop: false}}
  - name: forward_only
    description: "20 actions: no zero forward speed (slowest 0.055 m/s)"
    train: {actions: {linear: [0.055, 0.11, 0.165, 0.22]}}
