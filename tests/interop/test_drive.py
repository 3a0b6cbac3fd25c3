"""`learner drive` with a policy trained during the test, against a realtime sim_stub."""

import math
import signal
import time

from conftest import binary
from peer import LATCHED, Node, Peer, random_domain, wait_for
from ros_types import Odometry, PoseStamped, Twist


def test_drive_brings_the_robot_to_the_goal_and_stops(drive_checkpoint, tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    peer = Peer(domain)
    goals = peer.reader("rt/goal_pose", PoseStamped, LATCHED)
    odoms = peer.reader("rt/odom", Odometry)
    cmds = peer.reader("rt/cmd_vel", Twist)
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--max-goals", "1"], domain, tmp_path / "drive.log")
    try:
        goal = wait_for(goals, 10.0)
        assert goal is not None, sim.output()
        drive.proc.wait(timeout=120)
        assert drive.proc.returncode == 0, drive.output()[-3000:]
        assert "goal reached" in drive.output()
        time.sleep(0.3)
        last = None
        for o in odoms.take(N=1000):
            last = o
        assert last is not None
        gap = math.hypot(last.pose.pose.position.x - goal.pose.position.x, last.pose.pose.position.y - goal.pose.position.y)
        assert gap < 0.3, f"robot ended {gap:.2f} m from the goal"
        sent = cmds.take(N=10000)
        assert sent and sent[-1].linear.x == 0.0 and sent[-1].angular.z == 0.0, "the last command is a stop"
        assert any(c.linear.x > 0 for c in sent), "it drove"
    finally:
        drive.stop()
        sim.stop()


def test_drive_stops_the_robot_when_the_sensors_go_silent(drive_checkpoint, tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    peer = Peer(domain)
    cmds = peer.reader("rt/cmd_vel", Twist)
    # A goal in the far corner keeps it driving until the simulator dies.
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--goal=-1.8,-1.8"], domain,
                 tmp_path / "drive.log")
    try:
        moving = wait_for(cmds, 20.0, lambda c: c.linear.x > 0)
        assert moving is not None, drive.output()[-3000:]
        sim.stop(signal.SIGKILL)
        # (Not just "a zero Twist arrives": the policy's own action table has (0, 0).)
        assert drive.wait_for_output("silent", 3.0, poll=0.02), "silence noticed within 0.5 s (plus a tick)"
        time.sleep(0.3)
        sent = cmds.take(N=10000)
        assert sent and (sent[-1].linear.x, sent[-1].angular.z) == (0.0, 0.0), "the last command is a stop"
        assert drive.stop(signal.SIGTERM) == 0
    finally:
        drive.stop()
        sim.stop()
