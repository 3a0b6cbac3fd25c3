"""Who may command the robot (issue 13, item 7), as far as it holds today: nothing on
another ROS_DOMAIN_ID is heard or obeyed, and the SROS2 variables are read as rcl reads
them. (DDS Security itself is off by default: rustdds 0.15.1's security fails against our
own nodes and against Cyclone DDS; docs/src/security.md.)"""

import os
import subprocess
import time

from conftest import another_domain, binary
from peer import Node, Peer, random_domain
from ros_types import LaserScan, Odometry, Twist, Vector3


def test_nothing_on_another_domain_is_heard_or_obeyed(tmp_path):
    domain = random_domain()
    other = another_domain(domain)  # not the other pytest worker's: it would hear that worker's nodes
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    try:
        outsider, insider = Peer(other), Peer(domain)
        cmd = outsider.writer("rt/cmd_vel", Twist)
        heard = [outsider.reader("rt/scan", LaserScan), outsider.reader("rt/odom", Odometry)]
        odom = insider.reader("rt/odom", Odometry)
        start, end, last = None, time.monotonic() + 6, None
        while time.monotonic() < end:
            cmd.write(Twist(linear=Vector3(x=0.2), angular=Vector3(z=1.0)))
            for m in odom.take(N=50):
                last = m.pose.pose.position
                start = start or last
            time.sleep(0.05)
        assert last is not None, "a peer on the node's own domain hears its odometry"
        assert sum(len(r.take(N=100)) for r in heard) == 0, "a peer on another domain heard the node"
        assert abs(last.x - start.x) + abs(last.y - start.y) < 1e-6, "a command from another domain moved the robot"
    finally:
        sim.stop()


def sim_with(env_extra, tmp_path, *ros_args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(random_domain()), **env_extra)
    return subprocess.run([binary("sim_stub"), "--world", "empty", "--ros-args", *ros_args], env=env,
                          capture_output=True, text=True, timeout=30)


def test_security_requested_from_a_build_without_it_is_a_clear_error(tmp_path):
    done = sim_with({"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_KEYSTORE": str(tmp_path)}, tmp_path,
                    "--enclave", "/pernav/sim_stub")
    assert done.returncode != 0
    assert "feature `security`" in done.stderr, done.stderr[-2000:]


def test_security_off_unless_enabled(tmp_path):
    """ROS_SECURITY_ENABLE other than true leaves the node as it is (rcl's rule), even
    with a keystore set; a malformed enclave is not looked at."""
    done = subprocess.run([binary("sim_stub"), "--world", "nowhere", "--ros-args", "--enclave", "relative"],
                          env=dict(os.environ, ROS_SECURITY_ENABLE="false", ROS_SECURITY_KEYSTORE=str(tmp_path)),
                          capture_output=True, text=True, timeout=30)
    # It gets as far as the world, which does not exist: security did not stop it.
    assert done.returncode != 0 and "nowhere" in done.stderr, done.stderr[-2000:]
