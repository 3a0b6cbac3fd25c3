# Tuning probe (session 23), after `mapless_margin.yaml` and `mapless_scan_memory.yaml`.
# The no-map planner plans on the lidar's hits so far; the scan memory (`observation.
# scan_memory: 9`, no stack) gives the policy those hits, and the margin loss a supervised
# signal from the planner's actions on them: can the MLP learn to use the grid so? The
# teacher drives half the episodes all through training; the ablation leaves the margin
# loss out. One seed, `gen:mix`, 200 k steps, validation seed 777001. Measured:
#
#   | probe                                       | rooms | paper | barn |
#   | grid, teacher 0.5 throughout, margin loss 1 | 76.5  | 88.5  | 98.5 |
#   | … without the margin loss                   | 77.0  | 94.0  | 99.5 |
#
# No: rooms stays where the grid without a teacher left it (74.0), timeouts 47 and 42 in
# 200; the margin costs on paper.
#
#   learner experiment --config params/experiments/probes/mapless_margin_grid.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_margin_grid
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
  observation: {history: 1, waypoint: false, trail: 8, scan_memory: 9}
  reward: {step: -1.0}
  agent: {mirror: true, margin_loss: 1.0}
  teacher: {fraction: 0.5, until: 1.0}
ablations:
  - name: no_margin
    description: "the same without the margin loss"
    train: {agent: {margin_loss: 0.0}}
