# Tuning probe (session 23), after `mapless_mirror.yaml` (trail + stack of 4 + step −1,
# acting on the mirror: rooms 78.5 %, paper 98.5 %). A no-map A* + DWA (`learner baseline
# --mapless`) reaches 99.0 % on the same 200 validation `rooms` worlds from the lidar's hits
# alone, so the lidar holds enough; here the policy gets those hits too, as a 9 × 9 grid
# around the robot, turned with it (`observation.scan_memory: 9`, cells of 0.4 m). One seed,
# `gen:mix`, 200 k steps, validation seed 777001. Measured:
#
#   | probe                               | rooms | paper | barn |
#   | scan memory 9, the stack of 4       | 48.0  | 82.5  | 98.0 |
#   | scan memory 9, no stack (history 1) | 74.0  | 89.5  | 99.5 |
#
# Both below the base (78.5 / 98.5 / 99.0): the grid's 81 inputs, four times over in the
# stack, swamp the 15 sectors in an MLP.
#
#   learner experiment --config params/experiments/probes/mapless_scan_memory.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_scan_memory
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
  observation: {history: 4, waypoint: false, trail: 8, scan_memory: 9}
  reward: {step: -1.0}
  agent: {mirror: true}
ablations:
  - name: history_1
    description: "no stack: the current observation and the grid"
    train: {observation: {history: 1}}
