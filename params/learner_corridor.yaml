# The learning test's settings (`tuned` profile plus these): the tiny corridor world,
# short episodes, a small step budget and quick exploration decay, so DDQN+PER learns it
# in well under a minute on one core.
learner:
  ros__parameters:
    world: corridor
    episodes: 0
    steps: 12000
    envs: 8
    learning_starts: 500
    replay_ratio: 0.25
    epsilon_decay_steps: 6000
    eval_every: 50
    eval_trials: 20
    threads: 1
    control_period: 0.25
    agent:
      gamma: 0.95
      target_update_every: 250
    reward:
      goal: 10.0
      collision: -10.0
      collision_distance: 0.15
      max_steps: 80
    observation:
      range_scale: 0.0
