"""Real ROS 2 on the other end: an rclpy node (rmw_fastrtps_cpp, from PyPI) on a test's own
domain, spun by the test itself. Runs only in the rclpy venv (scripts/bootstrap-ros), where
`pernav_msgs` is the colcon-built interface package."""

import os
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from conftest import ROOT, Node, binary, random_domain  # noqa: F401  (re-exported for the tests)

DISTRO = os.environ.get("PERNAV_ROS_DISTRO", "jazzy")

# The QoS a ROS user picks for each of our topics.
SENSOR = qos_profile_sensor_data  # best effort, keep last 5
RELIABLE = QoSProfile(depth=10)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)  # what rclpy's TimeSource uses


class Ros:
    """One rclpy context and node on `domain`; everything runs when the test spins."""

    def __init__(self, domain: int, name: str = "pernav_test", use_sim_time: bool = False):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        overrides = [Parameter("use_sim_time", Parameter.Type.BOOL, True)] if use_sim_time else []
        self.node = rclpy.create_node(name, context=self.context, parameter_overrides=overrides)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if done():
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return bool(done())

    def spin_for(self, seconds: float):
        self.spin_until(lambda: False, seconds)

    def collect(self, msg_type, topic: str, qos) -> list:
        """Every message on `topic`, appended as it arrives."""
        got = []
        self.node.create_subscription(msg_type, topic, got.append, qos)
        return got

    def call(self, client, request, timeout: float = 10.0):
        assert client.wait_for_service(timeout_sec=timeout), f"{client.srv_name} not available"
        future = client.call_async(request)
        self.spin_until(future.done, timeout)
        assert future.done(), f"no reply from {client.srv_name}"
        return future.result()

    def wait_for_subscribers(self, publisher, timeout: float = 10.0) -> bool:
        return self.spin_until(lambda: publisher.get_subscription_count() > 0, timeout)

    def topics(self) -> dict:
        return dict(self.node.get_topic_names_and_types())

    def services(self) -> dict:
        return dict(self.node.get_service_names_and_types())

    def nodes(self) -> set:
        return set(self.node.get_node_names_and_namespaces())

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros():
    """Makes `Ros(domain, ...)` nodes and closes them after the test."""
    made = []

    def make(domain, **kwargs):
        r = Ros(domain, **kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


@pytest.fixture
def nodes(tmp_path):
    """Starts our binaries on a domain; stops them after the test."""
    started = []

    def start(name, *args, domain):
        node = Node([binary(name), *args], domain, tmp_path / f"{name}_{len(started)}.log")
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


def physics_sim(domain, tmp_path, *args) -> Node:
    """The physics simulator (physics_sim/physics_sim.py) on `domain` with `args`, its log in
    `tmp_path`."""
    return Node([sys.executable, ROOT / "physics_sim/physics_sim.py", "--domain", domain, "--sim-stub",
                 binary("sim_stub"), *args], domain, tmp_path / "physics_sim.log")


def stamp(t) -> float:
    return t.sec + t.nanosec * 1e-9
