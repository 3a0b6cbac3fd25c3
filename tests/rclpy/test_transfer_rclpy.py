"""Issue 40 against a simulator that shares none of sim_stub's assumptions (gazebo_like.py, in
rclpy): its lidar off the centre, its clock faster than the wall's, its map published once
by a map server or again and again by a SLAM node, its odometry corrected by a localiser."""

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry

from conftest import ROOT, binary
from rclpy_peer import DISTRO, LATCHED, RELIABLE, Node, nodes, random_domain, ros  # noqa: F401

# These test our nodes against a foreign simulator, not a distribution's wire (the other rclpy tests do, on each):
# one distribution is enough, and the two suites share the cores.
pytestmark = pytest.mark.skipif(DISTRO != "jazzy", reason="run on ROS 2 Jazzy only")

GAZEBO_LIKE = Path(__file__).with_name("gazebo_like.py")
# Trained on generated worlds (gen:mix), the route from /map; collision rule 0.13 m.
GENERALIST = ROOT / "results/generalisation-mirror/ddqn_per_gen_mirror"
GOAL = (1.2, 0.6)
STD_SRVS = ["-p", "ros2.mode:=realtime", "-p", "ros2.reset:=std_srvs", "-p", "ros2.reset_service:=/reset_world",
            "-p", f"ros2.goals:=[[{GOAL[0]}, {GOAL[1]}]]"]


def gazebo(domain, tmp_path, *args, name="gazebo"):
    return Node([sys.executable, GAZEBO_LIKE, "--domain", domain, *args], domain, tmp_path / f"{name}.log")


