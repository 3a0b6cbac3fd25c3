"""sim_stub as an rclpy user sees it: the graph, the topics with a ROS user's QoS, sim time,
/cmd_vel in both modes, and the reset services (the custom one through the colcon-built
pernav_msgs). Real ROS 2 (rclpy on rmw_fastrtps_cpp) on a random domain."""

import math
import os
import subprocess
import sys
import time

import pytest
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Twist
from nav_msgs.msg import Odometry
from pernav_msgs.srv import ResetEpisode
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_srvs.srv import Empty

from conftest import ROOT
from rclpy_peer import CLOCK, LATCHED, RELIABLE, SENSOR, nodes, random_domain, ros, stamp  # noqa: F401

SIM_TOPICS = {
    "scan": "sensor_msgs/msg/LaserScan",
    "odom": "nav_msgs/msg/Odometry",
    "cmd_vel": "geometry_msgs/msg/Twist",
    "goal_pose": "geometry_msgs/msg/PoseStamped",
}
SIM_SERVICES = {
    "reset_world": "std_srvs/srv/Empty",
    "reset_simulation": "std_srvs/srv/Empty",
    "sim_stub/reset_episode": "pernav_msgs/srv/ResetEpisode",
}


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def assert_graph(r, ns: str, topics: dict, services: dict, node_names: set):
    """Every name under `ns` with exactly its ROS type (what `ros2 topic list -t` shows)."""
    prefix = ns.rstrip("/") + "/"
    want_topics = {prefix + k: [v] for k, v in topics.items()}
    want_topics["/clock"] = ["rosgraph_msgs/msg/Clock"]
    want_services = {prefix + k: [v] for k, v in services.items()}

    def complete():
        t, s = r.topics(), r.services()
        return (node_names <= r.nodes() and all(t.get(k) == v for k, v in want_topics.items())
                and all(s.get(k) == v for k, v in want_services.items()))

    r.spin_until(complete, 15.0)
    t, s = r.topics(), r.services()
    assert node_names <= r.nodes(), r.nodes()
    for name, types in want_topics.items():
        assert t.get(name) == types, (name, t.get(name), t)
    for name, types in want_services.items():
        assert s.get(name) == types, (name, s.get(name), s)


def test_graph_shows_both_nodes_every_topic_and_service_with_its_type(nodes, ros, tmp_path):
    domain = random_domain()
    nodes("sim_stub", "--world", "paper", "--mode", "lockstep", "--ros-args", "-p", "control_period:=0.25",
          domain=domain)
    learner = nodes("learner", "train", "--params", ROOT / "params/learner_corridor.yaml", "--world", "paper",
                    "--transport", "ros2", "--episodes", "1000", "--output", tmp_path / "run",
                    "--ros-args", "-p", "envs:=1", "-p", "eval_every:=0", domain=domain)
    r = ros(domain)
    assert_graph(r, "/", SIM_TOPICS, SIM_SERVICES, {("sim_stub", "/"), ("learner", "/")})
    assert learner.proc.poll() is None, learner.output()[-2000:]


def test_graph_after_namespace_and_remapping(nodes, ros, tmp_path):
    """Both nodes under /robot1, the scan remapped to `lidar` and sim_stub renamed: the
    learner trains through the remapped names (lockstep scans flow only when it steps)."""
    domain = random_domain()
    nodes("sim_stub", "--world", "paper", "--mode", "lockstep",
          "--ros-args", "-r", "__ns:=/robot1", "-r", "scan:=lidar", "-r", "__node:=gazebo", "-p", "control_period:=0.25",
          domain=domain)
    learner = nodes("learner", "train", "--params", ROOT / "params/learner_corridor.yaml", "--world", "paper",
                    "--transport", "ros2", "--episodes", "1000", "--output", tmp_path / "run",
                    "--ros-args", "-r", "__ns:=/robot1", "-r", "scan:=lidar", "-p", "envs:=1", "-p", "eval_every:=0",
                    "-p", "ros2.reset_service:=/robot1/gazebo/reset_episode", domain=domain)
    topics = dict(SIM_TOPICS)
    topics["lidar"] = topics.pop("scan")
    services = {k.replace("sim_stub/", "gazebo/"): v for k, v in SIM_SERVICES.items()}
    r = ros(domain)
    assert_graph(r, "/robot1", topics, services, {("gazebo", "/robot1"), ("learner", "/robot1")})
    assert not {"/scan", "/robot1/scan", "/odom", "/cmd_vel"} & set(r.topics())
    scans = r.collect(LaserScan, "/robot1/lidar", SENSOR)
    assert r.spin_until(lambda: len(scans) > 20, 20.0), learner.output()[-2000:]
    assert learner.proc.poll() is None, learner.output()[-2000:]


