"""Least privilege on Zenoh, by role (`params/security/zenoh_roles.toml`, the router's rules
written by `scripts/make-keystore`): the roles cover what the running nodes do and no more,
and a foreign PyPI eclipse-zenoh peer holding each certificate in turn (and one the roles do
not name) tries every channel on every key the nodes use: put, delete, subscribe, serve
(impersonating a service), call, and announce itself in the graph. Each is allowed exactly
where its role says."""

import importlib.util
import shutil
import subprocess
import threading
import time

import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT, Node, binary, random_domain
from test_learner_ros2 import rows, train_args
from test_zenoh import free_port
from test_zenoh_security import env_of, session_of

TYPES = get_typestore(Stores.ROS2_JAZZY)
_spec = importlib.util.spec_from_file_location("zenoh_acl", ROOT / "scripts/zenoh_acl.py")
acl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(acl)
ROLES = acl.load_roles(ROOT / "params/security/zenoh_roles.toml")
# The certificates the tests hold, by their config's name, and the role each has.
IDENTITIES = {"sim_stub": "simulator", "learner": "learner", "map_server": "map_server", "operator": "operator",
              "observer": "observer", "stranger": None}
NODE_ROLES = {"sim_stub": "simulator", "learner": "learner"}
# What the roles grant that the graph of the runs below does not show, each with the
# setting that uses it.
UNSEEN = {
    ("learner", "subscribe", "clock"): "use_sim_time: true (the learner against Gazebo or a bag)",
    ("learner", "subscribe", "plan"): "route.source: plan (a Nav2 planner's path)",
    ("learner", "call", "reset_world"): "reset.kind: std_srvs against Gazebo",
    ("learner", "call", "reset_simulation"): "reset.kind: std_srvs against Gazebo",
}
PAPER = ROOT / "results/table2/ddqn_per_paper"
# The generalist reads its route from /map.
GENERALIST = ROOT / "results/generalisation/ddqn_per_gen"


