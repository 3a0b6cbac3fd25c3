"""The learner's side against real ROS 2: `learner drive` following goals an rclpy node
publishes, and the learner training and evaluating against a simulator written in rclpy
(no sim_stub code), through its std_srvs reset client, in realtime mode."""

import json
import math
import subprocess
import sys
from pathlib import Path

from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry

from conftest import ROOT, binary
from rclpy_peer import LATCHED, RELIABLE, Node, nodes, random_domain, ros  # noqa: F401

GAZEBO_LIKE = Path(__file__).with_name("gazebo_like.py")
# The checkpoint's world is `empty` (a 4 m room, like the rclpy simulator's).
REALTIME = ["-p", "ros2.mode:=realtime", "-p", "ros2.reset:=std_srvs", "-p", "ros2.reset_service:=/reset_world",
            "-p", "ros2.goals:=[[1.2, 0.6]]"]


def gazebo_like(domain, tmp_path):
    return Node([sys.executable, GAZEBO_LIKE, "--domain", domain], domain, tmp_path / "gazebo_like.log")


def test_drive_follows_goals_an_rclpy_node_publishes(drive_checkpoint, nodes, ros):
    domain = random_domain()
    # sim_stub's own episode goal goes elsewhere: the rclpy node is /goal_pose's only publisher.
    sim = nodes("sim_stub", "--world", "empty", "--mode", "realtime", "--ros-args", "-r", "goal_pose:=/episode_goal",
                domain=domain)
    drive = nodes("learner", "drive", "--checkpoint", drive_checkpoint, "--max-goals", "2", domain=domain)
    r = ros(domain, name="rviz")
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    cmds = r.collect(Twist, "/cmd_vel", RELIABLE)
    goal_pub = r.node.create_publisher(PoseStamped, "/goal_pose", LATCHED)
    assert r.wait_for_subscribers(goal_pub, 15.0), drive.output()[-2000:]
    assert r.spin_until(lambda: odoms, 10.0), sim.output()[-2000:]
    for gx, gy in [(1.0, 1.0), (-1.0, 0.5)]:
        goal = PoseStamped()
        goal.header.frame_id = "odom"
        goal.pose.position.x, goal.pose.position.y = gx, gy
        goal.pose.orientation.w = 1.0
        sent = len(cmds)
        goal_pub.publish(goal)

        def arrived():
            p = odoms[-1].pose.pose.position
            stopped = len(cmds) > sent + 1 and cmds[-1].linear.x == 0.0 and cmds[-1].angular.z == 0.0
            return math.hypot(p.x - gx, p.y - gy) < 0.3 and stopped

        assert r.spin_until(arrived, 60.0), (odoms[-1].pose.pose.position, drive.output()[-2000:])
        assert any(c.linear.x > 0 for c in cmds[sent:]), "it drove there"
    assert r.spin_until(lambda: drive.proc.poll() is not None, 10.0)
    assert drive.proc.returncode == 0, drive.output()[-2000:]
    assert drive.output().count("goal reached") == 2


def test_training_against_an_rclpy_simulator_uses_its_reset_world(nodes, ros, tmp_path):
    domain = random_domain()
    sim = gazebo_like(domain, tmp_path)
    try:
        learner = nodes("learner", "train", "--params", ROOT / "params/learner_corridor.yaml", "--world", "empty",
                        "--transport", "ros2", "--episodes", "3", "--output", tmp_path / "run",
                        "--ros-args", "-p", "envs:=1", "-p", "eval_every:=0", "-p", "reward.max_steps:=12",
                        "-p", "learning_starts:=10", *REALTIME, domain=domain)
        learner.proc.wait(timeout=120)
        out = learner.output()
        assert learner.proc.returncode == 0, out[-3000:]
        assert sim.output().count("resets") >= 3, sim.output()[-2000:]
        assert "WARN" not in out and "ERROR" not in out, out[-3000:]
    finally:
        sim.stop()