def test_topics_read_with_the_qos_a_ros_user_picks(nodes, ros):
    domain = random_domain()
    sim = nodes("sim_stub", "--world", "paper", "--mode", "realtime", domain=domain)
    r = ros(domain)
    scans = r.collect(LaserScan, "/scan", SENSOR)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    clocks = r.collect(Clock, "/clock", CLOCK)
    assert r.spin_until(lambda: len(scans) >= 5 and len(odoms) >= 5 and len(clocks) >= 5, 15.0), sim.output()[-2000:]
    s = scans[-1]
    assert len(s.ranges) == 360 and s.header.frame_id == "base_scan"
    assert s.range_min == pytest.approx(0.12) and s.range_max == pytest.approx(3.5)
    assert abs(s.angle_increment * 360 - 2 * math.pi) < 1e-4
    o = odoms[-1]
    assert (o.header.frame_id, o.child_frame_id) == ("odom", "base_footprint")
    times = [stamp(c.clock) for c in clocks]
    assert all(b >= a for a, b in zip(times, times[1:])) and times[-1] > 0
    # A late subscriber of the goal gets the current one (transient local), once.
    goals = r.collect(PoseStamped, "/goal_pose", LATCHED)
    assert r.spin_until(lambda: goals, 10.0)
    g = goals[0]
    assert g.header.frame_id == "odom" and math.isfinite(g.pose.position.x)


def test_a_use_sim_time_node_follows_clock(nodes, ros):
    domain = random_domain()
    nodes("sim_stub", "--world", "empty", "--mode", "lockstep", "--ros-args", "-p", "control_period:=0.5",
          domain=domain)
    r = ros(domain, use_sim_time=True)
    clocks = r.collect(Clock, "/clock", CLOCK)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    cmd = r.node.create_publisher(Twist, "/cmd_vel", 1)
    assert r.wait_for_subscribers(cmd)
    # Lockstep: sim time moves only with commands, 0.5 s a step.
    for _ in range(6):
        before = len(odoms)
        cmd.publish(Twist())
        assert r.spin_until(lambda: len(odoms) > before, 5.0)
    assert r.spin_until(lambda: clocks and stamp(clocks[-1].clock) >= 2.9, 5.0)
    # rclpy's time source has its own /clock subscription, which may hear the
    # last tick a moment after ours does: wait for it to catch up, not race it.
    node_time = lambda: r.node.get_clock().now().nanoseconds * 1e-9  # noqa: E731
    r.spin_until(lambda: abs(node_time() - stamp(clocks[-1].clock)) < 1e-6, 5.0)
    now = node_time()
    assert r.node.get_clock().ros_time_is_active
    assert now == pytest.approx(stamp(clocks[-1].clock), abs=1e-6), "the node's time is sim time"
    assert now < 10.0, "not wall-clock time"


def answer(r, odoms, after):
    """The odometry that answers a lockstep command sent in the state of sim time `after`:
    the first one stamped later (0.0 for a fresh simulator). Not the next one to arrive:
    sim_stub publishes its start state once when it comes up, and a subscription that
    matched before that publication receives it, so it answers no command."""
    later = lambda: [o for o in odoms if stamp(o.header.stamp) > after + 1e-6]  # noqa: E731
    assert r.spin_until(later, 5.0), "no odometry after a lockstep command"
    return later()[0]


def test_cmd_vel_from_rclpy_in_lockstep(nodes, ros):
    domain = random_domain()
    nodes("sim_stub", "--world", "empty", "--mode", "lockstep", domain=domain)
    r = ros(domain)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    cmd = r.node.create_publisher(Twist, "/cmd_vel", 1)
    assert r.wait_for_subscribers(cmd)

    def step(v, w, after):
        msg = Twist()
        msg.linear.x, msg.angular.z = v, w
        cmd.publish(msg)
        return answer(r, odoms, after)

    first = step(0.0, 0.0, 0.0)
    o = first
    for _ in range(30):
        o = step(0.2, 0.0, stamp(o.header.stamp))
    # One command, one control period (0.1 s) of sim time.
    assert stamp(o.header.stamp) - stamp(first.header.stamp) == pytest.approx(3.0, abs=1e-6)
    heading = yaw(first.pose.pose.orientation)
    dx = o.pose.pose.position.x - first.pose.pose.position.x
    dy = o.pose.pose.position.y - first.pose.pose.position.y
    along = dx * math.cos(heading) + dy * math.sin(heading)
    assert 0.4 < along < 0.6, f"drove {along:.3f} m straight ahead (0.2 m/s for 3 s, with acceleration limits)"
    assert o.twist.twist.linear.x == pytest.approx(0.2)


