"""Both nodes on Zenoh (RMW_IMPLEMENTATION=rmw_zenoh_cpp) through a router on a free port,
and PyPI eclipse-zenoh as a peer nobody here wrote, reading and commanding by rmw_zenoh's
key expressions."""

import socket
import subprocess
import threading
import time

import pytest
import zenoh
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


def test_an_unknown_rmw_implementation_is_named(tmp_path):
    done = subprocess.run([binary("sim_stub"), "--world", "corridor"], env={"RMW_IMPLEMENTATION": "rmw_nosuch_cpp"},
                          capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert "RMW_IMPLEMENTATION" in done.stderr and "rmw_nosuch_cpp" in done.stderr, done.stderr
