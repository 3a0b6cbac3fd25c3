# Tuning probe (session 21) for the lidar-only policy on `rooms` (issue 21): the mapless
# observation clips every sector at 1 m (`range_scale: 1`), so a doorway across a 2–3 m room
# is invisible. Does seeing out to the scan's range_max (3.5 m) help, with the stack of 4 or
# a recurrent Q-network? One seed, trained on `gen:mix` (rooms among its families), 200 k
# steps, evaluated on validation seed 777001 (never an experiment's evaluation seed).
#
#   learner experiment --config params/experiments/probes/mapless_rooms.yaml   # ≈ 25 min on 2 cores
name: tuning_mapless_rooms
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
baseline: true
train:
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  observation: {history: 4, waypoint: false}
ablations:
  - name: dual
    description: "each sector also as r / range_max (out to 3.5 m), beside min(r / 1 m, 1)"
    train: {observation: {range_encoding: dual}}
  - name: dual_gru
    description: "dual ranges, a recurrent Q-network on the current observation"
    train: {observation: {range_encoding: dual, history: 1}, agent: {recurrent: true}}
  - name: dual_gru_long
    description: "dual ranges, a recurrent Q-network with sequences of 16 burn-in + 32 trained steps"
    train: {observation: {range_encoding: dual, history: 1}, agent: {recurrent: true, burn_in: 16, unroll: 32}}