def test_cmd_vel_from_rclpy_in_realtime(nodes, ros):
    domain = random_domain()
    nodes("sim_stub", "--world", "empty", "--mode", "realtime", domain=domain)
    r = ros(domain)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    cmd = r.node.create_publisher(Twist, "/cmd_vel", 1)
    assert r.wait_for_subscribers(cmd) and r.spin_until(lambda: odoms, 10.0)
    msg = Twist()
    msg.angular.z = 1.0
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        cmd.publish(msg)
        r.spin_for(0.1)
    assert odoms[-1].twist.twist.angular.z == pytest.approx(1.0)
    cmd.publish(Twist())
    r.spin_for(0.5)
    assert odoms[-1].twist.twist.angular.z == pytest.approx(0.0, abs=1e-9), "a zero Twist stops it"


def test_reset_services_from_rclpy(nodes, ros):
    domain = random_domain()
    sim = nodes("sim_stub", "--world", "paper", "--mode", "lockstep", domain=domain)
    r = ros(domain)
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    clocks = r.collect(Clock, "/clock", CLOCK)
    goals = r.collect(PoseStamped, "/goal_pose", LATCHED)
    cmd = r.node.create_publisher(Twist, "/cmd_vel", 1)
    reset_world = r.node.create_client(Empty, "/reset_world")
    reset_simulation = r.node.create_client(Empty, "/reset_simulation")
    reset_episode = r.node.create_client(ResetEpisode, "/sim_stub/reset_episode")
    assert r.wait_for_subscribers(cmd), sim.output()[-2000:]

    now = [0.0]

    def drive(n, v=0.2, w=0.5):
        for _ in range(n):
            msg = Twist()
            msg.linear.x, msg.angular.z = v, w
            cmd.publish(msg)
            o = answer(r, odoms, now[0])
            now[0] = stamp(o.header.stamp)
        return o

    # Lockstep publishes after a command: a zero one shows the start.
    first = drive(1, 0.0, 0.0)
    start = (first.pose.pose.position.x, first.pose.pose.position.y)
    moved = drive(10)
    assert math.dist(start, (moved.pose.pose.position.x, moved.pose.pose.position.y)) > 0.05

    # /reset_world: back to this episode's start, sim time goes on.
    before = len(odoms)
    r.call(reset_world, Empty.Request())
    assert r.spin_until(lambda: len(odoms) > before, 5.0)
    back = odoms[-1]
    assert (back.pose.pose.position.x, back.pose.pose.position.y) == (pytest.approx(start[0], abs=1e-9),
                                                                      pytest.approx(start[1], abs=1e-9))
    assert stamp(back.header.stamp) > 1.0

    # /reset_simulation: the same, and sim time back to 0.
    drive(3)
    before = len(odoms)
    r.call(reset_simulation, Empty.Request())
    assert r.spin_until(lambda: len(odoms) > before, 5.0)
    assert stamp(odoms[-1].header.stamp) == pytest.approx(0.0, abs=1e-9)
    now[0] = 0.0
    assert odoms[-1].pose.pose.position.x == pytest.approx(start[0], abs=1e-9)
    r.spin_until(lambda: clocks and stamp(clocks[-1].clock) == 0.0, 2.0)
    assert stamp(clocks[-1].clock) == pytest.approx(0.0, abs=1e-9)

    # Seeded: the same seed gives the same episode, announced on /goal_pose.
    seeded = ResetEpisode.Request(random=True, use_seed=True, seed=42)
    a = r.call(reset_episode, seeded)
    assert a.success and a.message == "", a
    assert r.spin_until(lambda: goals and goals[-1].pose.position.x == pytest.approx(a.goal.x), 5.0)
    b = r.call(reset_episode, seeded)
    assert b.success and b.episode == a.episode + 1
    assert (b.start.position.x, b.start.position.y, b.goal.x, b.goal.y) == \
        (a.start.position.x, a.start.position.y, a.goal.x, a.goal.y)

    # Given: taken as is.
    given = ResetEpisode.Request(random=False, start=Pose(position=Point(x=-2.5, y=2.5),
                                                          orientation=Quaternion(z=0.0, w=1.0)),
                                 goal=Point(x=2.5, y=-2.5))
    c = r.call(reset_episode, given)
    assert c.success and c.episode == b.episode + 1 and (c.goal.x, c.goal.y) == (2.5, -2.5)
    before = len(odoms)
    cmd.publish(Twist())
    assert r.spin_until(lambda: len(odoms) > before, 5.0)
    assert odoms[-1].pose.pose.position.x == pytest.approx(-2.5, abs=1e-9)

    # Refused: a start inside the circle at (0.6, -0.6); nothing changes.
    refused = r.call(reset_episode, ResetEpisode.Request(random=False, start=Pose(position=Point(x=0.6, y=-0.6)),
                                                         goal=Point(x=2.5, y=2.5)))
    assert not refused.success and "obstacle" in refused.message and refused.episode == c.episode, refused
    assert "related_sample_identity" not in sim.output(), "rmw_fastrtps requests carry their identity"

    # The client's lockstep period from this episode on: one command, 0.4 s of sim time.
    timed = r.call(reset_episode, ResetEpisode.Request(random=True, use_seed=True, seed=3, control_period=0.4))
    assert timed.success and timed.control_period == pytest.approx(0.4), timed
    r.spin_for(0.3)
    start = odoms[-1].header.stamp
    cmd.publish(Twist())
    assert r.spin_until(lambda: stamp(odoms[-1].header.stamp) > stamp(start), 5.0)
    assert stamp(odoms[-1].header.stamp) - stamp(start) == pytest.approx(0.4, abs=1e-6)


