"""What one environment step costs an Ape-X actor and its share of sim_stub, in CPU
seconds, with no learner in the loop: one `sim_stub --robots R` and one `learner actor
--robots R --max-steps STEPS`, lockstep on `paper`. With the learner's cost per gradient
step (from bench_robots.py's in-process rows) this gives the projection in the manual (docs/src/scale-out.md).
A benchmark, not a test:

    .venv/bin/python tests/interop/bench_apex_costs.py [STEPS] [ROBOTS ...]    # 20000 1 2 4 8
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from conftest import Node, binary, random_domain  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid):
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime + stime


def measure(robots, steps, work):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--robots", robots, "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, work / f"sim-{robots}.log")
    try:
        sim_before = cpu_seconds(sim.proc.pid)
        start = time.monotonic()
        actor = subprocess.Popen([str(a) for a in [binary("learner"), "actor", "--world", "paper", "--robots", robots,
                                                   "--max-steps", steps, "--domain-id", domain, "--ros-args", "-p",
                                                   "threads:=1"]],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(actor.pid, 0)
        wall = time.monotonic() - start
        sim_cpu = cpu_seconds(sim.proc.pid) - sim_before
    finally:
        sim.stop()
    actor_cpu = usage.ru_utime + usage.ru_stime
    return wall, actor_cpu, sim_cpu, status


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
    counts = [int(a) for a in sys.argv[2:]] or [1, 2, 4, 8]
    work = Path(tempfile.mkdtemp())
    print("| robots per actor | env steps/s | actor CPU µs / step | sim_stub CPU µs / step | both |")
    print("|---|---|---|---|---|")
    for r in counts:
        wall, a, s, status = measure(r, steps, work)
        if status != 0:
            print(f"| {r} | failed ({status}) | | | |")
            continue
        per = lambda x: x / steps * 1e6  # noqa: E731
        print(f"| {r} | {steps / wall:,.0f} | {per(a):.0f} | {per(s):.0f} | {per(a + s):.0f} |", flush=True)


if __name__ == "__main__":
    main()
