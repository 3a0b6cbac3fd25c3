"""Lockstep over DDS with an rclpy client (rmw_fastrtps_cpp): the same measurement as
`cargo bench -p sim_stub --bench lockstep_dds` (ros2-client), from Python. Starts the
release sim_stub on a random domain, then times N command → scan round trips (the scan
whose stamp follows the command). A benchmark, not a test:

    V=$(scripts/bootstrap-ros jazzy)
    env -u _ROS_WHEELS_BOOTSTRAP_COMPLETE $V/bin/python tests/rclpy/bench_lockstep.py [STEPS]
"""

import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from geometry_msgs.msg import Twist  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import LaserScan  # noqa: E402

from conftest import Node, binary, random_domain  # noqa: E402
from rclpy_peer import DISTRO, Ros, stamp  # noqa: E402


def main():
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    domain = random_domain()
    log = Path(tempfile.mkdtemp()) / "sim_stub.log"
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep"], domain, log)
    r = Ros(domain, name="lockstep_bench")
    try:
        scans = r.collect(LaserScan, "/scan", QoSProfile(depth=5))  # reliable, as the learner reads it
        cmd = r.node.create_publisher(Twist, "/cmd_vel", 1)
        deadline = time.monotonic() + 20
        while not scans:
            assert time.monotonic() < deadline, "sim_stub not discovered"
            cmd.publish(Twist())
            r.spin_for(0.2)
        last = stamp(scans[-1].header.stamp)
        latencies = []
        msg = Twist()
        started = time.perf_counter()
        for _ in range(steps):
            t = time.perf_counter()
            cmd.publish(msg)
            while stamp(scans[-1].header.stamp) <= last:
                r.executor.spin_once(timeout_sec=1.0)
            last = stamp(scans[-1].header.stamp)
            latencies.append(time.perf_counter() - t)
        elapsed = time.perf_counter() - started
        q = statistics.quantiles(latencies, n=100)
        print(f"rclpy ({DISTRO}, rmw_fastrtps_cpp) lockstep: {steps} steps in {elapsed:.2f} s = "
              f"{steps / elapsed:.0f} steps/s; command-to-scan p50 {q[49] * 1e6:.0f} µs, p99 {q[98] * 1e6:.0f} µs")
    finally:
        r.close()
        sim.stop()


if __name__ == "__main__":
    main()
