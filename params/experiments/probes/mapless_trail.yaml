# Tuning probe (session 21) for the lidar-only policy on `rooms` (issue 21), after
# `mapless_rooms.yaml` found that seeing farther (dual ranges) does not help and a GRU
# helps a little: give the policy a memory of where it has been, its own odometry trail
# in 8 sectors around it (`observation.trail`; no obstacle is in it, so still no map).
# One seed, trained on `gen:mix`, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_trail.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_trail
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn, gen:clutter]
jobs: 2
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
  observation: {history: 4, waypoint: false, trail: 8}
ablations:
  - name: gru
    description: "the trail, with a recurrent Q-network on the current observation"
    train: {observation: {history: 1}, agent: {recurrent: true}}
