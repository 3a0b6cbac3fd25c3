"""Lockstep steps/s over DDS with extra peers on /scan and /odom: none, ten subscriber
participants that read everything (polling every 1 ms, or every 10 ms as a 100 Hz rclpy
timer would, or every 1 ms under SCHED_IDLE, where they get only the CPU the nodes leave),
and one that stalls (SIGSTOPped after matching). The last two rows pin sim_stub and the
client to core 0 and the subscribers to core 1, without and with the ten readers: the
readers then take no CPU from the nodes, as on another machine, so the ratio between those
two rows is the nodes' own cost of serving them; the third pinned row has the readers
announce no multicast locator, so sim_stub sends each its own unicast copy. The client is the
ros2-client bench (`cargo bench -p sim_stub --bench lockstep_dds --attach`). Each row also
gives the CPU time per 1,000 steps of sim_stub, of the client and of the subscribers'
process, so the nodes' own cost of serving more readers shows apart from the CPU the
readers take from them on a two-core machine. A benchmark, not a test:

    .venv/bin/python tests/interop/bench_peers.py [STEPS] [ROUNDS] [ROWS]

ROWS picks the rows whose name contains it ("core" for the pinned ones).
"""

import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from conftest import ROOT, Node, binary, random_domain  # noqa: E402


def cpu_seconds(pid):
    """User + system CPU time of a live process and its threads."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def children_cpu():
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def lockstep_client(steps, env, cpu, prefix=()):
    """Runs the ros2-client lockstep client for `steps` against the simulator already on
    the domain `env` names; gives (steps/s, p50, p99, CPU s per 1000 steps of each process
    `cpu()` reads) or None, and the finished process. `prefix` goes before the command
    (a `taskset`)."""
    before = cpu()
    done = subprocess.run([*prefix, "cargo", "bench", "-q", "-p", "sim_stub", "--bench", "lockstep_dds", "--",
                           str(steps), "--attach"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    after = cpu()
    m = re.search(r"= (\d+) steps/s; command-to-scan p50 ([\d.]+\S+) p99 ([\d.]+\S+)", done.stdout)
    if not m:
        return None, done
    per_1000 = " / ".join(f"{(a - b) * 1000 / steps:.2f}" for a, b in zip(after, before))
    return (*m.groups(), per_1000), done


def run(steps, subscribers, stall, poll_ms=1, idle=False, pin=False, unicast=False):
    domain = random_domain()
    logs = Path(tempfile.mkdtemp())
    nodes_core, peers_core = (["taskset", "-c", "0"], ["taskset", "-c", "1"]) if pin else ([], [])
    sim = Node([*nodes_core, binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--domain-id", domain],
               domain, logs / "sim.log")
    peers = None
    try:
        if subscribers:
            args = [*peers_core, sys.executable, HERE / "subscribers.py", domain, subscribers, "--poll-ms", poll_ms] + \
                (["--stall"] if stall else []) + (["--idle"] if idle else []) + \
                (["--unicast"] if unicast else [])
            peers = Node(args, domain, logs / "peers.log")
            peers.wait_for_output("ready", 30)
            if stall:
                os.kill(peers.proc.pid, signal.SIGSTOP)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG="error")
        def cpu():  # sim_stub, the client (with cargo's start), the subscribers
            return cpu_seconds(sim.proc.pid), children_cpu(), cpu_seconds(peers.proc.pid) if peers else 0.0

        row, done = lockstep_client(steps, env, cpu, nodes_core)
        if row is None:
            print(done.stdout[-1500:], done.stderr[:1500], peers.output() if peers else "", file=sys.stderr)
            return "failed", "", "", ""
        return row
    finally:
        if peers:
            os.kill(peers.proc.pid, signal.SIGCONT)
            peers.stop(signal.SIGKILL)
        sim.stop()


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 2
    only = sys.argv[3] if len(sys.argv) > 3 else ""  # a substring of the rows to run
    rows = [("no extra peers", 0, False, 1, False, False, False),
            ("10 subscribers reading", 10, False, 1, False, False, False),
            ("10 subscribers polling at 100 Hz", 10, False, 10, False, False, False),
            ("10 subscribers reading, SCHED_IDLE", 10, False, 1, True, False, False),
            ("1 stalled reliable subscriber", 1, True, 1, False, False, False),
            ("no extra peers, nodes on core 0", 0, False, 1, False, True, False),
            ("10 subscribers on core 1, nodes on 0", 10, False, 1, False, True, False),
            ("10 unicast subscribers on core 1", 10, False, 1, False, True, True)]
    for _ in range(rounds):
        for name, n, stall, poll, idle, pin, unicast in rows:
            if only not in name:
                continue
            rate, p50, p99, cpu = run(steps, n, stall, poll, idle, pin, unicast)
            print(f"{name:36s} {rate:>6} steps/s  p50 {p50}  p99 {p99}  CPU s/1000 steps (sim/client/peers) {cpu}",
                  flush=True)


if __name__ == "__main__":
    main()
