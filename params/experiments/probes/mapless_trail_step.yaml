# Tuning probe (session 21), after `mapless_trail.yaml`: the lidar-only policy's `rooms`
# failures are timeouts, the robot circling in a dead-end room. With the tuned profile's
# step reward (−0.02) a loop costs almost nothing; the generalist's time term (−1 a step)
# makes it cost. One seed, `gen:mix`, the trail and the stack of 4, 200 k steps,
# validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_trail_step.yaml   # ≈ 10 min on 2 cores
name: tuning_mapless_trail_step
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 1
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:rooms, paper, gen:barn, gen:clutter]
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
  reward: {step: -0.3}
ablations:
  - name: step_1
    description: "a step reward of −1"
    train: {reward: {step: -1.0}}
