"""The learner's DDQN update in PyTorch: same network, batch 64, Huber, Adam, grad clip,
2 threads. Prints the median over timed runs.

    .venv/bin/python nodes/learner/benches/update_step.py
"""
import time

import torch

torch.set_num_threads(2)
torch.manual_seed(0)


def net():
    return torch.nn.Sequential(torch.nn.Linear(17, 512), torch.nn.ReLU(), torch.nn.Linear(512, 512), torch.nn.ReLU(),
                               torch.nn.Linear(512, 25))


online, target = net(), net()
target.load_state_dict(online.state_dict())
opt = torch.optim.Adam(online.parameters(), lr=5e-4)
B = 64
obs, next_obs = torch.rand(B, 17), torch.rand(B, 17)
actions = torch.randint(0, 25, (B, 1))
rewards, terminals, weights = torch.rand(B), (torch.rand(B) < 0.02).float(), torch.ones(B)


def update():
    with torch.no_grad():
        a_star = online(next_obs).argmax(1, keepdim=True)  # eq. 3: online selects
        y = rewards + 0.99 * (1 - terminals) * target(next_obs).gather(1, a_star).squeeze(1)
    q = online(obs).gather(1, actions).squeeze(1)
    loss = (torch.nn.functional.huber_loss(q, y, reduction="none") * weights).mean()
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(online.parameters(), 10.0)
    opt.step()
    return (y - q).detach()


for _ in range(200):
    update()
runs = []
for _ in range(7):
    t = time.perf_counter()
    for _ in range(500):
        update()
    runs.append((time.perf_counter() - t) / 500)
runs.sort()
print(f"pytorch ddqn update (batch 64, 2 threads): median {runs[3] * 1e6:.0f} us = {1 / runs[3]:.0f} updates/s "
      f"(min {runs[0] * 1e6:.0f}, max {runs[-1] * 1e6:.0f})")
