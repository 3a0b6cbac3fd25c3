# A generalist: DDQN+PER trained on the procedural mix (`gen:mix`, a new generated world
# every episode, drawn from the episode's seed), 5 seeds, then evaluated on worlds none of
# the runs trained on: 500 new generated worlds of each family, from an evaluation seed's
# own stream, and the four shipped worlds. Beside it, the classical A* + DWA baseline on the
# same trials, with BARN's time score (success × OT / clip(T, 2·OT, 8·OT)).
#
#   learner experiment --config params/experiments/generalisation.yaml           # ≈ 40 min on 2 cores (20 runs)
#   learner experiment --config params/experiments/generalisation.yaml --quick   # ≈ 3 min
#
# The route comes from the map (`route.source: map`): a world that changes every episode
# has no one file to plan on, and a robot has only its map. `train` is laid over `tuned`.
name: generalisation
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 500
# Held apart: not used for tuning (the probes used 777001) nor by validation.
eval_seed: 20261217
held_out: [gen:barn, gen:rooms, gen:clutter, paper, deadzones, empty, corridor]
policy: ddqn_per_gen
jobs: 2
trajectories: 8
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
  # Time is where learning should win, so the reward asks for it (probes on 200 new worlds
  # a family, validation seed 777001, docs/src/exp-generalisation.md): a time term of −1 a step instead of −0.02
  # (the progress reward alone pays the same whether the robot is fast or slow), and a
  # proximity warning and route inflation that start at 0.25 m instead of 0.35 m (the
  # wide ones kept the robot on longer paths than A* + DWA's).
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
# Each change set back, same seeds and held-out trials.
ablations:
  - name: profile_reward
    description: "the tuned profile's reward (step −0.02, proximity and inflation from 0.35 m)"
    train: {reward: {step: -0.02, proximity_distance: 0.35, path_inflation: 0.35}}
  - name: no_time_term
    description: "step reward −0.02 (the profile's), the narrow proximity and inflation kept"
    train: {reward: {step: -0.02}}
  - name: wide_margins
    description: "proximity and inflation from 0.35 m (the profile's), the time term kept"
    train: {reward: {proximity_distance: 0.35, path_inflation: 0.35}}
quick:
  seeds: 2
  eval_trials: 50
  ablations: []
  train:
    steps: 30000
