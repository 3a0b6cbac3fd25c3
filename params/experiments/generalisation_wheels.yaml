# The generalist retrained under the wheel limit (issue 40): generalisation_mirror.yaml's
# training and evaluation unchanged, with the worlds' drive now limiting each wheel's rim
# speed to 0.22 m/s (`robot.max_wheel_speed`, per-wheel clipping as the TurtleBot3's firmware
# does), so the policy learns the turns the robot can drive. Same seeds, same held-out trials
# (eval seed 20261222), A* + DWA beside it under the same limit.
#
#   learner experiment --config params/experiments/generalisation_wheels.yaml           # ≈ 25 min on 2 cores
#   learner experiment --config params/experiments/generalisation_wheels.yaml --quick   # ≈ 1 min
name: generalisation-wheels
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 500
# Held apart: not used for tuning (the probes used 777001) nor by validation.
eval_seed: 20261222
held_out: [gen:barn, gen:rooms, gen:clutter, paper, deadzones, empty, corridor]
policy: ddqn_per_gen_wheels
jobs: 2
trajectories: 8
train:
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
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2, mirror: true}
quick:
  seeds: 2
  eval_trials: 50
  train:
    steps: 30000
