# scripts/run on a small problem (the corridor, a few thousand steps): the main job's whole
# path (sim_stub and learner over DDS, training, validation, evaluation, report) in a minute.
learner:
  ros__parameters:
    world: corridor
    envs: 1
    steps: 2000
    episodes: 0
    learning_starts: 200
    epsilon_decay_steps: 1500
    eval_every: 20
    eval_trials: 5
    threads: 1
    reward:
      max_steps: 80
