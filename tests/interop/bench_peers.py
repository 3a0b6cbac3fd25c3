"""Lockstep steps/s over DDS with extra peers on /scan and /odom: none, ten subscriber
participants that read everything (polling every 1 ms, or every 10 ms as a 100 Hz rclpy
timer would, which leaves the two cores to the nodes), and one that stalls (SIGSTOPped after matching). The
client is the ros2-client bench (`cargo bench -p sim_stub --bench lockstep_dds --attach`).
A benchmark, not a test:

    .venv/bin/python tests/interop/bench_peers.py [STEPS] [ROUNDS]
"""

import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from conftest import ROOT, Node, binary, random_domain  # noqa: E402


def run(steps, subscribers, stall, poll_ms=1):
    domain = random_domain()
    logs = Path(tempfile.mkdtemp())
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--domain-id", domain], domain,
               logs / "sim.log")
    peers = None
    try:
        if subscribers:
            args = [sys.executable, HERE / "subscribers.py", domain, subscribers, "--poll-ms", poll_ms] + \
                (["--stall"] if stall else [])
            peers = Node(args, domain, logs / "peers.log")
            peers.wait_for_output("ready", 30)
            if stall:
                os.kill(peers.proc.pid, signal.SIGSTOP)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG="error")
        done = subprocess.run(["cargo", "bench", "-q", "-p", "sim_stub", "--bench", "lockstep_dds", "--", str(steps),
                               "--attach"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
        m = re.search(r"= (\d+) steps/s; command-to-scan p50 ([\d.]+\S+) p99 ([\d.]+\S+)", done.stdout)
        if not m:
            print(done.stdout[-1500:], done.stderr[:1500], peers.output() if peers else "", file=sys.stderr)
            return "failed", "", ""
        return m.groups()
    finally:
        if peers:
            os.kill(peers.proc.pid, signal.SIGCONT)
            peers.stop(signal.SIGKILL)
        sim.stop()


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    for _ in range(rounds):
        for name, n, stall, poll in [("no extra peers", 0, False, 1), ("10 subscribers reading", 10, False, 1),
                                     ("10 subscribers polling at 100 Hz", 10, False, 10),
                                     ("1 stalled reliable subscriber", 1, True, 1)]:
            rate, p50, p99 = run(steps, n, stall, poll)
            print(f"{name:32s} {rate:>6} steps/s  p50 {p50}  p99 {p99}", flush=True)


if __name__ == "__main__":
    main()
