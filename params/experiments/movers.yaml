# Where learning has to earn its place (issue 21): moving obstacles and an imperfect robot.
# DDQN+PER that sees time (the last 4 observations and the actions between them), trained
# on the procedural mix with 4 movers a world (a new world and new movers every episode),
# against A* + DWA (static map, dynamic window on the live scan, so it sees movers) on the
# same trials: `paper` and generated `barn` worlds with 0, 4 and 8 movers; then `paper` and
# `barn` again under each perturbation of the robot alone, and all of them at once.
#
#   learner experiment --config params/experiments/movers.yaml           # ≈ 110 min on 2 cores (30 runs)
#   learner experiment --config params/experiments/movers.yaml --quick   # ≈ 2 min
#
# Rows: success with CIs, collisions (those with movers apart), time against A* + DWA
# paired trial by trial, T / OT and the BARN score; then the robustness table (each policy
# under each perturbation, its change from its own clean score per seed). The ablations:
# the current observation only (history 1); a recurrent Q-network instead of the stack
# (GRU, trained on stored sequences, R2D2-style); no route waypoint (lidar, goal and
# velocity only, history 4; the reward still uses the map in training, a training-time
# signal); `late_shield` (the shield allows for one period of actuation delay); and
# `perturbed` (trained with every perturbation on, domain randomisation's
# simplest form; every row is evaluated on the experiment's own robot, clean, and under
# each condition).
name: movers
profile: tuned
worlds: [gen:mix:movers=4]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 200
# Held apart: not used for tuning (the probes use 777001).
eval_seed: 20261218
held_out: [paper, paper:movers=4, paper:movers=8, gen:barn, gen:barn:movers=4, gen:barn:movers=8]
conditions:
  - {name: lds01, imperfect: {lidar_profile: lds01}, worlds: [paper, gen:barn]}
  - {name: dropout, imperfect: {lidar_dropout: 0.05}, worlds: [paper, gen:barn]}
  - {name: bias, imperfect: {lidar_bias: 0.02}, worlds: [paper, gen:barn]}
  - {name: drift, imperfect: {odom_drift: 0.02}, worlds: [paper, gen:barn]}
  - {name: latency, imperfect: {command_latency: 1}, worlds: [paper, gen:barn]}
  - {name: actuation, imperfect: {actuation_noise: 0.05}, worlds: [paper, gen:barn]}
  - name: all
    imperfect: {lidar_profile: lds01, lidar_dropout: 0.05, lidar_bias: 0.02, odom_drift: 0.02, command_latency: 1, actuation_noise: 0.05}
    worlds: [paper, gen:barn]
policy: ddqn_per_movers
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
  observation: {history: 4}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
ablations:
  - name: no_history
    description: "the current observation only (history 1)"
    train: {observation: {history: 1}}
  - name: recurrent
    description: "a recurrent Q-network (GRU 128, sequences of 8 burn-in + 8 trained steps) on the current observation, instead of the stack"
    train: {observation: {history: 1}, agent: {recurrent: true}}
  - name: mapless
    description: "no route waypoint: lidar, goal and velocity only (history 4)"
    train: {observation: {waypoint: false}}
  - name: late_shield
    description: "the shield checks each action's arc also from where the last command leaves the robot after one control period (`shield.latency: 1`, a robot with a known actuation delay)"
    train: {shield: {latency: 1}}
  - name: perturbed
    description: "trained on the imperfect robot: every perturbation of `all` on in training (evaluated, like every row, on the clean robot and under each condition)"
    train:
      imperfect: {lidar_profile: lds01, lidar_dropout: 0.05, lidar_bias: 0.02, odom_drift: 0.02, command_latency: 1, actuation_noise: 0.05}
quick:
  seeds: 1
  eval_trials: 20
  ablations: []
  held_out: [paper:movers=4, gen:barn:movers=8]
  conditions: []
  train:
    steps: 20000
