"""Stable-Baselines3 DQN on pernav_gym, as a Python user would run it, exported to a pernav
checkpoint so `learner eval` scores it on the same pairs as `learner train`'s policies.

    .venv/bin/python scripts/compare/sb3_dqn.py --preset defaults --seed 0 --output runs/sb3/0
    .venv/bin/python scripts/compare/sb3_dqn.py --preset tuned --seed 0 --output runs/sb3_tuned/0

Presets:
  defaults  SB3's DQN as it comes (one world, MlpPolicy [64, 64], lr 1e-4, buffer 1M,
            batch 32, a gradient step every 4 steps, target copy every 10,000 steps,
            ε 1 → 0.05 over the first 10 % of the budget).
  tuned     the learner's `tuned` settings as far as SB3's DQN has them: 16 worlds, [512,
            512], Adam at 5e-4 decaying linearly to 5e-5, buffer 100,000, batch 64,
            learning from step 500, one gradient step per 4 environment steps, a target
            copy every 250 gradient steps (1,000 environment steps), 3-step returns, ε 1 →
            0.05 over 50,000 steps, gradient norm clip 10, Huber loss, denormals
            flushed to zero (as the learner does). SB3's DQN has no
            prioritized replay, no Double-DQN target and no action mask, so it trains
            without the shield (the evaluation's greedy shield is the same for every row).

Writes `metrics.csv` (one row per validation), `best/` and `checkpoint/` (pernav
checkpoints) and `summary.json`.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

import pernav_gym
from pernav_gym import NavigateEnv
from pernav_gym import parameters
from pernav_gym.export import save_checkpoint, sb3_layers

VALIDATION_STREAM = 0x7A11_DA7E_0000_0000

PRESETS = {
    "defaults": dict(n_envs=1, kwargs={}),
    "tuned": dict(n_envs=16, kwargs=dict(
        learning_rate=lambda remaining: 5e-5 + (5e-4 - 5e-5) * remaining,
        buffer_size=100_000, learning_starts=500, batch_size=64, tau=1.0, gamma=0.99,
        # Per call, every world steps once: 16 transitions, 4 gradient steps.
        train_freq=1, gradient_steps=4, n_steps=3, target_update_interval=1_000,
        exploration_fraction=0.5, exploration_initial_eps=1.0, exploration_final_eps=0.05,
        max_grad_norm=10.0, policy_kwargs=dict(net_arch=[512, 512]))),
}


def validate(model, env, seed, trials):
    """Greedy success rate on the learner's validation pairs for `seed`, under the shield."""
    q = model.q_net
    goals = 0
    for i in range(trials):
        obs, info = env.reset(options={"episode_seed": pernav_gym.trial_seed(seed ^ VALIDATION_STREAM, i)})
        while True:
            with torch.no_grad():
                values = q(torch.as_tensor(obs)[None]).numpy()[0]
            mask = info["action_mask"] if info["action_mask"].any() else np.ones_like(info["action_mask"])
            obs, _, terminated, truncated, info = env.step(int(np.argmax(np.where(mask, values, -np.inf))))
            if terminated or truncated:
                goals += info["outcome"] == "goal"
                break
    return 100.0 * goals / trials


class Validation(BaseCallback):
    """Every `every` environment steps: validate, keep the best as a pernav checkpoint."""

    def __init__(self, args, probe):
        super().__init__()
        self.args, self.probe, self.next, self.best, self.rows = args, probe, args.eval_every, -1.0, []
        self.start, self.update_time, self.paused = None, 0.0, 0.0

    def _on_training_start(self):
        self.start = time.perf_counter()
        train = self.model.train

        def timed(*a, **k):  # the update step's cost
            t0 = time.perf_counter()
            train(*a, **k)
            self.update_time += time.perf_counter() - t0
        self.model.train = timed

    def wall(self):
        return time.perf_counter() - self.start - self.paused

    def _on_step(self):
        if self.num_timesteps >= self.next:
            self.next += self.args.eval_every
            self.check()
        return True

    def check(self):
        t0 = time.perf_counter()
        wall = self.wall()
        success = validate(self.model, self.probe, self.args.seed, self.args.eval_trials)
        updates = int(self.model._n_updates)
        self.rows.append((self.num_timesteps, updates, success, round(wall, 2)))
        print(f"step {self.num_timesteps} updates {updates} validation {success:.0f} % wall {wall:.1f} s", flush=True)
        if success >= self.best:
            self.best = success
            self.save("best", wall)
        self.paused += time.perf_counter() - t0

    def save(self, name, wall):
        save_checkpoint(self.args.output / name, sb3_layers(self.model), self.probe.config, algorithm="dqn",
                        target_layers=[(m.weight.detach().numpy(), m.bias.detach().numpy())
                                       for m in self.model.q_net_target.q_net if isinstance(m, torch.nn.Linear)],
                        env_steps=self.num_timesteps, updates=int(self.model._n_updates), wall_time=wall)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=sorted(PRESETS), default="defaults")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--world", help="default: the parameter file's, else paper")
    p.add_argument("--params", type=Path, help="a learner parameter file for the environment (reward, observation, ...)")
    p.add_argument("-p", dest="param", action="append", default=[], metavar="NAME:=VALUE",
                   help="one environment parameter, as learner's -p")
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--total-timesteps", type=int, default=100_000)
    p.add_argument("--eval-every", type=int, default=2_000)
    p.add_argument("--eval-trials", type=int, default=50)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    args.output.mkdir(parents=True, exist_ok=True)
    preset = PRESETS[args.preset]
    if args.preset == "tuned":
        torch.set_flush_denormal(True)  # as the learner does

    params = parameters(args.params, args.param)
    env_kwargs = dict(world=args.world or params.pop("world", "paper"), params=params)
    env = make_vec_env(NavigateEnv, n_envs=preset["n_envs"], seed=args.seed, env_kwargs=env_kwargs)
    probe = NavigateEnv(**env_kwargs)
    model = DQN("MlpPolicy", env, seed=args.seed, device="cpu", **preset["kwargs"])
    callback = Validation(args, probe)
    model.learn(total_timesteps=args.total_timesteps, callback=callback)
    if not callback.rows or callback.rows[-1][0] != model.num_timesteps:
        callback.check()
    wall = callback.wall()
    callback.save("checkpoint", wall)
    (args.output / "metrics.csv").write_text(
        "env_steps,updates,success_rate,wall_time\n" + "".join(f"{a},{b},{c},{d}\n" for a, b, c, d in callback.rows))
    updates = int(model._n_updates)
    summary = {"env_steps": int(model.num_timesteps), "updates": updates, "wall_time": wall,
               "update_time": callback.update_time / max(updates, 1), "best_validation": callback.best,
               "preset": args.preset}
    (args.output / "summary.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
