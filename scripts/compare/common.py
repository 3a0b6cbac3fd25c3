"""What the side-by-side scripts share: the command line for the task and the run, the
environment it gives, and validation on the learner's own validation pairs."""

import argparse
from pathlib import Path

import torch

from pernav_gym import NavigateEnv, greedy_outcomes_batched, parameters, validation_seed

# Worlds validation runs side by side, one forward pass for all (as `learner eval`).
VALIDATION_WORLDS = 8


def parser(doc):
    """The arguments every script takes; each adds its algorithm's own."""
    p = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--world", help="default: the parameter file's, else paper")
    p.add_argument("--params", type=Path, help="a learner parameter file for the environment (reward, observation, ...)")
    p.add_argument("-p", dest="param", action="append", default=[], metavar="NAME:=VALUE",
                   help="one environment parameter, as learner's -p")
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--total-timesteps", type=int, default=100_000, help="environment steps, all worlds together")
    p.add_argument("--eval-every", type=int, default=2_000, help="environment steps between validations")
    p.add_argument("--eval-trials", type=int, default=50)
    p.add_argument("--threads", type=int, default=1)
    return p


def env_kwargs(args):
    """NavigateEnv's keyword arguments for --params, -p and --world."""
    params = parameters(args.params, args.param)
    return dict(world=args.world or params.pop("world", "paper"), params=params)


def probes(env_kwargs):
    """The worlds validation runs its trials in: the task's, apart from training's."""
    return [NavigateEnv(**env_kwargs) for _ in range(VALIDATION_WORLDS)]


def validate(q_net, envs, seed, trials):
    """Greedy success rate (%) under the shield on the pairs `learner train --seed seed`
    validates on, the trials shared out over `envs` (from `probes`) with one batched
    forward pass a step; `q_net` is a torch module from a batch of observations to Q-values."""
    def q(batch):
        with torch.no_grad():
            return q_net(torch.as_tensor(batch)).numpy()
    outcomes = greedy_outcomes_batched(q, envs, validation_seed(seed), trials)
    return 100.0 * outcomes.count("goal") / trials


__all__ = ["env_kwargs", "parser", "probes", "validate"]
