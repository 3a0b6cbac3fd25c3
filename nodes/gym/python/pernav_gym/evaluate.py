"""Greedy episodes on the learner's pairs, so a Python-trained policy is scored as
``learner eval`` and ``learner train``'s validation score theirs."""

import numpy as np

from pernav_gym._core import trial_seed


def greedy_outcomes(q, env, seed, trials, shield=True):
    """The outcome of each greedy episode on the pairs of ``learner eval --seed seed``
    (trial i is episode ``trial_seed(seed, i)``); ``q`` maps an observation to its Q-values.
    With ``shield`` the action mask is applied as the learner's greedy shield applies it:
    when it forbids every action, none is forbidden."""
    outcomes = []
    for i in range(trials):
        obs, info = env.reset(options={"episode_seed": trial_seed(seed, i)})
        while True:
            values = np.asarray(q(obs))
            if shield and info["action_mask"].any():
                values = np.where(info["action_mask"], values, -np.inf)
            obs, _, terminated, truncated, info = env.step(int(np.argmax(values)))
            if terminated or truncated:
                outcomes.append(info["outcome"])
                break
    return outcomes
