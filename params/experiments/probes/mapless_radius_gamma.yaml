# Tuning probe (session 23), after `mapless_mirror.yaml` (trail + stack of 4 + step −1,
# acting on the mirror: rooms 78.5 %, paper 98.5 %, barn 99.0 %). Two knobs of the search:
# a trail over 1 m instead of 1.5 (`observation.trail_radius`: finer, so a lap of a
# small room shows), and a longer horizon (`agent.gamma: 0.995`, 200 steps instead of 100: the way out
# of a dead-end room is often a minute's drive). One seed, `gen:mix`, 200 k steps,
# validation seed 777001. Measured:
#
#   | probe             | rooms | paper | barn  |
#   | trail radius 1 m  | 76.5  | 97.0  | 98.0  |
#   | gamma 0.995       | 74.0  | 97.5  | 100.0 |
#
# Neither beats the base.
#
#   learner experiment --config params/experiments/probes/mapless_radius_gamma.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_radius_gamma
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn]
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
  observation: {history: 4, waypoint: false, trail: 8, trail_radius: 1.0}
  reward: {step: -1.0}
  agent: {mirror: true}
ablations:
  - name: gamma_0995
    description: "trail radius 1.5 m (the default), gamma 0.995"
    train: {observation: {trail_radius: 1.5}, agent: {gamma: 0.995}}