def test_the_manual_example_calls_reset_episode(nodes, tmp_path):
    """examples/reset_episode.py, as the manual prints it, run as a user runs it."""
    example = ROOT / "examples/reset_episode.py"
    manual = (ROOT / "docs/src/rclpy.md").read_text()
    assert example.read_text().strip() in manual, "docs/src/rclpy.md shows the example verbatim"
    domain = random_domain()
    nodes("sim_stub", "--world", "paper", "--mode", "lockstep", domain=domain)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    done = subprocess.run([sys.executable, example], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    assert lines[0].startswith("episode 2: start (") and lines[1] == "episode 3: success=True ", done.stdout


def test_map_and_tf_tree_seen_from_rclpy(nodes, ros):
    """What a Nav2 user's tools see: /map as map_server serves it (a late subscriber with
    map_server's QoS still gets it), /tf_static map -> odom and base_footprint -> base_scan,
    and /tf odom -> base_footprint stamped like the odometry; the types as `ros2 topic list -t`
    shows them."""
    from nav_msgs.msg import OccupancyGrid
    from rclpy.qos import QoSProfile
    from tf2_msgs.msg import TFMessage

    domain = random_domain()
    sim = nodes("sim_stub", "--world", "paper", "--mode", "lockstep", domain=domain)
    assert sim.wait_for_output("ready", 10.0), sim.output()
    time.sleep(0.5)
    r = ros(domain)
    maps = r.collect(OccupancyGrid, "/map", LATCHED)
    statics = r.collect(TFMessage, "/tf_static", LATCHED)
    tfs = r.collect(TFMessage, "/tf", QoSProfile(depth=100))
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    cmd = r.node.create_publisher(Twist, "/cmd_vel", 1)
    assert r.wait_for_subscribers(cmd)
    assert r.spin_until(lambda: maps and statics, 10.0), sim.output()[-2000:]
    m = maps[-1]
    assert m.header.frame_id == "map" and m.info.resolution == pytest.approx(0.05)
    assert (m.info.width, m.info.height, m.info.origin.position.x, m.info.origin.position.y) == (120, 120, -3.0, -3.0)
    assert len(m.data) == 120 * 120 and set(m.data) <= {0, 100}
    # The circle at (0.6, -0.6) and the open floor at (-2.5, -1.0).
    assert m.data[int(2.4 / 0.05) * 120 + int(3.6 / 0.05)] == 100
    assert m.data[int(2.0 / 0.05) * 120 + int(0.5 / 0.05)] == 0
    t, mount = statics[-1].transforms
    assert (t.header.frame_id, t.child_frame_id, t.transform.rotation.w) == ("map", "odom", 1.0)
    assert (mount.header.frame_id, mount.child_frame_id) == ("base_footprint", "base_scan")
    msg = Twist()
    msg.linear.x, msg.angular.z = 0.2, 0.4
    cmd.publish(Twist())
    o = answer(r, odoms, 0.0)
    for _ in range(3):
        cmd.publish(msg)
        o = answer(r, odoms, stamp(o.header.stamp))
    same = lambda: [x for x in tfs if stamp(x.transforms[0].header.stamp) == stamp(o.header.stamp)]  # noqa: E731
    assert r.spin_until(same, 5.0), "a /tf of the step's stamp"
    (base,) = same()[0].transforms
    assert (base.header.frame_id, base.child_frame_id) == ("odom", "base_footprint")
    assert (base.transform.translation.x, base.transform.translation.y) == \
        (o.pose.pose.position.x, o.pose.pose.position.y)
    topics = r.topics()
    assert topics["/map"] == ["nav_msgs/msg/OccupancyGrid"]
    assert topics["/tf"] == ["tf2_msgs/msg/TFMessage"] and topics["/tf_static"] == ["tf2_msgs/msg/TFMessage"]
