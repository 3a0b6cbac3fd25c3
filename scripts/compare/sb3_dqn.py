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

import json
import time

import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger

from pernav_gym import NavigateEnv
from pernav_gym.export import save_checkpoint, sb3_layers

import common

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


class Validation(BaseCallback):
    """Every `every` environment steps: validate, keep the best as a pernav checkpoint."""

    def __init__(self, args, validation):
        super().__init__()
        self.args, self.validation, self.next, self.best, self.rows = args, validation, args.eval_every, -1.0, []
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
        success = common.validate(self.model.q_net, self.validation, self.args.seed, self.args.eval_trials)
        updates = int(self.model._n_updates)
        self.rows.append((self.num_timesteps, updates, success, round(wall, 2)))
        print(f"step {self.num_timesteps} updates {updates} validation {success:.0f} % wall {wall:.1f} s", flush=True)
        if success >= self.best:
            self.best = success
            self.save("best", wall)
        self.paused += time.perf_counter() - t0

    def save(self, name, wall):
        save_checkpoint(self.args.output / name, sb3_layers(self.model), self.validation[0].config, algorithm="dqn",
                        target_layers=[(m.weight.detach().numpy(), m.bias.detach().numpy())
                                       for m in self.model.q_net_target.q_net if isinstance(m, torch.nn.Linear)],
                        env_steps=self.num_timesteps, updates=int(self.model._n_updates), wall_time=wall)


def main():
    p = common.parser(__doc__)
    p.add_argument("--preset", choices=sorted(PRESETS), default="defaults")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    args.output.mkdir(parents=True, exist_ok=True)
    preset = PRESETS[args.preset]
    if args.preset == "tuned":
        torch.set_flush_denormal(True)  # as the learner does

    env_kwargs = common.env_kwargs(args)
    env = make_vec_env(NavigateEnv, n_envs=preset["n_envs"], seed=args.seed, env_kwargs=env_kwargs)
    validation = common.probes(env_kwargs)
    model = DQN("MlpPolicy", env, seed=args.seed, device="cpu", **preset["kwargs"])
    model.set_logger(Logger(None, []))  # SB3's own would leave an empty /tmp/SB3-<time> behind
    callback = Validation(args, validation)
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