@pytest.fixture(scope="module")
def keystore(tmp_path_factory):
    """The default keystore (all four roles), and a certificate from the same CA for an
    enclave no role lists, as a lab's stray or stolen one would be."""
    path = tmp_path_factory.mktemp("keystore")
    done = subprocess.run([ROOT / "scripts/make-keystore", path], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    z = path / "zenoh"
    ext = z / "stranger.ext"
    ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=clientAuth\n")
    for cmd in (["genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", z / "stranger.key.pem"],
                ["req", "-new", "-key", z / "stranger.key.pem", "-out", z / "stranger.req.pem",
                 "-subj", "/CN=\\/lab\\/stranger"],
                ["x509", "-req", "-in", z / "stranger.req.pem", "-CA", path / "public/ca.cert.pem",
                 "-CAkey", path / "private/ca.key.pem", "-out", z / "stranger.cert.pem", "-days", "30",
                 "-extfile", ext]):
        subprocess.run(["openssl", *cmd], check=True, capture_output=True)
    (z / "stranger.json5").write_text((z / "observer.json5").read_text().replace("observer.", "stranger."))
    return z


@pytest.fixture(scope="module")
def endpoint(keystore, tmp_path_factory):
    endpoint = f"tls/localhost:{free_port()}"
    log = tmp_path_factory.mktemp("router") / "router.log"
    router = Node([ROOT / "scripts/zenoh-router", "--config", keystore / "router.json5", "--listen", endpoint], 0, log)
    try:
        assert router.wait_for_output("listening on", 20.0), router.output()
        yield endpoint
    finally:
        router.stop()


def grants(role, kind, name):
    """Whether `role` (None: no role) may `kind` ("publish", ...) on ROS name `name`."""
    return role is not None and any(n == name or n == "**" for n in ROLES[role][kind])


class Graph:
    """The entities the running nodes announce (their `@ros2_lv` tokens), read by an
    observer: {(node, kind, name): (type, hash)}, kind as rmw_zenoh writes it."""

    def __init__(self, session, domain):
        self.entities, self.lock = {}, threading.Lock()
        self.sub = session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", self.on_token, history=True)

    def on_token(self, sample):
        chunks = str(sample.key_expr).split("/")
        if len(chunks) >= 13:
            kind, node, name, type_name, hash_ = chunks[5], chunks[8], chunks[9], chunks[10], chunks[11]
            with self.lock:
                self.entities[(node, kind, name.replace("%", "/").lstrip("/"))] = (type_name, hash_)


@pytest.fixture(scope="module")
def graph(keystore, endpoint, tmp_path_factory):
    """What sim_stub and the learner announce while they train (lockstep) and drive
    (realtime), on one domain each; gathered once for the module's tests."""
    logs = tmp_path_factory.mktemp("graph")
    observer = session_of(keystore, endpoint, "observer")
    seen = {}
    try:
        for mode in ("train", "drive"):
            domain = random_domain()
            g = Graph(observer, domain)
            sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep" if mode == "train" else "realtime",
                        "--domain-id", domain], domain, logs / f"sim_{mode}.log", env=env_of(keystore, endpoint, "sim_stub"))
            learner = Node(train_args(logs / "run", "ros2", 2) if mode == "train" else
                           [binary("learner"), "drive", "--checkpoint", GENERALIST, "--domain-id", str(domain)],
                           domain, logs / f"learner_{mode}.log", env=env_of(keystore, endpoint, "learner"))
            try:
                end = time.monotonic() + 30
                while time.monotonic() < end and not any(k[0] == "learner" and k[1] == "MS" for k in g.entities):
                    time.sleep(0.2)
                time.sleep(2.0)
            finally:
                learner.stop()
                sim.stop()
                g.sub.undeclare()
            assert any(k[0] == "learner" for k in g.entities), learner.output()[-3000:]
            seen.update(g.entities)
    finally:
        observer.close()
    return seen


KIND_OF = {"MP": "publish", "MS": "subscribe", "SS": "serve", "SC": "call"}


def test_the_roles_grant_what_the_running_nodes_do_and_no_more(graph):
    """Every topic and service a running node announces is granted to its node's role, and
    every grant of those roles is one the nodes were seen to use (or a setting's, listed in
    UNSEEN): a new topic in a node fails here until its role has it."""
    missing = sorted(f"{NODE_ROLES[node]} lacks {KIND_OF[kind]} {name} ({node} {kind})"
                     for (node, kind, name) in graph if node in NODE_ROLES and not grants(NODE_ROLES[node],
                                                                                          KIND_OF[kind], name))
    assert not missing, "\n".join(missing)
    used = {(NODE_ROLES[node], KIND_OF[kind], name) for (node, kind, name) in graph if node in NODE_ROLES}
    extra = sorted(f"{role} is granted {kind} {name}, which no run used"
                   for role in set(NODE_ROLES.values()) for kind in KIND_OF.values() for name in ROLES[role][kind]
                   if (role, kind, name) not in used and (role, kind, name) not in UNSEEN)
    assert not extra, "\n".join(extra)
    # The operator's and observer's grants are on keys the nodes use, and only those.
    names = {name for (_, _, name) in graph}
    for role in ("operator", "observer"):
        for kind in KIND_OF.values():
            for name in ROLES[role][kind]:
                assert name == "**" or name in names, f"{role} is granted {kind} {name}, which no node uses"


OPS = ("put", "delete", "subscriber", "queryable", "query", "token")


def keys_of(graph, domain):
    """{ROS name: (data key, is_service)} for everything the nodes use, on `domain`."""
    out = {}
    for (node, kind, name), (type_name, hash_) in graph.items():
        out[name] = (f"{domain}/{name}/{type_name}/{hash_}", kind in ("SS", "SC"))
    return out


