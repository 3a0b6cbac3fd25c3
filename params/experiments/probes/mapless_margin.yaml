# Tuning probe (session 23), after `mapless_teacher.yaml` (A* + DWA with no map drives a
# quarter of the training episodes in the first half: rooms 79.0 %, paper 98.5 %, within a
# seed of the base's 78.5 / 98.5). There the TD loss treated the teacher's steps as any
# other; here DQfD's large-margin loss holds the greedy policy to the teacher's action
# (`agent.margin_loss: 1.0`, margin 0.8). One seed, `gen:mix`, 200 k steps, validation
# seed 777001. Measured:
#
#   | probe                                                  | rooms | paper | barn |
#   | teacher 0.25 until 0.5, margin loss 1                  | 65.0  | 86.0  | 98.0 |
#   | teacher 0.5 all through training, margin loss 1        | 77.0  | 97.0  | 99.5 |
#
# Both below the teacher without it (79.0 / 98.5 / 100). With the teacher gone halfway,
# the policy collides (30 in 200 on rooms, 14 on paper, against 0–2); a guess, not
# tested: held to actions that were right for a planner keeping its safety distance, it
# has less of its own experience of the walls. All through training, it is back within a seed of the base.
#
#   learner experiment --config params/experiments/probes/mapless_margin.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_margin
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
  agent: {mirror: true, margin_loss: 1.0}
  teacher: {fraction: 0.25, until: 0.5}
ablations:
  - name: half_throughout
    description: "the teacher drives half the episodes, all through training"
    train: {teacher: {fraction: 0.5, until: 1.0}}
