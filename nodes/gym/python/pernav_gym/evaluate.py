"""Greedy episodes on the learner's pairs, so a Python-trained policy is scored as
``learner eval`` and ``learner train``'s validation score theirs."""

import numpy as np

from pernav_gym._core import trial_seed


def greedy_outcomes(q, env, seed, trials, shield=True):
    """The outcome of each greedy episode on the pairs of ``learner eval --seed seed``
    (trial i is episode ``trial_seed(seed, i)``); ``q`` maps an observation to its Q-values.
    With ``shield`` the action mask is applied as the learner's greedy shield applies it:
    when it forbids every action, none is forbidden."""
    return greedy_outcomes_batched(lambda batch: np.stack([np.asarray(q(o)) for o in batch]), [env], seed, trials,
                                   shield)


def greedy_outcomes_batched(q, envs, seed, trials, shield=True):
    """``greedy_outcomes`` with the trials shared out over ``envs`` (NavigateEnv worlds of
    the same task) and one call ``q(observations)`` per step for all of them, as ``learner
    eval`` runs one forward pass for all its environments: ``q`` maps a batch ``[B, D]`` to
    Q-values ``[B, A]``. Trial i is the same episode whichever world runs it, so the
    outcomes are those of one world running the trials in turn."""
    outcomes = [None] * trials
    # Per world: the trial it runs and its current observation and action mask.
    running = {}
    queued = iter(range(trials))

    def start(w):
        i = next(queued, None)
        if i is None:
            running.pop(w, None)
            return
        obs, info = envs[w].reset(options={"episode_seed": trial_seed(seed, i)})
        running[w] = (i, obs, info["action_mask"])

    for w in range(len(envs)):
        start(w)
    while running:
        worlds = sorted(running)
        values = np.asarray(q(np.stack([running[w][1] for w in worlds])), dtype=np.float64)
        for row, w in zip(values, worlds):
            i, _, mask = running[w]
            if shield and mask.any():
                row = np.where(mask, row, -np.inf)
            obs, _, terminated, truncated, info = envs[w].step(int(np.argmax(row)))
            if terminated or truncated:
                outcomes[i] = info["outcome"]
                start(w)
            else:
                running[w] = (i, obs, info["action_mask"])
    return outcomes
