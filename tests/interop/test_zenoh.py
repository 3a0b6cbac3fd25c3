"""Both nodes on Zenoh (RMW_IMPLEMENTATION=rmw_zenoh_cpp) through a router on a free port,
and PyPI eclipse-zenoh as a peer nobody here wrote, reading and commanding by rmw_zenoh's
key expressions."""

import json
import socket
import subprocess
import threading
import time

import pytest
import zenoh
import zenoh.ext
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT, binary
from peer import Node, random_domain
from test_learner_ros2 import CORRIDOR, rows, train_args, without_wall_time

TYPES = get_typestore(Stores.ROS2_JAZZY)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def router(tmp_path):
    """A router as `scripts/zenoh-router` starts one, on a free loopback port; yields the
    environment that puts a node on Zenoh through it."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    proc = Node([ROOT / "scripts/zenoh-router", "--listen", endpoint], 0, tmp_path / "router.log")
    try:
        assert proc.wait_for_output("listening on", 20.0), proc.output()
        yield {"RMW_IMPLEMENTATION": "rmw_zenoh_cpp", "ZENOH_CONFIG_OVERRIDE": f'connect/endpoints=["{endpoint}"]',
               "endpoint": endpoint}
    finally:
        proc.stop()


def node_env(router):
    return {k: v for k, v in router.items() if k != "endpoint"}


def foreign_session(router):
    """An eclipse-zenoh peer connected to the router, as an rmw_zenoh node's session is."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", f'["{router["endpoint"]}"]')
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def sim_on_zenoh(router, domain, log, *args):
    return Node([binary("sim_stub"), "--world", "corridor", "--domain-id", domain, *args,
                 "--ros-args", "-p", "control_period:=0.25"], domain, log, env=node_env(router))


def test_lockstep_training_over_zenoh_equals_in_process(tmp_path, router):
    """train over Zenoh, the route planned on sim_stub's /map (transient local: the learner
    joins after it was published), gives the in-process run's episodes to the last digit."""
    domain = random_domain()
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "lockstep")
    args = ("-p", "route.source:=map", "-p", "eval_every:=10")
    try:
        time.sleep(1.0)  # /map is out before the learner exists
        over = subprocess.run(train_args(tmp_path / "zenoh", "ros2", 20, *args),
                              env={"ROS_DOMAIN_ID": str(domain), **node_env(router)},
                              capture_output=True, text=True, timeout=300)
        assert over.returncode == 0, over.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()
    inproc = subprocess.run(train_args(tmp_path / "inproc", "inproc", 20, *args),
                            capture_output=True, text=True, timeout=300)
    assert inproc.returncode == 0, inproc.stderr[-3000:]
    a, b = rows(tmp_path / "zenoh" / "metrics.csv"), rows(tmp_path / "inproc" / "metrics.csv")
    assert len(a) == 21 and a == b
    assert without_wall_time(tmp_path / "zenoh" / "validation.csv") == \
        without_wall_time(tmp_path / "inproc" / "validation.csv")
    assert "new map" in over.stdout + over.stderr, "the route came from /map"
    assert "on Zenoh" in over.stdout + over.stderr and "on Zenoh" in sim.output()


def test_a_foreign_peer_reads_scan_and_odom_by_rmw_zenohs_keys_and_sees_the_graph(tmp_path, router):
    domain = random_domain()
    session = foreign_session(router)
    scans, odoms, tokens = [], [], []
    subs = [
        session.declare_subscriber(f"{domain}/scan/sensor_msgs::msg::dds_::LaserScan_/*",
                                   lambda s: scans.append((str(s.key_expr), s.payload.to_bytes()))),
        session.declare_subscriber(f"{domain}/odom/nav_msgs::msg::dds_::Odometry_/*",
                                   lambda s: odoms.append(s.payload.to_bytes())),
        session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", lambda s: tokens.append(str(s.key_expr)),
                                                history=True),
    ]
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "realtime")
    try:
        end = time.monotonic() + 20
        while (len(scans) < 3 or len(odoms) < 3) and time.monotonic() < end:
            time.sleep(0.05)
        assert len(scans) >= 3 and len(odoms) >= 3, sim.output()[-3000:]
        key, payload = scans[-1]
        # The hash rosidl gives LaserScan on Jazzy (tests/rclpy/test_type_hashes.py checks it).
        assert key == f"{domain}/scan/sensor_msgs::msg::dds_::LaserScan_/" \
            "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828", key
        scan = TYPES.deserialize_cdr(payload, "sensor_msgs/msg/LaserScan")
        assert scan.header.frame_id == "base_scan" and len(scan.ranges) > 0
        assert 0.0 < scan.range_min < scan.range_max
        odom = TYPES.deserialize_cdr(odoms[-1], "nav_msgs/msg/Odometry")
        assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_footprint"
        # rmw_zenoh's liveliness tokens: the node, and its /scan publisher with the type.
        assert any(f"/NN/" in t and "/sim_stub" in t for t in tokens), tokens[:20]
        assert any("/MP/" in t and "%scan/sensor_msgs::msg::dds_::LaserScan_/" in t for t in tokens), tokens[:20]
    finally:
        for s in subs:
            s.undeclare()
        session.close()
        assert sim.stop() == 0, sim.output()


