# Tuning probe (session 22), after `mapless_trail_step.yaml` (trail + step −1: rooms 77.5 %,
# paper 93.5 %). The rooms failures are timeouts in rooms off the way; two guesses at what
# the policy lacks: sight of a doorway (15 sectors of 24° clipped at 1 m hide a 0.7 m door
# 2 m off; here 30 sectors, each also r / range_max) and a longer memory of where it has
# been (the trail over 3 m instead of 1.5 m). One seed, `gen:mix`, 200 k steps, validation
# seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_sight.yaml   # ≈ 12 min on 2 cores
name: tuning_mapless_sight
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper]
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
  observation: {history: 4, waypoint: false, trail: 8, sectors: 30, range_encoding: dual}
  reward: {step: -1.0}
ablations:
  - name: trail_3m
    description: "15 linear sectors, the trail over 3 m"
    train: {observation: {sectors: 15, range_encoding: linear, trail_radius: 3.0}}
