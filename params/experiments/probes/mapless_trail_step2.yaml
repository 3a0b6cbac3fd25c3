# Tuning probe (session 21), after `mapless_trail_step.yaml` (a step reward of −1 took
# `rooms` from 67 to 77.5 %): a stronger time term, the recurrent Q-network on long
# sequences with the −1 time term, and twice the budget. One seed, `gen:mix`, the
# trail, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_trail_step2.yaml   # ≈ 25 min on 2 cores
name: tuning_mapless_trail_step2
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn, gen:clutter]
jobs: 2
trajectories: 0
baseline: false
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  observation: {history: 4, waypoint: false, trail: 8}
  reward: {step: -2.0}
ablations:
  - name: gru_long_step_1
    description: "a recurrent Q-network on sequences of 16 burn-in + 32 trained steps, step reward −1"
    train: {observation: {history: 1}, agent: {recurrent: true, burn_in: 16, unroll: 32}, reward: {step: -1.0}}
  - name: step_1_400k
    description: "step reward −1, 400 k steps"
    train: {reward: {step: -1.0}, steps: 400000}
