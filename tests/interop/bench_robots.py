"""Lockstep environment steps/s over DDS against the number of robots: one `sim_stub
--robots N` and one `learner train --transport ros2 --robots N` driving all N (one batched
forward pass, every command sent before any answer is awaited), with and without learning
(`replay_ratio` 0.25 as in the `tuned` profile, or no gradient steps at all), beside N
in-process environments doing the same. A benchmark, not a test:

    .venv/bin/python tests/interop/bench_robots.py [STEPS] [N ...]     # default 20000 1 2 4 8 16

Rates are the learner's own "training done" figures (env steps / seconds, validation off).
"""

import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from conftest import Node, binary, random_domain  # noqa: E402

DONE = re.compile(r"training done seconds=([\d.]+) env_steps=(\d+)")


def train(transport, robots, steps, learning, domain=None, log_dir=None):
    args = [binary("learner"), "train", "--world", "paper", "--transport", transport, "--steps", str(steps),
            "--episodes", "0", "--seed", "1", "--output", Path(log_dir) / f"{transport}-{robots}-{learning}",
            "--ros-args", "-p", "eval_every:=0", "-p", "checkpoint_every:=0", "-p", "threads:=1",
            "-p", f"envs:={robots}", "-p", f"ros2.robots:={robots}"]
    if not learning:
        args += ["-p", f"learning_starts:={steps + 1}"]
    env = {"ROS_DOMAIN_ID": str(domain if domain is not None else random_domain()), "RUST_LOG": "info,rustdds=error"}
    done = subprocess.run([str(a) for a in args], env=env, capture_output=True, text=True, timeout=3600)
    m = DONE.search(done.stderr + done.stdout)
    if done.returncode != 0 or not m:
        print(done.stderr[-2000:], file=sys.stderr)
        return float("nan")
    return int(m.group(2)) / float(m.group(1))


def over_dds(robots, steps, learning, log_dir):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--robots", robots, "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, Path(log_dir) / f"sim-{robots}.log")
    try:
        return train("ros2", robots, steps, learning, domain, log_dir)
    finally:
        sim.stop()


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    counts = [int(a) for a in sys.argv[2:]] or [1, 2, 4, 8, 16]
    log_dir = tempfile.mkdtemp()
    print("| robots | DDS, no learning (steps/s) | DDS, learning | in-process, no learning | in-process, learning | "
          "DDS learning ÷ 1 robot |")
    print("|---|---|---|---|---|---|")
    base = None
    for n in counts:
        rates = [over_dds(n, steps, False, log_dir), over_dds(n, steps, True, log_dir),
                 train("inproc", n, steps, False, log_dir=log_dir), train("inproc", n, steps, True, log_dir=log_dir)]
        base = base or rates[1]
        print(f"| {n} | " + " | ".join(f"{r:,.0f}" for r in rates) + f" | {rates[1] / base:.2f}× |", flush=True)


if __name__ == "__main__":
    main()
