"""Environment steps per second from Python: pernav_gym one world (through `gym.make`, as
a user gets it), Gymnasium's SyncVectorEnv over it (a Python loop), NavigateVectorEnv with
1, 16 and 64 worlds (one call, no Python loop), and IR-SIM on the same room
(irsim_paper.yaml). The shield's action masks are computed (as `info["action_mask"]`)
unless the case says otherwise. Random actions, episodes reset as they end; each figure is the median
of `--repeats` runs of `--seconds` each. The Rust loop without Python is
`cargo bench -p learner --bench learner -- gym_vector_step`.

    .venv/bin/python nodes/gym/benches/speed.py [--seconds 3] [--repeats 3] [--json out.json]
"""

import argparse
import json
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import pernav_gym  # noqa: F401  (registers pernav/Navigate-v0)
from pernav_gym import NavigateVectorEnv

HERE = Path(__file__).resolve().parent


def timed(step, seconds):
    """Calls `step` (returning the env steps it took) for `seconds`; env steps per second."""
    n, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < seconds:
        for _ in range(20):
            n += step()
    return n / elapsed


def single(world):
    env = gym.make("pernav/Navigate-v0", world=world)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    n = env.action_space.n

    def step():
        _, _, terminated, truncated, _ = env.step(int(rng.integers(n)))
        if terminated or truncated:
            env.reset()
        return 1
    return step


def sync_vector(world, worlds):
    env = gym.vector.SyncVectorEnv([lambda: gym.make("pernav/Navigate-v0", world=world) for _ in range(worlds)])
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def step():
        env.step(rng.integers(20, size=worlds))
        return worlds
    return step


def vector(world, worlds, threads, masks=True):
    env = NavigateVectorEnv(worlds, world=world, threads=threads, action_masks=masks)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    n = env.single_action_space.n

    def step():
        env.step(rng.integers(n, size=worlds))
        return worlds
    return step


def irsim():
    import irsim as ir

    env = ir.make(str(HERE / "irsim_paper.yaml"), display=False, log_level="ERROR")
    rng = np.random.default_rng(0)

    def step():
        env.step(np.array([[rng.choice([0.055, 0.11, 0.165, 0.22])], [rng.choice([-1.5, -0.75, 0, 0.75, 1.5])]]))
        env.get_lidar_scan()
        if env.done():
            env.reset()
        return 1
    return step


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--world", default="paper")
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    cases = {
        "pernav_gym, gym.make, 1 world": lambda: single(args.world),
        "pernav_gym, SyncVectorEnv (Python loop), 16 worlds": lambda: sync_vector(args.world, 16),
        "pernav_gym, NavigateVectorEnv, 1 world": lambda: vector(args.world, 1, 1),
        "pernav_gym, NavigateVectorEnv, 16 worlds, 1 thread": lambda: vector(args.world, 16, 1),
        "pernav_gym, NavigateVectorEnv, 16 worlds, 2 threads": lambda: vector(args.world, 16, 2),
        "pernav_gym, NavigateVectorEnv, 64 worlds, 1 thread": lambda: vector(args.world, 64, 1),
        "pernav_gym, NavigateVectorEnv, 64 worlds, 2 threads": lambda: vector(args.world, 64, 2),
        "pernav_gym, NavigateVectorEnv, 64 worlds, 2 threads, no masks": lambda: vector(args.world, 64, 2, False),
        "IR-SIM 2.12.0, 1 world (the same room and lidar)": irsim,
    }
    results = {}
    for name, make in cases.items():
        step = make()
        runs = [timed(step, args.seconds) for _ in range(args.repeats)]
        results[name] = {"median": statistics.median(runs), "runs": runs}
        print(f"{name:58s} {statistics.median(runs):10.0f} env steps/s  "
              f"({', '.join(f'{r:.0f}' for r in runs)})", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
