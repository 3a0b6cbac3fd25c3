"""An independent ROS 2 peer on PyPI cyclonedds, acting as rclpy code would: typed readers
and writers on rmw topic names, and service calls in rmw_cyclonedds' wire mapping."""

import math
import random
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from conftest import Node, binary, random_domain  # noqa: F401  (re-exported for the tests)

RELIABLE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(5))
BEST_EFFORT = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
LATCHED = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
              Policy.History.KeepLast(1))
SERVICE = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))


class Peer:
    def __init__(self, domain: int):
        self.dp = DomainParticipant(domain)
        self.topics = {}

    def topic(self, name, cls):
        key = (name, cls)
        if key not in self.topics:
            self.topics[key] = Topic(self.dp, name, cls)
        return self.topics[key]

    def reader(self, name, cls, qos=RELIABLE):
        return DataReader(self.dp, self.topic(name, cls), qos=qos)

    def writer(self, name, cls, qos=RELIABLE):
        return DataWriter(self.dp, self.topic(name, cls), qos=qos)


def wait_for(reader, timeout=10.0, predicate=lambda m: True):
    """The first sample satisfying `predicate` within `timeout` seconds, else None."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for sample in reader.take(N=50):
            if predicate(sample):
                return sample
        time.sleep(0.005)
    return None


def wait_for_match(writer, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if writer.get_matched_subscriptions():
            return True
        time.sleep(0.05)
    return False


class ServiceClient:
    """A cyclone-mapping client: requests on rq/<name>Request, replies on rr/<name>Reply."""

    def __init__(self, peer: Peer, service: str, request_cls, response_cls):
        self.request_cls = request_cls
        self.writer = peer.writer(f"rq/{service}Request", request_cls, SERVICE)
        self.reader = peer.reader(f"rr/{service}Reply", response_cls, SERVICE)
        self.guid = random.SystemRandom().getrandbits(63)
        self.seq = 0

    def ready(self, timeout=10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.writer.get_matched_subscriptions() and self.reader.get_matched_publications():
                return True
            time.sleep(0.05)
        return False

    def call(self, timeout=10.0, **fields):
        self.seq += 1
        self.writer.write(self.request_cls(client_guid=self.guid, sequence_number=self.seq, **fields))
        return wait_for(self.reader, timeout, lambda r: r.client_guid == self.guid and r.sequence_number == self.seq)


def drive_to_one_goal(checkpoint, log_dir, sim_args=(), drive_args=(), command=None):
    """`learner drive --max-goals 1` (or `command`, e.g. `pernav_drive`) against a realtime
    sim_stub on `empty`: waits for the latched goal, asserts drive exits 0 saying so and the
    robot ends within 0.3 m of it; gives back the commands it sent and what drive printed,
    for the caller's own checks."""
    from ros_types import Odometry, PoseStamped, Twist

    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain, *sim_args],
               domain, log_dir / "sim.log")
    peer = Peer(domain)
    goals = peer.reader("rt/goal_pose", PoseStamped, LATCHED)
    odoms = peer.reader("rt/odom", Odometry)
    cmds = peer.reader("rt/cmd_vel", Twist)
    command = command or [binary("learner"), "drive"]
    drive = Node([*command, "--checkpoint", checkpoint, "--max-goals", "1", *drive_args],
                 domain, log_dir / "drive.log")
    try:
        goal = wait_for(goals, 10.0)
        assert goal is not None, sim.output()
        # The slowest of the test-trained policies (scan memory, on its mirror) takes 71 s
        # to its goal alone and passed 120 s once with the suite's other worker beside it.
        drive.proc.wait(timeout=300)
        assert drive.proc.returncode == 0, drive.output()[-3000:]
        assert "goal reached" in drive.output()
        time.sleep(0.3)
        last = None
        for o in odoms.take(N=1000):
            last = o
        assert last is not None, "no odometry after the drive"
        gap = math.hypot(last.pose.pose.position.x - goal.pose.position.x, last.pose.pose.position.y - goal.pose.position.y)
        assert gap < 0.3, f"robot ended {gap:.2f} m from the goal"
        return cmds.take(N=10000), drive.output()
    finally:
        drive.stop()
        sim.stop()


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def stamp(t) -> float:
    return t.sec + t.nanosec * 1e-9
