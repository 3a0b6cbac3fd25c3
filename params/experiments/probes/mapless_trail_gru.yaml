# Tuning probe (session 21), after `mapless_trail.yaml`: the two things that helped on
# `rooms` together, the odometry trail (8 sectors) and a recurrent Q-network on long
# sequences (16 burn-in + 32 trained steps). One seed, `gen:mix`, 200 k steps, validation
# seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_trail_gru.yaml   # ≈ 15 min on 1 core
name: tuning_mapless_trail_gru
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn, gen:clutter]
jobs: 1
trajectories: 4
baseline: false
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  observation: {history: 1, waypoint: false, trail: 8}
  agent: {recurrent: true, burn_in: 16, unroll: 32}
