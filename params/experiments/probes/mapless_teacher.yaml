# Tuning probe (session 23), after `mapless_mirror.yaml` (trail + stack of 4 + step −1,
# acting on the mirror: rooms 78.5 %, paper 98.5 %). A* + DWA with no map (the lidar's hits
# so far, unknown space free) reaches 99.0 % on the 200 validation `rooms` worlds; here it
# drives a share of the training episodes (`teacher.fraction`) while training is short of
# `teacher.until` of its budget, its transitions going into the replay buffer beside the
# policy's (DQfD-style demonstrations, without DQfD's margin loss). In training the
# teacher reached 68 of its 70 goals. One seed, `gen:mix`, 200 k steps, validation seed
# 777001. Measured:
#
#   | probe                                                 | rooms | paper | barn  |
#   | teacher 0.25 until 0.5                                | 79.0  | 98.5  | 100.0 |
#   | … with the scan memory (9), no stack (history 1)      | 74.0  | 91.5  | 100.0 |
#   | teacher 0.5 all through training                      | 77.0  | 96.5  | 99.0  |
#   | teacher 1.0 until 0.5 (every episode of the first half) | 10.0 | 16.0 | 39.0  |
#
# (The first two rows measured twice, before and after the margin loss was added, the
# same to the trial.) With the teacher on every early episode the policy collapses (98
# collisions in 200 on rooms): the buffer holds only the teacher's actions, so the Q of
# every other action is never corrected, and the policy takes over at a low ε with them.
#
# Within a seed's spread of the base (rooms timeouts 42 in 200): demonstrations in the
# buffer alone do not teach the search; the TD loss treats them as any other transition.
#
#   learner experiment --config params/experiments/probes/mapless_teacher.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_teacher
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
  observation: {history: 4, waypoint: false, trail: 8}
  reward: {step: -1.0}
  agent: {mirror: true}
  teacher: {fraction: 0.25, until: 0.5}
ablations:
  - name: scan_memory
    description: "the teacher with the scan memory (9), no stack"
    train: {observation: {history: 1, scan_memory: 9}}
  - name: half_throughout
    description: "the teacher on half the episodes, all through training"
    train: {teacher: {fraction: 0.5, until: 1.0}}
  - name: all_first_half
    description: "the teacher on every episode of the first half"
    train: {teacher: {fraction: 1.0, until: 0.5}}
