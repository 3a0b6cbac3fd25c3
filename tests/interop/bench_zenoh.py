"""Lockstep steps/s on Zenoh against DDS, in one run: sim_stub and the ros2-client lockstep
client (`cargo bench -p sim_stub --bench lockstep_dds --attach`, which opens its context on
the middleware RMW_IMPLEMENTATION names) on each middleware in turn, Zenoh through a
router on a free port (scripts/zenoh-router). Each row gives the CPU time per 1,000 steps
of sim_stub, the client and the router. A benchmark, not a test:

    .venv/bin/python tests/interop/bench_zenoh.py [STEPS] [ROUNDS]
"""

import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from bench_peers import children_cpu, cpu_seconds, lockstep_client  # noqa: E402
from conftest import ROOT, Node, binary, random_domain  # noqa: E402
from test_zenoh import free_port  # noqa: E402


def run(steps, zenoh_env):
    domain = random_domain()
    logs = Path(tempfile.mkdtemp())
    env = dict(zenoh_env or {})
    router_pid = env.pop("router_pid", None)
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--domain-id", domain], domain,
               logs / "sim.log", env=env)
    try:
        bench_env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG="error", **env)

        def cpu():
            return cpu_seconds(sim.proc.pid), children_cpu(), cpu_seconds(router_pid) if router_pid else 0.0

        row, done = lockstep_client(steps, bench_env, cpu)
        if row is None:
            print(done.stdout[-1500:], done.stderr[-1500:], sim.output()[-1500:], file=sys.stderr)
            return "failed", "", "", ""
        return row
    finally:
        sim.stop()


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    logs = Path(tempfile.mkdtemp())
    router = Node([ROOT / "scripts/zenoh-router", "--listen", endpoint], 0, logs / "router.log")
    try:
        assert router.wait_for_output("listening on", 20.0), router.output()
        zenoh = {"RMW_IMPLEMENTATION": "rmw_zenoh_cpp", "ZENOH_CONFIG_OVERRIDE": f'connect/endpoints=["{endpoint}"]'}
        for _ in range(rounds):
            for name, env in [("DDS (rustdds)", None), ("Zenoh (through a router)", {**zenoh,
                                                                                      "router_pid": router.proc.pid})]:
                rate, p50, p99, cpu = run(steps, env)
                print(f"{name:26s} {rate:>6} steps/s  p50 {p50}  p99 {p99}  "
                      f"CPU s/1000 steps (sim/client/router) {cpu}", flush=True)
    finally:
        router.stop()


if __name__ == "__main__":
    main()
