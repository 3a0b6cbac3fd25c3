# Tuning probe (session 22), after `mapless_trail_step.yaml` (trail + step −1: rooms 77.5 %,
# paper 93.5 %). The committed lidar-only policy acting on the mirror's average
# (`-p agent.mirror:=true`, no retraining) went from 69.0 to 75.5 % on the 200 validation
# `rooms` worlds and from 99.0 to 99.5 % on `paper`. Here it acts so in training too, and in
# the ablation also stores every transition mirrored (`agent.mirror_replay`: twice the
# experience from the same steps). One seed, `gen:mix`, 200 k steps, validation seed 777001.
#
#   learner experiment --config params/experiments/probes/mapless_mirror.yaml   # ≈ 15 min on 2 cores
name: tuning_mapless_mirror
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
  reward: {step: -1.0}
  agent: {mirror: true}
ablations:
  - name: mirror_replay
    description: "every transition also stored mirrored"
    train: {agent: {mirror_replay: true}}
