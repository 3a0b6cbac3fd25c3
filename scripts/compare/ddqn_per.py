"""Double DQN with prioritized replay on pernav_gym, in one PyTorch file, CleanRL-style
(after CleanRL's dqn.py): the algorithm reads top to bottom, and the settings are the
learner's `tuned` profile, so this is `learner train` rewritten by a Python user.

    .venv/bin/python scripts/compare/ddqn_per.py --seed 0 --output runs/cleanrl/0

Writes `metrics.csv` (one row per validation), `best/` and `checkpoint/` (pernav
checkpoints, for `learner eval` and `learner drive`) and `summary.json`.
"""

import collections
import json
import random
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from pernav_gym import NavigateVectorEnv
from pernav_gym.export import save_checkpoint, torch_layers
from gymnasium.vector import AutoresetMode

import common


def parse_args():
    p = common.parser(__doc__)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--buffer-size", type=int, default=100_000)
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--learning-starts", type=int, default=500)
    p.add_argument("--replay-ratio", type=float, default=0.25, help="gradient steps per environment step")
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--n-step", type=int, default=3)
    p.add_argument("--learning-rate", type=float, default=5e-4)
    p.add_argument("--learning-rate-end", type=float, default=5e-5)
    p.add_argument("--target-update-every", type=int, default=250, help="gradient steps between hard copies")
    p.add_argument("--grad-clip-norm", type=float, default=10.0)
    p.add_argument("--start-e", type=float, default=1.0)
    p.add_argument("--end-e", type=float, default=0.05)
    p.add_argument("--exploration-steps", type=int, default=50_000)
    p.add_argument("--alpha", type=float, default=0.6, help="PER priority exponent")
    p.add_argument("--beta-start", type=float, default=0.4, help="PER importance-sampling exponent, annealed to 1")
    p.add_argument("--per-epsilon", type=float, default=1e-3)
    p.add_argument("--hidden", type=int, default=512)
    return p.parse_args()


class QNetwork(nn.Module):
    """The paper's network: two fully connected layers of 512 with ReLU, one Q per action."""

    def __init__(self, obs_size, actions, hidden):
        super().__init__()
        self.layers = nn.Sequential(nn.Linear(obs_size, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                    nn.Linear(hidden, actions))

    def forward(self, x):
        return self.layers(x)


class PrioritizedReplayBuffer:
    """Proportional PER (Schaul et al. 2016): P(i) = p_i^α / Σ_k p_k^α, weights
    w_i = (N · P(i))^−β / max_j w_j. The sum is a cumulative sum over the buffer, which
    numpy does in microseconds at 100,000 slots; pernav's Rust buffer is a sum tree."""

    def __init__(self, capacity, obs_size, alpha, epsilon):
        self.capacity, self.alpha, self.epsilon = capacity, alpha, epsilon
        self.obs = np.zeros((capacity, obs_size), np.float32)
        self.next_obs = np.zeros((capacity, obs_size), np.float32)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)  # the n-step return R_t^(n)
        self.discounts = np.zeros(capacity, np.float32)  # γ^n, or 0 where the episode terminated
        self.priorities = np.zeros(capacity, np.float64)  # p_i^α
        self.max_priority, self.size, self.next = 1.0, 0, 0

    def add(self, obs, action, ret, next_obs, discount):
        i = self.next
        self.obs[i], self.actions[i], self.rewards[i], self.next_obs[i], self.discounts[i] = (
            obs, action, ret, next_obs, discount)
        self.priorities[i] = self.max_priority  # new transitions are replayed at least once
        self.next, self.size = (i + 1) % self.capacity, min(self.size + 1, self.capacity)

    def sample(self, batch, beta, rng):
        p = self.priorities[: self.size]
        cumulative = np.cumsum(p)
        # Stratified: one draw from each of `batch` equal slices of the total mass.
        targets = (np.arange(batch) + rng.random(batch)) * cumulative[-1] / batch
        idx = np.minimum(np.searchsorted(cumulative, targets, side="right"), self.size - 1)
        probs = p[idx] / cumulative[-1]
        weights = (self.size * probs) ** -beta
        weights /= weights.max()
        return idx, weights.astype(np.float32)

    def update(self, idx, td_errors):
        p = (np.abs(td_errors) + self.epsilon) ** self.alpha
        self.priorities[idx] = p
        self.max_priority = max(self.max_priority, float(p.max()))


def linear(start, end, duration, t):
    return end if duration <= 0 else start + (end - start) * min(t / duration, 1.0)


def masked(values, mask):
    """Q-values with the shield's forbidden actions at −∞ (all allowed when it forbids all)."""
    mask = mask | ~mask.any(axis=1, keepdims=True)
    return np.where(mask, values, -np.inf)


