"""Who may command the robot, on Zenoh: mutual TLS with certificates from
`scripts/make-keystore` and the router's access control. The foreign peer is PyPI
eclipse-zenoh: without a certificate it cannot connect; with one the rules give only
reading, its /cmd_vel and reset calls are refused; the learner, allowed, trains."""

import subprocess
import time

import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT, binary
from peer import Node, random_domain
from test_learner_ros2 import rows, train_args
from test_zenoh import free_port

TYPES = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope="module")
def keystore(tmp_path_factory):
    path = tmp_path_factory.mktemp("keystore")
    done = subprocess.run([ROOT / "scripts/make-keystore", path, "/pernav/sim_stub", "/pernav/learner",
                           "/pernav/observer"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return path / "zenoh"


@pytest.fixture
def secure_router(tmp_path, keystore):
    """The keystore's router (mTLS, access control) on a free port; yields the endpoint."""
    endpoint = f"tls/localhost:{free_port()}"
    router = Node([ROOT / "scripts/zenoh-router", "--config", keystore / "router.json5", "--listen", endpoint], 0,
                  tmp_path / "router.log")
    try:
        assert router.wait_for_output("listening on", 20.0), router.output()
        yield endpoint
    finally:
        router.stop()


def env_of(keystore, endpoint, name):
    return {"RMW_IMPLEMENTATION": "rmw_zenoh_cpp", "ZENOH_SESSION_CONFIG_URI": str(keystore / f"{name}.json5"),
            "ZENOH_CONFIG_OVERRIDE": f'connect/endpoints=["{endpoint}"]'}


def session_of(keystore, endpoint, name):
    conf = zenoh.Config.from_file(str(keystore / f"{name}.json5"))
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    return zenoh.open(conf)


def test_the_authorised_learner_trains_over_mutual_tls(tmp_path, keystore, secure_router):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log",
               env=env_of(keystore, secure_router, "sim_stub"))
    try:
        done = subprocess.run(train_args(tmp_path / "run", "ros2", 6), capture_output=True, text=True, timeout=300,
                              env={"ROS_DOMAIN_ID": str(domain), **env_of(keystore, secure_router, "learner")})
        assert done.returncode == 0, done.stderr[-3000:]
        assert len(rows(tmp_path / "run" / "metrics.csv")) == 7
    finally:
        assert sim.stop() == 0, sim.output()


def position(odoms):
    p = odoms[-1].pose.pose.position
    return p.x, p.y


def test_only_the_learner_may_command_or_reset(tmp_path, keystore, secure_router):
    """A peer without a certificate cannot connect. One whose certificate the rules give
    only reading gets /scan and /odom, but its /cmd_vel is dropped at the router (the robot
    does not move) and its reset calls get no answer."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", f'["{secure_router}"]')
    conf.insert_json5("transport/link/tls/root_ca_certificate", f'"{keystore.parent / "public/ca.cert.pem"}"')
    with pytest.raises(Exception, match="Unable to connect"):
        zenoh.open(conf)

    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain],
               domain, tmp_path / "sim.log", env=env_of(keystore, secure_router, "sim_stub"))
    observer = session_of(keystore, secure_router, "observer")
    scans, odoms = [], []
    subs = [observer.declare_subscriber(f"{domain}/scan/**", lambda s: scans.append(s)),
            observer.declare_subscriber(f"{domain}/odom/**", lambda s: odoms.append(
                TYPES.deserialize_cdr(s.payload.to_bytes(), "nav_msgs/msg/Odometry")))]
    Twist, Vector3 = TYPES.types["geometry_msgs/msg/Twist"], TYPES.types["geometry_msgs/msg/Vector3"]
    forward = bytes(TYPES.serialize_cdr(Twist(linear=Vector3(x=0.2, y=0.0, z=0.0),
                                              angular=Vector3(x=0.0, y=0.0, z=0.5)), "geometry_msgs/msg/Twist"))
    try:
        end = time.monotonic() + 20
        while (not scans or not odoms) and time.monotonic() < end:
            time.sleep(0.05)
        assert scans and odoms, "the observer may read /scan and /odom: " + sim.output()[-2000:]
        start = position(odoms)
        for _ in range(40):  # 2 s of commands on rmw_zenoh's /cmd_vel key
            observer.put(f"{domain}/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
                         "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a", forward)
            time.sleep(0.05)
        time.sleep(0.3)
        x, y = position(odoms)
        assert abs(x - start[0]) < 1e-6 and abs(y - start[1]) < 1e-6, "the robot moved on a refused command"
        replies = list(observer.get(f"{domain}/reset_world/**", timeout=2.0))
        assert not [r for r in replies if r.ok], "a refused reset call was answered"
        # Its reads go on: the refusal is of those two, not of the peer.
        before = len(scans)
        time.sleep(0.5)
        assert len(scans) > before
    finally:
        for s in subs:
            s.undeclare()
        observer.close()
        assert sim.stop() == 0, sim.output()


def test_the_learner_is_allowed_what_the_observer_is_refused(tmp_path, keystore, secure_router):
    """The same command from the learner's certificate moves the robot: the refusal above
    is the rules', not a broken route."""
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain],
               domain, tmp_path / "sim.log", env=env_of(keystore, secure_router, "sim_stub"))
    learner = session_of(keystore, secure_router, "learner")
    odoms = []
    sub = learner.declare_subscriber(f"{domain}/odom/nav_msgs::msg::dds_::Odometry_/*", lambda s: odoms.append(
        TYPES.deserialize_cdr(s.payload.to_bytes(), "nav_msgs/msg/Odometry")))
    Twist, Vector3 = TYPES.types["geometry_msgs/msg/Twist"], TYPES.types["geometry_msgs/msg/Vector3"]
    forward = bytes(TYPES.serialize_cdr(Twist(linear=Vector3(x=0.2, y=0.0, z=0.0),
                                              angular=Vector3(x=0.0, y=0.0, z=0.5)), "geometry_msgs/msg/Twist"))
    try:
        end = time.monotonic() + 20
        while not odoms and time.monotonic() < end:
            time.sleep(0.05)
        assert odoms, sim.output()[-2000:]
        start = position(odoms)
        for _ in range(40):
            learner.put(f"{domain}/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
                        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a", forward)
            time.sleep(0.05)
        time.sleep(0.3)
        x, y = position(odoms)
        assert ((x - start[0]) ** 2 + (y - start[1]) ** 2) ** 0.5 > 0.1
    finally:
        sub.undeclare()
        learner.close()
        assert sim.stop() == 0, sim.output()
