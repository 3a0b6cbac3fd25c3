"""Extra subscribers to /scan and /odom, as other nodes on a lab network would be: N DDS
participants (PyPI cyclonedds), each with a reliable reader on rt/scan and rt/odom. They
read everything, or, with --stall, never read at all (a stalled process: the same as
SIGSTOP, which the caller may also send).

    python subscribers.py DOMAIN N [--stall] [--best-effort] [--poll-ms MS] [--idle] [--unicast]

They poll every MS milliseconds (default 1: every sample read at once, at the price of a
busy Python process; 10 is a typical rclpy spin on a 100 Hz timer, and leaves the cores to
the nodes under test). With --idle the process and its threads run under SCHED_IDLE: they
get the CPU only when the nodes leave it, as if they ran on another machine. With --unicast
their readers announce no multicast locator (Cyclone's `AllowMulticast: spdp`), so a
writer sends each of them its own copy of every sample, as to readers on other hosts
behind a network without multicast.
"""

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # conftest, for peer

from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from peer import BEST_EFFORT, RELIABLE  # noqa: E402
from ros_types import LaserScan, Odometry  # noqa: E402


def main():
    domain, n = int(sys.argv[1]), int(sys.argv[2])
    stall = "--stall" in sys.argv
    qos = BEST_EFFORT if "--best-effort" in sys.argv else RELIABLE
    poll = float(sys.argv[sys.argv.index("--poll-ms") + 1]) / 1000 if "--poll-ms" in sys.argv else 0.001
    if "--idle" in sys.argv:
        # Before any participant exists, so Cyclone's threads inherit it.
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    if "--unicast" in sys.argv:
        os.environ["CYCLONEDDS_URI"] = \
            "<CycloneDDS><Domain><General><AllowMulticast>spdp</AllowMulticast></General></Domain></CycloneDDS>"
    readers = []
    for _ in range(n):
        dp = DomainParticipant(domain)
        readers.append(DataReader(dp, Topic(dp, "rt/scan", LaserScan), qos=qos))
        readers.append(DataReader(dp, Topic(dp, "rt/odom", Odometry), qos=qos))
    end = time.monotonic() + 20
    while time.monotonic() < end and not all(r.get_matched_publications() for r in readers):
        time.sleep(0.05)
    print("ready", flush=True)
    while True:
        if not stall:
            for r in readers:
                r.take(N=100)
        time.sleep(poll if not stall else 1.0)


if __name__ == "__main__":
    main()
