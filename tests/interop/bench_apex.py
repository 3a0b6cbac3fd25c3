"""Ape-X over DDS on this machine: DDQN+PER (`tuned`) on `paper`, the learner fed by
1, 2, 4, 8 `learner actor` processes, each driving ROBOTS robots of one `sim_stub --robots`
(lockstep), against the same budget trained in-process. Per run: environment steps/s while
the actors were collecting, gradient steps/s, wall time to the first 95 % validation and the
best validation, and the weights' age. A benchmark, not a test:

    .venv/bin/python tests/interop/bench_apex.py [STEPS] [ROBOTS] [ACTORS ...]   # 100000 2 1 2 4 8
"""

import csv
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from conftest import Node, binary, random_domain  # noqa: E402

DONE = re.compile(r"training done seconds=([\d.]+) env_steps=(\d+) updates=(\d+)")
AGE = re.compile(r"learner done.*stale_p50=(\d+) stale_p99=\d+ stale_max=(\d+)")
COMMON = ["--world", "paper", "--ros-args", "-p", "threads:=1", "-p", "eval_every:=100", "-p", "eval_trials:=50"]


def validation(run):
    rows = list(csv.DictReader(open(run / "validation.csv")))
    first95 = next((float(r["wall_time"]) for r in rows if float(r["success_rate"]) >= 95), None)
    return first95, max(float(r["success_rate"]) for r in rows)


def apex(actors, robots, steps, work):
    domain = random_domain()
    run = work / f"apex-{actors}"
    nodes = [Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--robots", actors * robots,
                   "--domain-id", domain, "--ros-args", "-p", "control_period:=0.25"], domain, work / f"sim-{actors}.log")]
    try:
        for i in range(actors):
            nodes.append(Node([binary("learner"), "actor", "--index", i, "--actors", actors, "--robots", robots,
                               "--first-robot", i * robots, "--domain-id", domain, *COMMON], domain,
                              work / f"actor-{actors}-{i}.log"))
        start = time.monotonic()
        learner = subprocess.run([str(a) for a in [binary("learner"), "train", "--transport", "actors", "--steps", steps,
                                  "--episodes", 0, "--output", run, "--domain-id", domain, *COMMON]],
                                 capture_output=True, text=True, timeout=7200)
        wall = time.monotonic() - start
    finally:
        for n in reversed(nodes):
            n.stop()
    log = learner.stderr + learner.stdout
    m = DONE.search(log)
    if learner.returncode != 0 or not m:
        print(log[-2000:], file=sys.stderr)
        return None
    seconds, env_steps, updates = float(m.group(1)), int(m.group(2)), int(m.group(3))
    # Collection ends at the budget; the learner then takes the gradient steps still owed.
    rows = list(csv.DictReader(open(run / "metrics.csv")))
    ages = [(int(a), int(b)) for a, b in AGE.findall(log)]
    first95, best = validation(run)
    return dict(wall=wall, seconds=seconds, env_steps=env_steps, updates=updates, episodes=len(rows),
                first95=first95, best=best, age_p50=max((a for a, _ in ages), default=0),
                age_max=max((b for _, b in ages), default=0))


def inproc(envs, steps, work):
    run = work / f"inproc-{envs}"
    start = time.monotonic()
    done = subprocess.run([str(a) for a in [binary("learner"), "train", "--steps", steps, "--episodes", 0,
                                             "--envs", envs, "--output", run, *COMMON]],
                          capture_output=True, text=True, timeout=7200)
    m = DONE.search(done.stderr + done.stdout)
    first95, best = validation(run)
    return dict(wall=time.monotonic() - start, seconds=float(m.group(1)), env_steps=int(m.group(2)),
                updates=int(m.group(3)), first95=first95, best=best)


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 100000
    robots = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    counts = [int(a) for a in sys.argv[3:]] or [1, 2, 4, 8]
    work = Path(tempfile.mkdtemp())
    print("| run | robots | train s | env steps/s | updates/s | first 95 % validation (s) | best validation % | "
          "weights age p50 / max (versions) |")
    print("|---|---|---|---|---|---|---|---|")
    r = inproc(16, steps, work)
    print(f"| in-process, 16 envs | 16 | {r['seconds']:.0f} | {r['env_steps'] / r['seconds']:,.0f} | "
          f"{r['updates'] / r['seconds']:,.0f} | {r['first95'] or '–'} | {r['best']:.0f} | – |", flush=True)
    for a in counts:
        r = apex(a, robots, steps, work)
        if r is None:
            print(f"| {a} actors | {a * robots} | failed | | | | | |", flush=True)
            continue
        print(f"| {a} actor{'s' if a > 1 else ''} × {robots} robots | {a * robots} | {r['seconds']:.0f} | "
              f"{r['env_steps'] / r['seconds']:,.0f} | {r['updates'] / r['seconds']:,.0f} | {r['first95'] or '–'} | "
              f"{r['best']:.0f} | {r['age_p50']} / {r['age_max']} |", flush=True)
    print(f"\nlogs and runs: {work}")


if __name__ == "__main__":
    main()
