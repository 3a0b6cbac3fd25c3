# The main job's settings (`scripts/run`): the tuned profile on `paper`, over ROS 2, where
# one robot does the driving. A shorter budget than in-process (one robot steps one at a
# time) and more frequent validation, so the kept policy is picked often. 60,000 steps:
# at 120,000 validation was at 100 % from its first check (23 k steps) to the end, in both
# runs measured on a fresh clone (issue 43).
learner:
  ros__parameters:
    world: paper
    envs: 1
    steps: 60000
    episodes: 0
    eval_every: 100
    eval_trials: 50
