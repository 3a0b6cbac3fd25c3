# The paper's Table II and Fig. 3: DQN, DDQN, DQN+PER and DDQN+PER, 5 seeds each, on the
# cluttered `paper` room and on `deadzones` (U-traps where greedy driving oscillates), with
# equal budgets, every run evaluated on the same 100 seeded start/goal pairs.
#
#   learner experiment --config params/experiments/table2.yaml           # ≈ 45 min on 2 cores
#   learner experiment --config params/experiments/table2.yaml --quick   # ≈ 9 min
#
# `train` is laid over the `tuned` profile; each entry is one of the learner's parameters.
# Everything here that differs from Table I is a deviation, with the reason in the README.
name: table2
profile: tuned
worlds: [paper, deadzones]
methods: [dqn, ddqn, dqn_per, ddqn_per]
seeds: 5
first_seed: 0
eval_trials: 100
eval_seed: 12345
# Two runs at a time, one libtorch thread each: both cores busy.
jobs: 2
trajectories: 8
train:
  # The budget: 1000 episodes a run (about 60-70 k environment steps on `paper`).
  episodes: 1000
  threads: 1
  # 0.25 s per action (5.5 cm at top speed): credit reaches back further per step.
  control_period: 0.25
  learning_starts: 500
  replay_ratio: 0.5
  epsilon_start: 1.0
  epsilon_end: 0.05
  epsilon_decay_steps: 20000
  buffer_size: 100000
  batch_size: 64
  checkpoint_every: 100
  eval_every: 100
  eval_trials: 20
  agent:
    gamma: 0.95
    learning_rate: 0.0005
    target_update_every: 250
  reward:
    goal: 30.0
    collision: -30.0
    progress: 20.0
    collision_distance: 0.13
    max_steps: 300
  observation:
    # Sector ranges over 1 m, not range_max (3.5 m): resolution where collisions happen.
    range_scale: 1.0
quick:
  seeds: 2
  eval_trials: 50
  train:
    episodes: 600
