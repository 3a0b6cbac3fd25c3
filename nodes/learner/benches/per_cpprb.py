"""PyPI cpprb's PrioritizedReplayBuffer at 10^6 capacity: sample(64) + update_priorities,
the same operation as the learner bench's per_sample64_update_1e6.

    pip install --target /tmp/cpprb cpprb && PYTHONPATH=/tmp/cpprb .venv/bin/python nodes/learner/benches/per_cpprb.py
"""
import time

import numpy as np
from cpprb import PrioritizedReplayBuffer

N, OBS = 1_000_000, 17
rb = PrioritizedReplayBuffer(N, {"obs": {"shape": OBS}, "act": {}, "rew": {}, "next_obs": {"shape": OBS}, "done": {}},
                             alpha=0.6)
chunk = 100_000
for _ in range(N // chunk):
    rb.add(obs=np.random.rand(chunk, OBS), act=np.zeros(chunk), rew=np.random.rand(chunk),
           next_obs=np.random.rand(chunk, OBS), done=np.zeros(chunk))
td = np.random.rand(64) * 2
runs = []
for _ in range(7):
    t = time.perf_counter()
    for _ in range(2000):
        s = rb.sample(64, beta=0.5)
        rb.update_priorities(s["indexes"], td)
    runs.append((time.perf_counter() - t) / 2000)
runs.sort()
print(f"cpprb PER sample(64)+update at 1e6: median {runs[3] * 1e6:.1f} us (min {runs[0] * 1e6:.1f}, max {runs[-1] * 1e6:.1f})")
