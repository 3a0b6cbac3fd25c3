"""The physics simulator (physics_sim/, MuJoCo) as a ROS 2 user meets it: Gazebo's topics and
services seen from rclpy, sim_stub's trials driven by the learner in its stepped mode and
judged by its own truth, and bad input that leaves it running."""

import json
import math
import subprocess
import sys

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

from conftest import ROOT, binary
from rclpy_peer import DISTRO, LATCHED, RELIABLE, Node, nodes, physics_sim, random_domain, ros  # noqa: F401

# These test the physics simulator and the learner, not a distribution's wire (the other rclpy tests do, on each):
# one distribution is enough, and the two suites share the cores.
pytestmark = pytest.mark.skipif(DISTRO != "jazzy", reason="run on ROS 2 Jazzy only")

PHYSICS_SIM = ROOT / "physics_sim/physics_sim.py"
POLICY = ROOT / "results/table2/ddqn_per_paper"


def drive_in_stepped_mode(tmp_path, *learner_args):
    """Runs `learner <learner_args>` over ROS 2 against the stepped physics simulator on
    `paper` (pernav's resets, the pose through the localiser); its trials and the
    simulator's truth reports."""
    domain = random_domain()
    sim = physics_sim(domain, tmp_path, "--world", "paper", "--mode", "stepped")
    results = tmp_path / "trials.json"
    try:
        done = subprocess.run([binary("learner"), *learner_args, "--transport", "ros2", "--seed", "5",
                               "--output", results, "--ros-args",
                               "-p", "ros2.reset_service:=/physics_sim/reset_episode", "-p", "ros2.global_frame:=map"],
                              env={"ROS_DOMAIN_ID": str(domain)}, capture_output=True, text=True, timeout=240)
        assert done.returncode == 0, done.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()[-2000:]
    return json.loads(results.read_text())["trials"], truths(sim.output()), sim.output()


def truths(output):
    return [json.loads(line[len("truth "):]) for line in output.splitlines() if line.startswith("truth ")]


def test_it_serves_gazebos_interface_with_the_turtlebot3s_frames(ros, tmp_path):
    domain = random_domain()
    sim = physics_sim(domain, tmp_path, "--world", "paper")
    try:
        r = ros(domain, name="user")
        scans = r.collect(LaserScan, "/scan", RELIABLE)
        odoms = r.collect(Odometry, "/odom", RELIABLE)
        maps = r.collect(OccupancyGrid, "/map", LATCHED)
        statics = r.collect(TFMessage, "/tf_static", LATCHED)
        assert r.spin_until(lambda: scans and odoms and maps and statics, 20.0), sim.output()[-2000:]
        topics, services = r.topics(), r.services()
        for name in ("/scan", "/odom", "/tf", "/tf_static", "/clock", "/map", "/cmd_vel", "/goal_pose"):
            assert name in topics, (name, topics)
        for name in ("/reset_world", "/reset_simulation", "/pause_physics", "/unpause_physics",
                     "/physics_sim/reset_episode"):
            assert name in services, (name, services)
        mount = next(t for t in statics[0].transforms if t.child_frame_id == "base_scan")
        assert mount.header.frame_id == "base_footprint"
        assert (mount.transform.translation.x, mount.transform.translation.z) == (-0.032, 0.172)
        assert len(scans[-1].ranges) == 360 and scans[-1].header.frame_id == "base_scan"
        # map_server-like: published once, stamped at load.
        r.spin_for(1.0)
        assert len(maps) == 1 and maps[0].header.stamp.sec == 0 and maps[0].header.frame_id == "map"
        assert 0 < sum(1 for v in maps[0].data if v == 100) < len(maps[0].data) / 2
    finally:
        assert sim.stop() == 0, sim.output()[-2000:]


def test_the_learner_drives_sim_stubs_trials_in_stepped_mode_judged_by_the_physics(tmp_path):
    """Lockstep over ROS 2 against the stepped mode: each command one control period of
    physics; success by the simulator's truth (no contact, the true pose at the goal)."""
    trials, reports, output = drive_in_stepped_mode(tmp_path, "eval", "--checkpoint", POLICY, "--trials", "3")
    assert [t["outcome"] for t in trials] == ["goal"] * 3, trials
    # Each trial's last report (a reset may be retried before the first): where the robot
    # truly ended, and whether it touched anything.
    for t in trials:
        report = [r for r in reports if r["goal"] == t["goal"]][-1]
        assert report["contacts"] == 0, report
        assert report["goal_distance"] < 0.3, report
        assert report["path_length"] > 1.0, report
    stopped = next(line for line in output.splitlines() if line.startswith("physics_sim stopped"))
    assert "x real time" in stopped


def test_bad_input_is_refused_or_clamped_and_it_keeps_running(ros, tmp_path):
    domain = random_domain()
    unknown = subprocess.run([sys.executable, PHYSICS_SIM, "--domain", str(domain), "--sim-stub", binary("sim_stub"),
                              "--world", "no_such_world"], capture_output=True, text=True, timeout=60)
    assert unknown.returncode == 2 and "no_such_world" in unknown.stderr, unknown.stderr
    bad_rate = subprocess.run([sys.executable, PHYSICS_SIM, "--rtf", "-1"], capture_output=True, text=True, timeout=60)
    assert bad_rate.returncode == 2 and "--rtf" in bad_rate.stderr, bad_rate.stderr
    sim = physics_sim(domain, tmp_path, "--world", "empty", "--start=0,0,0", "--goal=1,1")
    try:
        r = ros(domain, name="teleop")
        odoms = r.collect(Odometry, "/odom", RELIABLE)
        cmd = r.node.create_publisher(Twist, "/cmd_vel", 10)
        assert r.wait_for_subscribers(cmd, 20.0), sim.output()[-2000:]
        nan = Twist()
        nan.linear.x = math.nan
        cmd.publish(nan)
        r.spin_for(0.5)
        huge = Twist()
        huge.linear.x = 1e6
        for _ in range(20):
            cmd.publish(huge)
            r.spin_for(0.1)
        speeds = [o.twist.twist.linear.x for o in odoms[-10:]]
        assert max(speeds) <= 0.25, speeds
        assert min(speeds) > 0.1, speeds
        assert "non-finite command" in sim.output()
        assert sim.proc.poll() is None
    finally:
        assert sim.stop() == 0, sim.output()[-2000:]


def test_a_star_and_dwa_drive_in_it_over_ros2_planning_on_the_world_file(tmp_path):
    """`learner baseline --transport ros2`: the classical rival on the physics simulator's
    trials, its A* on the world file the simulator serves."""
    trials, reports, _ = drive_in_stepped_mode(tmp_path, "baseline", "--world", "paper", "--trials", "2")
    assert [t["outcome"] for t in trials] == ["goal", "goal"], trials
    for t in trials:
        report = [r for r in reports if r["goal"] == t["goal"]][-1]
        assert report["contacts"] == 0 and report["goal_distance"] < 0.3, report
    refused = subprocess.run([binary("learner"), "baseline", "--world", "gen:barn", "--transport", "ros2",
                              "--trials", "1"], capture_output=True, text=True, timeout=60)
    assert refused.returncode != 0 and "world's file" in refused.stderr, refused.stderr[-2000:]