def wait_until(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        time.sleep(0.05)


@pytest.mark.parametrize("op", OPS)
@pytest.mark.parametrize("identity", list(IDENTITIES))
def test_each_channel_is_allowed_exactly_where_the_role_says(graph, keystore, endpoint, identity, op):
    """One certificate, one kind of message, every key the nodes use (on a domain of its
    own, without the nodes: the helpers stand in for them, each with the certificate of a
    role that may do its part). What got through is compared with what the role grants."""
    role = IDENTITIES[identity]
    domain = random_domain()
    keys = keys_of(graph, domain)
    marker = f"probe {identity} {op}".encode()
    peer = session_of(keystore, endpoint, identity)
    helpers = {}

    def helper(name):
        if name not in helpers:
            helpers[name] = session_of(keystore, endpoint, name)
        return helpers[name]

    def holder(kind, name):
        """A certificate (of the test's) whose role may `kind` on `name`."""
        return next((i for i, r in IDENTITIES.items() if i != "observer" and r and grants(r, kind, name)), None)

    got, expected, undeclare = set(), set(), []
    try:
        if op in ("put", "delete"):
            # An observer (which may read everything) sees what the router let in.
            witness = helper("observer")
            kind = zenoh.SampleKind.PUT if op == "put" else zenoh.SampleKind.DELETE

            def seen(s):
                if s.kind == kind and (op == "delete" or s.payload.to_bytes() == marker):
                    got.add(str(s.key_expr).split("/")[1])
            undeclare.append(witness.declare_subscriber(f"{domain}/**", seen))
            time.sleep(1.0)
            for name, (key, service) in keys.items():
                if not service:
                    peer.put(key, marker) if op == "put" else peer.delete(key)
                    if op == "put" and grants(role, "publish", name):
                        expected.add(name.split("/")[0])
            wait_until(lambda: got >= expected, 3.0)
            time.sleep(0.5)
        elif op == "subscriber":
            topics = {n: k for n, (k, service) in keys.items() if not service}
            for name, key in topics.items():
                undeclare.append(peer.declare_subscriber(
                    key, lambda s, n=name: got.add(n) if s.payload.to_bytes() == marker else None))
                if grants(role, "subscribe", name):
                    expected.add(name)
            time.sleep(1.0)
            for name, key in topics.items():
                feeder = holder("publish", name)
                assert feeder, f"no role of the test's publishes {name}"
                helper(feeder).put(key, marker)
            wait_until(lambda: got >= expected, 3.0)
            time.sleep(0.5)
        elif op == "queryable":
            # Impersonating a service: does any caller the roles allow get this answer?
            services = {n: k for n, (k, service) in keys.items() if service}
            for name, key in services.items():
                undeclare.append(peer.declare_queryable(key, lambda q: q.reply(q.key_expr, marker)))
            time.sleep(1.0)
            pending = {}
            for name, key in services.items():
                caller = holder("call", name)
                if caller:
                    pending[name] = helper(caller).get(key, timeout=2.0)
                    if grants(role, "serve", name):
                        expected.add(name)
            for name, replies in pending.items():
                if any(r.ok and r.ok.payload.to_bytes() == marker for r in replies):
                    got.add(name)
        elif op == "query":
            services = {n: k for n, (k, service) in keys.items() if service}
            for name, key in services.items():
                server = holder("serve", name)
                assert server, f"no role of the test's serves {name}"
                undeclare.append(helper(server).declare_queryable(key, lambda q: q.reply(q.key_expr, marker)))
                if grants(role, "call", name):
                    expected.add(name)
            time.sleep(1.0)
            pending = {name: peer.get(key, timeout=2.0) for name, key in services.items()}
            for name, replies in pending.items():
                if any(r.ok and r.ok.payload.to_bytes() == marker for r in replies):
                    got.add(name)
        else:
            # A graph token claiming a publisher of each topic and a server of each service.
            witness = helper("observer")

            def seen(s):
                chunks = str(s.key_expr).split("/")
                if s.kind == zenoh.SampleKind.PUT and len(chunks) >= 13 and chunks[8] == "probe":
                    got.add(chunks[9].replace("%", "/").lstrip("/"))
            undeclare.append(witness.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", seen))
            time.sleep(0.5)
            zid = str(peer.zid())
            for i, (name, (key, service)) in enumerate(keys.items()):
                type_name, hash_ = key.rsplit("/", 2)[1:]
                code = "SS" if service else "MP"
                token = (f"@ros2_lv/{domain}/{zid}/0/{i + 1}/{code}/%/%/probe/%{name.replace('/', '%')}/"
                         f"{type_name}/{hash_}/::,1:,:,:,,")
                undeclare.append(peer.liveliness().declare_token(token))
                if grants(role, "serve" if service else "publish", name):
                    expected.add(name)
            wait_until(lambda: got >= expected, 3.0)
            time.sleep(0.5)
    finally:
        for u in undeclare:
            u.undeclare()
        peer.close()
        for h in helpers.values():
            h.close()
    assert got == expected, (f"{identity} ({role or 'no role'}) {op}: got through where the role does not say "
                             f"{sorted(got - expected)}; refused where it says {sorted(expected - got)}")


def wait_for_log(node, text, timeout, after=0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if node.output().count(text) > after:
            return True
        time.sleep(0.1)
    return False


def serialize(ros_type, msg):
    return bytes(TYPES.serialize_cdr(msg, ros_type))


def pose_stamped(x, y):
    T = TYPES.types
    return serialize("geometry_msgs/msg/PoseStamped", T["geometry_msgs/msg/PoseStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="map"),
        pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                          orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))))


def test_the_observer_cannot_steer_or_fool_the_learner_and_the_operator_can(graph, keystore, endpoint, tmp_path):
    """The issue's case: the observer's /goal_pose (and false /scan, /odom, /tf, /map,
    /clock) never reach the driving learner; the operator's goal does, and the learner
    drives to it."""
    domain = random_domain()
    keys = keys_of(graph, domain)
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log", env=env_of(keystore, endpoint, "sim_stub"))
    drive = Node([binary("learner"), "drive", "--checkpoint", PAPER, "--domain-id", str(domain)], domain,
                 tmp_path / "drive.log", env=env_of(keystore, endpoint, "learner"))
    observer = session_of(keystore, endpoint, "observer")
    operator = session_of(keystore, endpoint, "operator")
    try:
        assert wait_for_log(drive, "new goal", 30.0), drive.output()[-3000:]
        goals = drive.output().count("new goal")
        time.sleep(1.0)
        # Garbage on every topic the learner reads, and a goal at (2.6, 2.6).
        for _ in range(20):
            observer.put(keys["goal_pose"][0], pose_stamped(2.6, 2.6))
            for name in ("scan", "odom", "tf", "tf_static", "map", "clock"):
                observer.put(keys[name][0], b"\x00\x01\x00\x00" + b"\xff" * 64)
            time.sleep(0.05)
        time.sleep(1.0)
        out = drive.output()
        assert out.count("new goal") == goals and "x=2.6" not in out, out[-3000:]
        assert "deserializ" not in out.lower() and "malformed" not in out.lower(), out[-3000:]
        # The operator's goal is taken.
        operator.put(keys["goal_pose"][0], pose_stamped(-0.7, 0.4))
        assert wait_for_log(drive, "new goal", 10.0, after=goals), drive.output()[-3000:]
        taken = drive.output().rsplit("new goal", 1)[1].splitlines()[0]
        assert "x=-0.7" in taken and "y=0.4" in taken, drive.output()[-2000:]
        assert wait_for_log(drive, "goal reached", 90.0, after=drive.output().count("goal reached")), \
            drive.output()[-3000:]
    finally:
        observer.close()
        operator.close()
        drive.stop()
        assert sim.stop() == 0, sim.output()[-2000:]


def test_an_impersonated_reset_answers_nobody_and_the_learner_trains(keystore, endpoint, tmp_path):
    """The observer's queryable on the reset services hears no call: the learner's resets
    reach sim_stub, and a short run trains as without it."""
    domain = random_domain()
    observer = session_of(keystore, endpoint, "observer")
    calls = []
    fakes = [observer.declare_queryable(f"{domain}/{name}/**", lambda q: (calls.append(1), q.reply(q.key_expr, b"")))
             for name in ("sim_stub/reset_episode", "reset_world", "reset_simulation")]
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log",
               env=env_of(keystore, endpoint, "sim_stub"))
    try:
        done = subprocess.run(train_args(tmp_path / "run", "ros2", 4), capture_output=True, text=True, timeout=300,
                              env={"ROS_DOMAIN_ID": str(domain), **env_of(keystore, endpoint, "learner")})
        assert done.returncode == 0, done.stderr[-3000:]
        assert len(rows(tmp_path / "run" / "metrics.csv")) == 5
        assert not calls, "the observer's queryable answered a reset"
    finally:
        for f in fakes:
            f.undeclare()
        observer.close()
        assert sim.stop() == 0, sim.output()[-2000:]


