# Tuning probe (session 22) for the generalist's time (issue 20), after `time.yaml`: its
# path weaves past `corridor`'s pillar (±1.5 rad/s corrections a step or two apart) where
# A* + DWA holds one gentle arc. A control-effort cost on the squared yaw rate
# (`reward.turn`) makes a steady arc cheaper than a weave of the same heading change.
# Two seeds, generalisation.yaml's training, validation seed 777001 beside A* + DWA; time
# paired trial by trial. The reference row (no turn cost) is `time.yaml`'s main row.
#
#   learner experiment --config params/experiments/probes/time_turn.yaml   # ≈ 20 min on 2 cores
name: tuning_time_turn
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 2
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:barn, gen:rooms, gen:clutter, paper, empty, corridor]
jobs: 2
trajectories: 0
baseline: true
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25, turn: -0.3}
ablations:
  - name: turn_1
    description: "a turn cost of 1 at the sharpest yaw rate"
    train: {reward: {turn: -1.0}}