def test_a_foreign_peer_commands_the_robot_over_zenoh(tmp_path, router):
    """A Twist put on rmw_zenoh's /cmd_vel key moves the robot; /odom says so."""
    domain = random_domain()
    session = foreign_session(router)
    odoms = []
    sub = session.declare_subscriber(f"{domain}/odom/nav_msgs::msg::dds_::Odometry_/*",
                                     lambda s: odoms.append(TYPES.deserialize_cdr(s.payload.to_bytes(),
                                                                                  "nav_msgs/msg/Odometry")))
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "realtime")
    stop = threading.Event()
    Twist, Vector3 = TYPES.types["geometry_msgs/msg/Twist"], TYPES.types["geometry_msgs/msg/Vector3"]
    command = TYPES.serialize_cdr(Twist(linear=Vector3(x=0.2, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0)),
                                  "geometry_msgs/msg/Twist")
    try:
        end = time.monotonic() + 20
        while not odoms and time.monotonic() < end:
            time.sleep(0.05)
        assert odoms, sim.output()[-3000:]
        start = odoms[-1].pose.pose.position
        key = f"{domain}/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_" + "0" * 64

        def drive():
            while not stop.is_set():
                session.put(key, bytes(command))
                time.sleep(0.05)

        threading.Thread(target=drive, daemon=True).start()
        end = time.monotonic() + 10
        moved = 0.0
        while moved < 0.2 and time.monotonic() < end:
            p = odoms[-1].pose.pose.position
            moved = ((p.x - start.x) ** 2 + (p.y - start.y) ** 2) ** 0.5
            time.sleep(0.05)
        assert moved >= 0.2, f"moved {moved:.3f} m; {sim.output()[-2000:]}"
    finally:
        stop.set()
        sub.undeclare()
        session.close()
        assert sim.stop() == 0, sim.output()


def train_both(tmp_path, router, sim, domain, episodes, zenoh_args, inproc_args):
    """Trains over Zenoh against `sim` (then stops it), then in-process with `inproc_args`;
    both runs must give the same metrics and validation rows. Returns the Zenoh run."""
    try:
        over = subprocess.run(train_args(tmp_path / "zenoh", "ros2", episodes, *zenoh_args),
                              env={"ROS_DOMAIN_ID": str(domain), **node_env(router)},
                              capture_output=True, text=True, timeout=300)
        assert over.returncode == 0, over.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()
    inproc = subprocess.run(train_args(tmp_path / "inproc", "inproc", episodes, *inproc_args),
                            capture_output=True, text=True, timeout=300)
    assert inproc.returncode == 0, inproc.stderr[-3000:]
    assert rows(tmp_path / "zenoh" / "metrics.csv") == rows(tmp_path / "inproc" / "metrics.csv")
    assert without_wall_time(tmp_path / "zenoh" / "validation.csv") == \
        without_wall_time(tmp_path / "inproc" / "validation.csv")
    assert "on Zenoh" in over.stderr
    return over


def test_many_robots_over_zenoh_train_as_many_in_process_environments(tmp_path, router):
    domain = random_domain()
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "lockstep", "--robots", "3")
    train_both(tmp_path, router, sim, domain, 18, ("-p", "eval_every:=9", "-p", "ros2.robots:=3"),
               ("-p", "eval_every:=9", "-p", "envs:=3"))


def test_std_srvs_resets_over_zenoh(tmp_path, router):
    """Gazebo-style resets (std_srvs/Empty on /reset_world), the goal from goal_pose."""
    domain = random_domain()
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "lockstep")
    learner = Node(train_args(tmp_path / "out", "ros2", 4, "-p", "ros2.reset:=std_srvs",
                              "-p", "ros2.reset_service:=/reset_world"), domain, tmp_path / "learner.log",
                   env=node_env(router))
    try:
        learner.proc.wait(timeout=120)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        assert len(rows(tmp_path / "out" / "metrics.csv")) == 5
    finally:
        learner.stop()
        assert sim.stop() == 0, sim.output()