def test_nodes_refuse_to_start_without_their_certificate(keystore, tmp_path):
    """A secure session config whose key is missing (a keystore without this identity) is
    refused by name before the node starts."""
    broken = tmp_path / "learner.json5"
    broken.write_text((keystore / "learner.json5").read_text().replace("learner.key.pem", "nobody.key.pem"))
    for argv in ([binary("sim_stub"), "--world", "empty"], [binary("learner"), "drive", "--checkpoint", PAPER]):
        done = subprocess.run(argv, capture_output=True, text=True, timeout=60,
                              env={"RMW_IMPLEMENTATION": "rmw_zenoh_cpp", "ZENOH_SESSION_CONFIG_URI": str(broken),
                                   "ROS_DOMAIN_ID": str(random_domain())})
        assert done.returncode != 0
        assert "connect_private_key" in done.stderr and "nobody.key.pem" in done.stderr, done.stderr[-2000:]


def test_make_keystore_refuses_bad_roles_and_leaves_the_keystore_as_it_was(keystore, tmp_path):
    """An enclave no role lists, a role the file does not have, a roles file with an unknown
    field: each an error naming it, and nothing written."""
    ks = tmp_path / "ks"
    shutil.copytree(keystore.parent, ks, symlinks=True)
    before = {p: p.read_bytes() for p in ks.rglob("*") if p.is_file()}
    bad_roles = tmp_path / "roles.toml"
    bad_roles.write_text('[pilot]\nenclaves = ["/x/pilot"]\npublsh = ["cmd_vel"]\n')
    for args, env, says in ((["/pernav/intruder"], {}, "/pernav/intruder: no role lists it"),
                            (["/pernav/intruder=admin"], {}, "unknown role 'admin'"),
                            (["/x/pilot"], {"PERNAV_ZENOH_ROLES": str(bad_roles)}, "unknown field 'publsh'")):
        done = subprocess.run([ROOT / "scripts/make-keystore", ks, *args], capture_output=True, text=True, timeout=60,
                              env={"PATH": "/usr/bin:/bin", **env})
        assert done.returncode != 0 and says in done.stderr, (args, done.stderr)
    # The stranger's certificate in the keystore has no role: regenerating refuses too.
    done = subprocess.run([ROOT / "scripts/make-keystore", ks, "/pernav/observer"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode != 0 and "/lab/stranger, which no role lists" in done.stderr, done.stderr
    after = {p: p.read_bytes() for p in ks.rglob("*") if p.is_file()}
    assert after == before
    assert not list(tmp_path.glob("ks.partial.*"))
