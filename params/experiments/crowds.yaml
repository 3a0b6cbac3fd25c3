# Moving obstacles to the limit (issue 41): path movers and agents that react, against the
# oracle (told every mover's future; the ceiling of any policy), A* + DWA and the classical
# planner that predicts (`A* + DWA, tracked`: movers tracked from the scan by constant-velocity
# Kalman filters, each arc kept clear of their predicted positions). DDQN+PER as movers_wheels
# trains it (history 4, the route waypoint, the late shield, the wheel limit), now on the
# procedural mix with 4 path movers and 4 agents a world (social force, seeing the robot); one
# lever beside it, at deployment only: the shield also keeps each arc clear of the movers the
# tracker follows (`shield.movers`, the same five policies). Evaluated on `paper` and
# generated `barn` and `rooms` worlds with 8 path movers, with 8 agents that see the robot,
# and with 8 that do not (CrowdNav's invisible robot); a second held-apart eval seed (the
# first, 20261224, was looked at in the first final run, which had a `history_8` ablation:
# docs/src/exp-crowds.md).
#
#   learner experiment --config params/experiments/crowds.yaml           # ≈ 70 min on 2 cores (5 runs + 5 deploy-only)
#   learner experiment --config params/experiments/crowds.yaml --quick   # ≈ 1 min
#
# Rows: success with CIs, collisions (with movers apart), timeouts, time, path, the smallest
# distance to any mover and discomfort (share of steps within 0.2 m of one, as CrowdNav); then
# each method's share of the oracle's success, and the oracle's verdict on every failed trial.
name: crowds
profile: tuned
worlds: [gen:mix:movers=4:agents=4]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 100
# Held apart: looked at only for the final run (validation trials: seed 777001).
eval_seed: 20261228
held_out: [paper:movers=8, paper:agents=8, paper:agents=8:invisible, gen:barn:movers=8, gen:barn:agents=8, gen:barn:agents=8:invisible, gen:rooms:movers=8, gen:rooms:agents=8, gen:rooms:agents=8:invisible]
baseline_tracked: true
baseline_oracle: true
policy: ddqn_per_crowds
jobs: 2
trajectories: 0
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
  shield: {latency: 1}
ablations:
  - name: tracked_shield
    description: "deployed with the shield keeping each arc clear of the tracked movers' predictions too (shield.movers; the main policies, not trained again)"
    deploy_only: true
    train: {shield: {movers: true}}
quick:
  seeds: 1
  eval_trials: 6
  held_out: [paper:agents=4]
  train:
    steps: 4000
