# Tuning probe (session 21) for the generalist's time (issue 20): on `corridor` its path
# weaves past the pillar (yaw-rate corrections of ±1.5 rad/s a step apart) where A* + DWA
# holds a gentle arc, so it is 1–2 steps behind on half the trials. Two changes that let
# the network tell near-equal actions apart: the dueling head (Wang et al. 2016, made for
# many actions of nearly equal value) and the last action in the observation (history 2).
# Two seeds, generalisation.yaml's training, evaluated on validation seed 777001 (never an
# experiment's evaluation seed) beside A* + DWA; time paired trial by trial.
#
#   learner experiment --config params/experiments/probes/time.yaml   # ≈ 25 min on 2 cores
name: tuning_time
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 2
first_seed: 0
eval_trials: 200
eval_seed: 777001
held_out: [gen:barn, gen:rooms, gen:clutter, paper, empty, corridor]
jobs: 2
trajectories: 0
baseline: true
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
ablations:
  - name: dueling
    description: "the dueling head: Q = V + A − mean A"
    train: {agent: {dueling: true}}
  - name: last_action
    description: "the last observation and the action between (history 2)"
    train: {observation: {history: 2}}