def test_eval_takes_ros2_settings_from_the_command_line(drive_checkpoint, nodes, tmp_path):
    """What a Gazebo user runs: the checkpoint's lockstep reset_episode settings replaced by
    -p, against a simulator that shares no code with sim_stub."""
    domain = random_domain()
    sim = gazebo_like(domain, tmp_path)
    try:
        results = tmp_path / "eval.json"
        ev = nodes("learner", "eval", "--checkpoint", drive_checkpoint, "--transport", "ros2", "--trials", "2",
                   "--output", results, "--ros-args", *REALTIME, "-p", "reward.max_steps:=40", domain=domain)
        ev.proc.wait(timeout=120)
        assert ev.proc.returncode == 0, ev.output()[-3000:]
        trials = json.loads(results.read_text())["trials"]
        assert len(trials) == 2
        assert all(t["goal"] == [1.2, 0.6] for t in trials), trials
        assert sim.output().count("resets") >= 2, sim.output()[-2000:]
        assert "reset_episode" not in ev.output()
    finally:
        sim.stop()
    # What the policy sees stays the checkpoint's.
    done = subprocess.run([binary("learner"), "eval", "--checkpoint", drive_checkpoint, "--trials", "1",
                           "--ros-args", "-p", "control_period:=0.5"], capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "control_period" in done.stderr, done.stderr[-2000:]


# The committed DDQN+PER policy (trained on `paper`), deployed in a room it has never seen as
# a file: 4 m square with a wall from the south side up to y = 0.6 between start and goal.
POLICY = ROOT / "results/table2/ddqn_per_paper"
WALL = "-0.15,-2.0,0.15,0.6"
START, GOAL = (-1.2, -1.0), (1.2, -1.0)
# odom sits here in the map frame: map and odom differ, so only TF puts the route right.
OFFSET = (0.5, 0.25)


def walled_room(domain, tmp_path):
    """gazebo_like.py with the wall, publishing its map and map -> odom at OFFSET."""
    return Node([sys.executable, GAZEBO_LIKE, "--domain", domain, f"--start={START[0]},{START[1]},0.0",
                 f"--box={WALL}", "--map", f"--map-offset={OFFSET[0]},{OFFSET[1]}"], domain, tmp_path / "gazebo.log")


def drive_round_the_wall(r, drive, odoms, goal_pub):
    """Publishes the goal in the map frame (as RViz does) and waits for the robot to stop on
    it; returns the highest y it reached (the wall's end is at 0.6)."""
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y = GOAL[0] + OFFSET[0], GOAL[1] + OFFSET[1]
    goal.pose.orientation.w = 1.0
    goal_pub.publish(goal)
    top = [-math.inf]

    def arrived():
        if odoms:
            p = odoms[-1].pose.pose.position
            top[0] = max(top[0], p.y)
        return drive.proc.poll() is not None

    assert r.spin_until(arrived, 150.0), (odoms[-1].pose.pose.position, drive.output()[-3000:])
    assert drive.proc.returncode == 0 and "goal reached" in drive.output(), drive.output()[-3000:]
    p = odoms[-1].pose.pose.position
    assert math.hypot(p.x - GOAL[0], p.y - GOAL[1]) < 0.3, (p, drive.output()[-3000:])
    return top[0]


def test_drive_plans_on_an_rclpy_map_server_map_of_a_world_it_never_saw(nodes, ros, tmp_path):
    domain = random_domain()
    sim = walled_room(domain, tmp_path)
    try:
        r = ros(domain, name="rviz")
        odoms = r.collect(Odometry, "/odom", RELIABLE)
        goal_pub = r.node.create_publisher(PoseStamped, "/goal_pose", LATCHED)
        assert r.spin_until(lambda: odoms, 15.0), sim.output()[-2000:]
        drive = nodes("learner", "drive", "--checkpoint", POLICY, "--max-goals", "1",
                      "--ros-args", "-p", "route.source:=map", domain=domain)
        assert r.wait_for_subscribers(goal_pub, 15.0), drive.output()[-2000:]
        top = drive_round_the_wall(r, drive, odoms, goal_pub)
        assert top > 0.6, f"it went round the wall's end (highest y {top:.2f})"
        assert "new map" in drive.output()
    finally:
        sim.stop()


def test_drive_follows_a_plan_an_rclpy_planner_publishes(nodes, ros, tmp_path):
    from nav_msgs.msg import Path as PathMsg

    domain = random_domain()
    sim = walled_room(domain, tmp_path)
    try:
        r = ros(domain, name="planner_server")
        odoms = r.collect(Odometry, "/odom", RELIABLE)
        goal_pub = r.node.create_publisher(PoseStamped, "/goal_pose", LATCHED)
        plan_pub = r.node.create_publisher(PathMsg, "/plan", 1)
        assert r.spin_until(lambda: odoms, 15.0), sim.output()[-2000:]
        drive = nodes("learner", "drive", "--checkpoint", POLICY, "--max-goals", "1",
                      "--ros-args", "-p", "route.source:=plan", domain=domain)
        assert r.wait_for_subscribers(plan_pub, 15.0), drive.output()[-2000:]
        # Nav2's planner: the way round the wall's north end, in the map frame, every 5 cm.
        corners = [START, (-0.6, 1.2), (0.6, 1.2), GOAL]
        plan = PathMsg()
        plan.header.frame_id = "map"
        for (ax, ay), (bx, by) in zip(corners, corners[1:]):
            n = max(1, int(math.hypot(bx - ax, by - ay) / 0.05))
            for k in range(n + 1):
                pose = PoseStamped()
                pose.header.frame_id = "map"
                pose.pose.position.x = ax + (bx - ax) * k / n + OFFSET[0]
                pose.pose.position.y = ay + (by - ay) * k / n + OFFSET[1]
                pose.pose.orientation.w = 1.0
                plan.poses.append(pose)
        # Republished as Nav2 does while a goal is active; a bad plan in between is refused.
        bad = PathMsg()
        bad.header.frame_id = "map"
        r.node.create_timer(1.0, lambda: (plan_pub.publish(bad), plan_pub.publish(plan)))
        plan_pub.publish(plan)
        top = drive_round_the_wall(r, drive, odoms, goal_pub)
        assert top > 0.6, f"it followed the plan round the wall (highest y {top:.2f})"
        assert "/plan refused" in drive.output() and "empty" in drive.output()
    finally:
        sim.stop()