def main():
    args = parse_args()
    torch.set_num_threads(args.threads)
    # As the learner does: denormal gradients and Adam moments otherwise slow the CPU's steps.
    torch.set_flush_denormal(True)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    args.output.mkdir(parents=True, exist_ok=True)

    env_kwargs = common.env_kwargs(args)
    # N worlds; the ending step starts the next episode and hands back the last observation.
    envs = NavigateVectorEnv(args.num_envs, **env_kwargs, autoreset_mode=AutoresetMode.SAME_STEP, threads=1)
    validation = common.probes(env_kwargs)
    probe = validation[0]
    n_obs, n_actions = envs.single_observation_space.shape[0], envs.single_action_space.n

    q = QNetwork(n_obs, n_actions, args.hidden)
    q_target = QNetwork(n_obs, n_actions, args.hidden)
    q_target.load_state_dict(q.state_dict())
    optimizer = torch.optim.Adam(q.parameters(), lr=args.learning_rate)
    rb = PrioritizedReplayBuffer(args.buffer_size, n_obs, args.alpha, args.per_epsilon)
    # The last n steps of each world, for n-step returns.
    windows = [collections.deque() for _ in range(args.num_envs)]
    discount_n = args.gamma ** args.n_step
    vector_steps = args.total_timesteps // args.num_envs
    total_updates = int(args.total_timesteps * args.replay_ratio)

    obs, infos = envs.reset(seed=args.seed)
    masks = infos["action_mask"]
    global_step, updates, credit, train_time = 0, 0, 0.0, 0.0
    best, rows, losses = -1.0, [], []
    next_eval = args.eval_every
    start = time.perf_counter()
    for _ in range(vector_steps):
        # ε-greedy under the shield: a random allowed action, or the best allowed one.
        epsilon = linear(args.start_e, args.end_e, args.exploration_steps, global_step)
        with torch.no_grad():
            values = masked(q(torch.as_tensor(obs)).numpy(), masks)
        greedy = values.argmax(axis=1)
        allowed = np.isfinite(values)
        random_actions = np.array([rng.choice(np.flatnonzero(a)) for a in allowed])
        actions = np.where(rng.random(args.num_envs) < epsilon, random_actions, greedy)

        next_obs, rewards, terminations, truncations, infos = envs.step(actions)
        global_step += args.num_envs

        # n-step transitions: R = Σ_{k<n} γ^k r_{t+k}, bootstrapped from s_{t+n} with γ^n
        # (no bootstrap after a terminal step; a timeout bootstraps from its last observation).
        for i in range(args.num_envs):
            done = terminations[i] or truncations[i]
            real_next = infos["final_obs"][i] if done else next_obs[i]
            windows[i].append((obs[i], actions[i], rewards[i]))
            if len(windows[i]) == args.n_step or done:
                while windows[i]:
                    ret = sum(args.gamma ** k * r for k, (_, _, r) in enumerate(windows[i]))
                    o, a, _ = windows[i][0]
                    discount = 0.0 if terminations[i] else args.gamma ** len(windows[i])
                    rb.add(o, a, ret, real_next, discount)
                    windows[i].popleft()
                    if not done:
                        break
        obs, masks = next_obs, infos["action_mask"]

        credit += args.num_envs * args.replay_ratio
        if global_step >= args.learning_starts:
            t0 = time.perf_counter()
            while credit >= 1.0:
                credit -= 1.0
                beta = linear(args.beta_start, 1.0, total_updates, updates)
                idx, weights = rb.sample(args.batch_size, beta, rng)
                o, a = torch.as_tensor(rb.obs[idx]), torch.as_tensor(rb.actions[idx])
                r, d = torch.as_tensor(rb.rewards[idx]), torch.as_tensor(rb.discounts[idx])
                o2 = torch.as_tensor(rb.next_obs[idx])
                with torch.no_grad():
                    # Double DQN (eq. 5): the online network picks a', the target network rates it.
                    best_next = q(o2).argmax(dim=1, keepdim=True)
                    y = r + d * q_target(o2).gather(1, best_next).squeeze(1)
                q_sa = q(o).gather(1, a[:, None]).squeeze(1)
                td = y - q_sa
                # Huber loss weighted by the importance-sampling weights (eq. 7).
                loss = (torch.as_tensor(weights) * F.smooth_l1_loss(q_sa, y, reduction="none")).mean()
                for group in optimizer.param_groups:
                    group["lr"] = linear(args.learning_rate, args.learning_rate_end, total_updates, updates)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(q.parameters(), args.grad_clip_norm)
                optimizer.step()
                rb.update(idx, td.detach().numpy())
                updates += 1
                losses.append(float(loss))
                if updates % args.target_update_every == 0:
                    q_target.load_state_dict(q.state_dict())
            train_time += time.perf_counter() - t0
        else:
            credit = 0.0

        if global_step >= next_eval or global_step >= vector_steps * args.num_envs:
            next_eval += args.eval_every
            wall = time.perf_counter() - start
            success = common.validate(q, validation, args.seed, args.eval_trials)
            start += time.perf_counter() - start - wall  # validation time is not training time
            rows.append((global_step, updates, success, round(wall, 2)))
            print(f"step {global_step} updates {updates} validation {success:.0f} % wall {wall:.1f} s", flush=True)
            if success >= best:  # later policies win ties: they have trained longer
                best = success
                save_checkpoint(args.output / "best", torch_layers(q.layers), probe.config, algorithm="ddqn",
                                target_layers=torch_layers(q_target.layers), env_steps=global_step, updates=updates,
                                wall_time=wall)

    wall = time.perf_counter() - start
    save_checkpoint(args.output / "checkpoint", torch_layers(q.layers), probe.config, algorithm="ddqn",
                    target_layers=torch_layers(q_target.layers), env_steps=global_step, updates=updates,
                    wall_time=wall)
    (args.output / "metrics.csv").write_text(
        "env_steps,updates,success_rate,wall_time\n" + "".join(f"{a},{b},{c},{d}\n" for a, b, c, d in rows))
    summary = {"env_steps": global_step, "updates": updates, "wall_time": wall,
               "update_time": train_time / max(updates, 1), "best_validation": best}
    (args.output / "summary.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