def test_eval_and_drive_over_zenoh(drive_checkpoint, tmp_path, router):
    """`learner eval` over Zenoh gives the in-process trials; `learner drive` takes the
    robot to sim_stub's goal, and /odom (read by the foreign peer) shows it there."""
    domain = random_domain()
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "lockstep")
    try:
        over = subprocess.run([binary("learner"), "eval", "--checkpoint", drive_checkpoint, "--world", "corridor",
                               "--trials", "5", "--transport", "ros2", "--output", tmp_path / "zenoh.json"],
                              env={"ROS_DOMAIN_ID": str(domain), **node_env(router)}, capture_output=True, text=True,
                              timeout=300)
        assert over.returncode == 0, over.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()
    inproc = subprocess.run([binary("learner"), "eval", "--checkpoint", drive_checkpoint, "--world", "corridor",
                             "--trials", "5", "--output", tmp_path / "inproc.json"], capture_output=True, text=True,
                            timeout=300)
    assert inproc.returncode == 0, inproc.stderr[-3000:]
    trials = [json.loads((tmp_path / f"{k}.json").read_text())["trials"] for k in ("zenoh", "inproc")]
    assert [(t["outcome"], t["steps"]) for t in trials[0]] == [(t["outcome"], t["steps"]) for t in trials[1]]

    session = foreign_session(router)
    goals, odoms = [], []
    # /goal_pose is transient local: read as rmw_zenoh reads such a topic, by an advanced
    # subscriber that queries the publisher's cache (sim_stub publishes its goal once, as
    # it starts, possibly before it knows of this subscriber).
    subs = [zenoh.ext.declare_advanced_subscriber(
                session, f"{domain}/goal_pose/geometry_msgs::msg::dds_::PoseStamped_/*",
                lambda s: goals.append(TYPES.deserialize_cdr(s.payload.to_bytes(), "geometry_msgs/msg/PoseStamped")),
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True), subscriber_detection=True),
            session.declare_subscriber(f"{domain}/odom/nav_msgs::msg::dds_::Odometry_/*",
                                       lambda s: odoms.append(TYPES.deserialize_cdr(s.payload.to_bytes(),
                                                                                    "nav_msgs/msg/Odometry")))]
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim2.log", env=node_env(router))
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--max-goals", "1"], domain,
                 tmp_path / "drive.log", env=node_env(router))
    try:
        drive.proc.wait(timeout=120)
        assert drive.proc.returncode == 0 and "goal reached" in drive.output(), drive.output()[-3000:]
        time.sleep(0.3)
        assert goals and odoms, sim.output()[-2000:]
        g, p = goals[-1].pose.position, odoms[-1].pose.pose.position
        assert ((g.x - p.x) ** 2 + (g.y - p.y) ** 2) ** 0.5 < 0.3
    finally:
        drive.stop()
        for s in subs:
            s.undeclare()
        session.close()
        assert sim.stop() == 0, sim.output()


def test_apex_actors_feed_a_learner_over_zenoh(tmp_path, router):
    """An Ape-X actor drives two robots and feeds the learner (TransitionBatch up, Weights
    down, the latter transient local), all on Zenoh."""
    domain = random_domain()
    env = node_env(router)
    sim = sim_on_zenoh(router, domain, tmp_path / "sim.log", "--mode", "lockstep", "--robots", "2")
    out = tmp_path / "run"
    actor = Node([binary("learner"), "actor", "--params", CORRIDOR, "--index", 0, "--actors", 1, "--robots", 2,
                  "--domain-id", domain], domain, tmp_path / "actor.log", env=env)
    learner = Node([binary("learner"), "train", "--params", CORRIDOR, "--transport", "actors", "--output", out,
                    "--domain-id", domain, "--episodes", "40"], domain, tmp_path / "learner.log", env=env)
    try:
        learner.proc.wait(timeout=240)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        assert "training done" in learner.output()
        assert actor.wait_for_output("first weights from the learner", 1.0), actor.output()[-2000:]
    finally:
        learner.stop()
        actor.stop()
        assert sim.stop() == 0, sim.output()


def test_an_unknown_rmw_implementation_is_named(tmp_path):
    done = subprocess.run([binary("sim_stub"), "--world", "corridor"], env={"RMW_IMPLEMENTATION": "rmw_nosuch_cpp"},
                          capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert "RMW_IMPLEMENTATION" in done.stderr and "rmw_nosuch_cpp" in done.stderr, done.stderr