def evaluate(domain, results, *params, checkpoint=GENERALIST, trials=1, timeout=150):
    """`learner eval` over ROS 2 with std_srvs resets; its trials and its log."""
    done = subprocess.run([binary("learner"), "eval", "--checkpoint", checkpoint, "--transport", "ros2",
                           "--trials", str(trials), "--output", results, "--ros-args", *STD_SRVS, *params],
                          env={"ROS_DOMAIN_ID": str(domain)}, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(results.read_text())["trials"], done.stderr


def test_a_lidar_mounted_behind_the_centre_raises_no_false_collision(tmp_path):
    """A wall 0.157 m behind the centre is 0.125 m from a TurtleBot3's lidar: inside the 0.13 m
    collision rule when the scan is taken as centred, which ended the episode at its first
    step. With base_footprint -> base_scan from /tf_static, the robot drives to its goal."""
    domain = random_domain()
    sim = gazebo(domain, tmp_path, "--map", "--mount=-0.032,0,0", "--start=-1.843,0,0")
    try:
        trials, log = evaluate(domain, tmp_path / "eval.json")
        assert trials[0]["outcome"] == "goal", (trials, log[-2000:])
        assert trials[0]["steps"] > 10
        assert "TF places base_scan in base_footprint" in log, log[-2000:]
    finally:
        sim.stop()


@pytest.mark.parametrize("median", [1, 5])
def test_single_beam_specks_end_no_episode_through_the_scan_filter(median, tmp_path):
    """18 single-beam returns at 0.125 m in every scan, inside the 0.13 m collision rule: taken
    as they come they end the episode at its first step; scan_filter.median:=5, applied over
    ROS 2 as in-process, removes every one and the robot drives to its goal."""
    domain = random_domain()
    sim = gazebo(domain, tmp_path, "--map", "--specks=18")
    try:
        trials, log = evaluate(domain, tmp_path / "eval.json", "-p", f"scan_filter.median:={median}")
        if median == 1:
            assert trials[0]["outcome"] == "collision" and trials[0]["steps"] <= 1, (trials, log[-2000:])
        else:
            assert trials[0]["outcome"] == "goal", (trials, log[-2000:])
    finally:
        sim.stop()


@pytest.mark.parametrize("sim_time", [True, False])
def test_at_three_times_real_time_use_sim_time_keeps_the_trained_period(sim_time, tmp_path):
    """Realtime holds a command one control period (0.25 s) of /clock time with use_sim_time,
    so a simulator at a real-time factor of 3 gets decisions at the trained rate of its own
    time; on the wall clock each command lasts three times too long in sim time."""
    domain = random_domain()
    sim = gazebo(domain, tmp_path, "--map", "--rtf=3")
    try:
        params = ["-p", "use_sim_time:=true"] if sim_time else []
        # The second trial's: the first one's time also counts the route's first planning on
        # the map (about a second of wall time, three of sim time), before the first command.
        trials, log = evaluate(domain, tmp_path / "eval.json", "-p", "reward.max_steps:=60", *params, trials=2)
        per_step = trials[1]["time"] / trials[1]["steps"]
        if sim_time:
            assert 0.24 <= per_step <= 0.3, (per_step, trials)
            assert trials[1]["outcome"] == "goal", (trials, log[-2000:])
        else:
            assert per_step > 0.6, (per_step, trials)
    finally:
        sim.stop()


@pytest.mark.parametrize("order", ["map_first", "learner_first", "republished"])
def test_a_map_published_once_is_planned_on_before_and_after_the_learner_starts(order, tmp_path):
    """map_server publishes its map once, stamped at load, transient local: a policy trained
    on generated worlds plans on it whenever it came, instead of waiting for one stamped
    after each reset; and on slam_toolbox's, republished with a change every 2 s."""
    domain = random_domain()
    sim = {"map_first": lambda: gazebo(domain, tmp_path, "--map"),
           "republished": lambda: gazebo(domain, tmp_path, "--map", "--map-every=2")}.get(order, lambda: None)()
    try:
        if sim:
            time.sleep(2.0)
            results = tmp_path / "eval.json"
            trials, log = evaluate(domain, results, trials=2)
        else:
            learner = subprocess.Popen([binary("learner"), "eval", "--checkpoint", GENERALIST, "--transport", "ros2",
                                        "--trials", "2", "--output", tmp_path / "eval.json", "--ros-args", *STD_SRVS],
                                       env={"ROS_DOMAIN_ID": str(domain)}, stderr=subprocess.PIPE, text=True)
            time.sleep(3.0)
            sim = gazebo(domain, tmp_path, "--map")
            _, log = learner.communicate(timeout=150)
            assert learner.returncode == 0, log[-3000:]
            trials = json.loads((tmp_path / "eval.json").read_text())["trials"]
        assert [t["outcome"] for t in trials] == ["goal", "goal"], (trials, log[-3000:])
        assert "new map" in log
    finally:
        if sim:
            sim.stop()


def drive_one_goal(nodes, ros, domain, sim):
    """`learner drive` with the generalist for one goal, beside an rclpy node (RViz's part)
    that reads the simulator's ground truth and publishes goals."""
    r = ros(domain, name="rviz")
    truth = r.collect(Odometry, "/ground_truth", RELIABLE)
    goal_pub = r.node.create_publisher(PoseStamped, "/goal_pose", LATCHED)
    assert r.spin_until(lambda: truth, 15.0), sim.output()[-2000:]
    drive = nodes("learner", "drive", "--checkpoint", GENERALIST, "--max-goals", "1", domain=domain)
    assert r.wait_for_subscribers(goal_pub, 15.0), drive.output()[-2000:]
    return r, truth, goal_pub, drive


def drive_to(r, drive, truth, goal_pub, goal, frame="map", timeout=120.0):
    """Sends `goal` (in `frame`) and waits for drive to exit; the true position at the end."""
    g = PoseStamped()
    g.header.frame_id = frame
    g.pose.position.x, g.pose.position.y = goal
    g.pose.orientation.w = 1.0
    goal_pub.publish(g)
    assert r.spin_until(lambda: drive.proc.poll() is not None, timeout), drive.output()[-3000:]
    assert drive.proc.returncode == 0 and "goal reached" in drive.output(), drive.output()[-3000:]
    p = truth[-1].pose.pose.position
    return p.x, p.y


def test_drive_replans_on_a_map_republished_every_two_seconds(nodes, ros, tmp_path):
    """As slam_toolbox does: the same room, a new stamp and a changed cell every 2 s."""
    domain = random_domain()
    sim = gazebo(domain, tmp_path, "--map", "--map-every=2", "--box=-0.15,-2.0,0.15,0.2", "--start=-1.2,-1.0,0")
    try:
        r, truth, goal_pub, drive = drive_one_goal(nodes, ros, domain, sim)
        x, y = drive_to(r, drive, truth, goal_pub, (1.2, -1.0))
        assert math.hypot(x - 1.2, y + 1.0) < 0.3, (x, y)
        assert drive.output().count("new map") >= 3, drive.output()[-3000:]
        assert "holding the robot" not in drive.output(), drive.output()[-3000:]
    finally:
        sim.stop()


def test_a_goal_in_map_stays_put_while_the_localiser_moves_map_to_odom(nodes, ros, tmp_path):
    """Odometry drifts 3 cm/s off the world and the localiser's map -> odom on /tf follows it
    (AMCL's corrections): the goal, given in map, is re-placed in odom from TF at each step, so
    the robot stops where the goal is in the world, not where it was in odom when sent."""
    domain = random_domain()
    offset = (0.5, 0.25)
    sim = gazebo(domain, tmp_path, "--map", f"--map-offset={offset[0]},{offset[1]}", "--drift=0.03,0",
                 "--start=-1.2,-1.0,0")
    try:
        r, truth, goal_pub, drive = drive_one_goal(nodes, ros, domain, sim)
        goal_in_world = (1.0, 1.0)
        x, y = drive_to(r, drive, truth, goal_pub, (goal_in_world[0] + offset[0], goal_in_world[1] + offset[1]))
        assert math.hypot(x - goal_in_world[0], y - goal_in_world[1]) < 0.3, (x, y)
    finally:
        sim.stop()
