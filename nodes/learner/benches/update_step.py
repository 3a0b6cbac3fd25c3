"""The learner's DDQN update in PyTorch: same network, batch 64, Huber, Adam, grad clip,
2 threads, 256 random batches in turn (as the Rust bench: one batch fitted thousands of
times drives Adam's moments into denormals). Prints the median over timed runs for
PyTorch out of the box (for-loop Adam, denormals on), and with what the Rust learner does:
`Adam(fused=True)` (the kernel it calls) and `torch.set_flush_denormal(True)`.

    .venv/bin/python nodes/learner/benches/update_step.py
"""
import os
import subprocess
import sys
import time

import torch

THREADS = int(os.environ.get("BENCH_THREADS", "2"))  # as the Rust bench reads it
torch.set_num_threads(THREADS)
torch.set_flush_denormal(sys.argv[2:3] == ["flush"])
torch.manual_seed(0)
B, BATCHES = 64, 256


def net():
    return torch.nn.Sequential(torch.nn.Linear(17, 512), torch.nn.ReLU(), torch.nn.Linear(512, 512), torch.nn.ReLU(),
                               torch.nn.Linear(512, 25))


batches = [(torch.rand(B, 17), torch.rand(B, 17), torch.randint(0, 25, (B, 1)), torch.rand(B),
            (torch.rand(B) < 0.02).float(), torch.ones(B)) for _ in range(BATCHES)]


def bench(fused, flush):
    online, target = net(), net()
    target.load_state_dict(online.state_dict())
    opt = torch.optim.Adam(online.parameters(), lr=5e-4, fused=fused)

    def update(obs, next_obs, actions, rewards, terminals, weights):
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

    for k in range(200):
        update(*batches[k % BATCHES])
    runs = []
    for _ in range(7):
        t = time.perf_counter()
        for k in range(500):
            update(*batches[k % BATCHES])
        runs.append((time.perf_counter() - t) / 500)
    runs.sort()
    name = ("fused Adam" if fused else "default Adam") + (", flush denormals" if flush else "")
    print(f"pytorch ddqn update (batch 64, {THREADS} threads, {name}): median {runs[3] * 1e6:.0f} us = "
          f"{1 / runs[3]:.0f} updates/s (min {runs[0] * 1e6:.0f}, max {runs[-1] * 1e6:.0f})")


# One process per variant: the flush-denormal flag is per thread, and libtorch's OpenMP
# workers take it from the thread that starts them, at the first parallel region.
if len(sys.argv) == 3:
    bench(fused=sys.argv[1] == "fused", flush=sys.argv[2] == "flush")
else:
    for fused in ("loop", "fused"):
        for flush in ("keep", "flush"):
            subprocess.run([sys.executable, __file__, fused, flush], check=True)
