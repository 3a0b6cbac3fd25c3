# The generalist acting on the mirror (issue 20's time goal): generalisation.yaml's
# training, 5 seeds, with `agent.mirror: true`: the policy acts on ½ [Q(s, a) + Q(M s, M a)],
# M the task's left-right mirror (docs/src/learner.md), in training and at deployment.
# Beside it the same training without it (`no_mirror`, generalisation.yaml's main row) and
# A* + DWA, on the same trials, from an evaluation seed held apart (20261222: new; nothing
# was tuned or looked at on it). Probes on validation seed 777001
# (`probes/time_mirror.yaml`, docs/src/exp-generalisation.md).
#
#   learner experiment --config params/experiments/generalisation_mirror.yaml           # ≈ 45 min on 2 cores
#   learner experiment --config params/experiments/generalisation_mirror.yaml --quick   # ≈ 1 min
name: generalisation-mirror
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 500
# Held apart: not used for tuning (the probes used 777001) nor by validation.
eval_seed: 20261222
held_out: [gen:barn, gen:rooms, gen:clutter, paper, deadzones, empty, corridor]
policy: ddqn_per_gen_mirror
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
# Each change set back, same seeds and held-out trials.
ablations:
  - name: no_mirror
    description: "acting on Q alone (generalisation.yaml's main row)"
    train: {agent: {mirror: false}}
quick:
  seeds: 2
  eval_trials: 50
  train:
    steps: 30000
