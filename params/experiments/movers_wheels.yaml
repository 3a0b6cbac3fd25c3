# The movers policy retrained under the wheel limit (issue 40), and the transfer benchmark's
# lever for it: movers.yaml's `late_shield` row (history 4, the shield allowing one period of
# actuation delay) with the worlds' drive now limiting each wheel's rim speed to 0.22 m/s, and
# beside it the same training with the LDS-01's noise and range limits on in training
# (`lds01_training`, domain randomisation of the lidar alone). In the physics simulator the
# committed late-shield policy lost 30 points on validation trials (seed 20261225), 20 of them
# to the LDS-01's noise: a noisy beam within the collision rule's 2.5 cm ends an episode the
# physics had no contact in. Same seeds and eval seed as movers.yaml; the held-out worlds the
# benchmark uses, without the perturbation table.
#
#   learner experiment --config params/experiments/movers_wheels.yaml           # ≈ 35 min on 2 cores (10 runs)
#   learner experiment --config params/experiments/movers_wheels.yaml --quick   # ≈ 2 min
name: movers-wheels
profile: tuned
worlds: [gen:mix:movers=4]
methods: [ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 200
eval_seed: 20261218
held_out: [paper:movers=4, gen:barn:movers=4]
conditions:
  - {name: lds01, imperfect: {lidar_profile: lds01}, worlds: [paper:movers=4]}
policy: ddqn_per_movers_wheels
jobs: 2
trajectories: 0
train:
  # The network these results were trained with: the tuned profile's 2 × 512 until issue 43
  # (its default is now 3 × 64; docs/src/exp-network.md).
  agent: {hidden: 512, depth: 2}
  steps: 200000
  episodes: 0
  envs: 16
  threads: 1
  eval_every: 100
  eval_trials: 50
  route: {source: map}
  observation: {history: 4}
  reward: {step: -1.0, proximity_distance: 0.25, path_inflation: 0.25}
  shield: {latency: 1}
ablations:
  - name: lds01_training
    description: "trained with the LDS-01's noise and range limits on (`imperfect.lidar_profile: lds01`), evaluated clean and under lds01 like the main row"
    train:
      imperfect: {lidar_profile: lds01}
quick:
  seeds: 1
  eval_trials: 20
  ablations: []
  conditions: []
  train:
    steps: 20000
