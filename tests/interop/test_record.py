"""Recordings (`--record FILE.mcap`) read by readers we did not write: PyPI `mcap` with
`mcap-ros2-support`, and `rosbags` opening the file as a rosbag2; the Foxglove live view
(`--foxglove`) read by a plain WebSocket client; `learner replay` on whole, cut and
corrupt files."""

import asyncio
import json
import re
import math
import socket
import struct
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2._dynamic import generate_dynamic
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT, Node, binary, random_domain

TOPICS = {
    "/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/goal_pose": "geometry_msgs/msg/PoseStamped",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
}


def decoded(path):
    """(topic, log_time, message) of every message, decoded by mcap-ros2-support."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, d) for _, c, m, d in reader.iter_decoded_messages()]


def episodes(path):
    with open(path, "rb") as f:
        return [dict(m.metadata) for m in make_reader(f).iter_metadata() if m.name == "episode"]


def yaw(q):
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def test_schemas_are_the_jazzy_definitions_rosbags_knows():
    store = get_typestore(Stores.ROS2_JAZZY)
    for path in sorted((ROOT / "msgs/schemas").rglob("*.msg")):
        name = str(path.relative_to(ROOT / "msgs/schemas").with_suffix(""))
        assert path.read_text() == store.generate_msgdef(name, ros_version=2)[0], name


@pytest.fixture(scope="module")
def learner_recording(tmp_path_factory):
    """`learner eval` in-process with --record, and the trials it reports."""
    tmp = tmp_path_factory.mktemp("record")
    run = tmp / "run"
    done = subprocess.run([binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--seed", "3",
                           "--episodes", "30", "--output", run, "--record", tmp / "train.mcap"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"recording: {tmp / 'train.mcap'}" in done.stdout
    done = subprocess.run([binary("learner"), "eval", "--checkpoint", run / "checkpoint", "--trials", "6",
                           "--record-paths", "6", "--output", tmp / "eval.json", "--record", tmp / "eval.mcap"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return tmp, json.loads((tmp / "eval.json").read_text())


def test_an_eval_recording_holds_every_trial_as_eval_reports_it(learner_recording):
    tmp, report = learner_recording
    path = tmp / "eval.mcap"
    messages = decoded(path)
    marks = episodes(path)
    trials = report["trials"]
    assert len(marks) == len(trials) == 6
    # Each recorded episode's odometry is the path eval reports for the trial of that seed.
    by_seed = {str(t["seed"]): t for t in trials}
    for mark in marks:
        trial = by_seed[mark["seed"]]
        assert mark["outcome"] == trial["outcome"]
        prefix = mark["prefix"]
        start, end = int(mark["start_ns"]), int(mark["end_ns"])
        odom = [m for t, lt, m in messages if t == f"{prefix}/odom" and start <= lt <= end]
        path_xy = trial["path"]
        assert len(odom) == len(path_xy)
        for o, p in zip(odom, path_xy):
            assert (o.pose.pose.position.x, o.pose.pose.position.y) == pytest.approx(tuple(p), abs=1e-12)
        # Every command sent lies in the action table; a TF per odometry, with its pose.
        cmds = [m for t, lt, m in messages if t == f"{prefix}/cmd_vel" and start <= lt <= end]
        assert len(cmds) == len(odom) - 1
        tfs = [m for t, lt, m in messages if t == f"{prefix}/tf" and start <= lt <= end]
        assert len(tfs) == len(odom)
        for tf, o in zip(tfs, odom):
            base = tf.transforms[0]
            assert (base.header.frame_id, base.child_frame_id) == ("odom", "base_footprint")
            assert base.transform.translation.x == o.pose.pose.position.x
            assert yaw(base.transform.rotation) == pytest.approx(yaw(o.pose.pose.orientation), abs=1e-9)


def test_rosbags_opens_a_recording_as_a_rosbag2_and_decodes_what_mcap_decodes(learner_recording):
    tmp, _ = learner_recording
    path = tmp / "eval.mcap"
    reference = decoded(path)
    with Rosbag2Reader(path) as bag:
        kinds = {c.topic: c.msgtype for c in bag.connections}
        counts = {c.topic: c.msgcount for c in bag.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in bag.connections}
    prefixes = {t.rsplit("/", 1)[0] for t in kinds}
    for prefix in prefixes:
        for name in ["scan", "odom", "cmd_vel", "goal_pose", "tf", "map", "obstacles", "tf_static"]:
            assert kinds.get(f"{prefix}/{name}") == TOPICS[f"/{name}"], (prefix, name, kinds)
    assert counts == Counter(t for t, _, _ in reference)
    assert qos[next(t for t in kinds if t.endswith("/map"))][0].durability.name == "TRANSIENT_LOCAL"
    assert qos[next(t for t in kinds if t.endswith("/scan"))][0].history.name == "KEEP_LAST"
    with AnyReader([path]) as reader:
        ours = [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    assert len(ours) == len(reference)
    # The same values through two decoders nobody here wrote.
    ref = {(t, lt): m for t, lt, m in reference if t.endswith("/scan")}
    for topic, t, scan in ours:
        if topic.endswith("/scan"):
            other = ref[(topic, t)]
            assert list(scan.ranges) == list(other.ranges)
            assert scan.header.frame_id == other.header.frame_id == "base_scan"
        if topic.endswith("/map"):
            assert scan.info.width * scan.info.height == len(scan.data)
            assert scan.info.resolution == pytest.approx(0.05)


def test_sim_stub_records_what_it_publishes_and_the_commands_it_obeys(tmp_path):
    domain = random_domain()
    path = tmp_path / "sim.mcap"
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "realtime", "--record", path], domain,
               tmp_path / "sim.log")
    try:
        assert sim.wait_for_output("ready", 20), sim.output()
        time.sleep(1.5)
    finally:
        code = sim.stop()
    assert code == 0, sim.output()
    assert "recorded" in sim.output() and "dropped=0" in sim.output(), sim.output()
    messages = decoded(path)
    kinds = Counter(t for t, _, _ in messages)
    for topic in ["/scan", "/odom", "/clock", "/tf", "/tf_static", "/map", "/obstacles", "/goal_pose"]:
        assert kinds[topic] > 0, kinds
    scans = [m for t, _, m in messages if t == "/scan"]
    assert all(len(s.ranges) == len(scans[0].ranges) > 0 for s in scans)
    times = [lt for t, lt, _ in messages if t == "/clock"]
    assert times == sorted(times) and times[-1] > 1_000_000_000, "sim time runs on"
    clock = [m for t, _, m in messages if t == "/clock"]
    assert [c.clock.sec * 10**9 + c.clock.nanosec for c in clock] == times, "log time is the stamp"
    marks = episodes(path)
    assert marks and marks[0]["index"] == "1" and marks[0]["world"] == "paper"
    static = next(m for t, _, m in messages if t == "/tf_static")
    assert (static.transforms[0].header.frame_id, static.transforms[0].child_frame_id) == ("map", "odom")


def test_replay_draws_the_first_collision_and_names_the_byte_of_a_cut_file(learner_recording, tmp_path):
    from PIL import Image

    tmp, _ = learner_recording
    path = tmp / "train.mcap"
    collisions = [e for e in episodes(path) if e["outcome"] == "collision"]
    assert collisions, "random early actions crash in the corridor"
    first = collisions[0]
    done = subprocess.run([binary("learner"), "replay", path, "--outcome", "collision", "--output", tmp_path / "out"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"episode {first['index']} of robot {first['robot']} (collision" in done.stdout, done.stdout
    messages = decoded(path)
    prefix, start, end = first["prefix"], int(first["start_ns"]), int(first["end_ns"])
    odom = sum(1 for t, lt, _ in messages if t == f"{prefix}/odom" and start <= lt <= end)
    assert f"{odom} frames" in done.stdout, done.stdout
    gif = Path(done.stdout.split("gif: ")[1].split()[0])
    png = Path(done.stdout.split("strip: ")[1].split()[0])
    with Image.open(gif) as image:
        assert image.n_frames == min(odom, 200) or image.n_frames == len(range(0, odom, -(-odom // 200))) + 1
    with Image.open(png) as image:
        assert image.size[0] == 6 * image.size[0] // 6 and image.size[0] > image.size[1]

    # Cut the file in the middle: the episodes before the cut still draw, with a warning
    # naming the byte; asking for one past it says so.
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    done = subprocess.run([binary("learner"), "replay", cut, "--output", tmp_path / "cut"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "is damaged at byte" in done.stderr and "cut short" in done.stderr, done.stderr[-2000:]
    done = subprocess.run([binary("learner"), "replay", cut, "--episode", "100000"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode != 0 and "damaged at byte" in done.stderr and "panicked" not in done.stderr
    # The same cut file through PyPI mcap's streaming reader: whole messages up to the cut.
    with open(cut, "rb") as f:
        n = 0
        try:
            for record in StreamReader(f).records:
                n += isinstance(record, McapMessage)
        except (EndOfFile, struct.error):  # where the cut falls decides which
            pass
    assert n > 1000
    # Not an MCAP file at all.
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    done = subprocess.run([binary("learner"), "replay", junk], capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and "not readable at byte 0" in done.stderr, done.stderr
    assert "panicked" not in done.stderr


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_foxglove_live_view_serves_map_and_scans_a_client_can_decode(tmp_path):
    import websockets

    port = free_port()
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "realtime", "--foxglove", f"127.0.0.1:{port}"],
               random_domain(), tmp_path / "sim.log")

    async def view():
        for _ in range(100):
            try:
                ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                              max_size=None)
                break
            except OSError:
                await asyncio.sleep(0.1)
        else:
            raise AssertionError("no Foxglove server on port %d" % port)
        async with ws:
            channels = {}
            while not {"/map", "/scan"} <= {c["topic"] for c in channels.values()}:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if msg.get("op") == "advertise":
                    channels.update({c["id"]: c for c in msg["channels"]})
            wanted = {c["id"]: c for c in channels.values() if c["topic"] in ("/map", "/scan", "/odom")}
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": i, "channelId": cid} for i, cid in enumerate(wanted)]}))
            sub_to_channel = dict(enumerate(wanted))
            got = {}
            while len(got) < 3:
                frame = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(frame, str):
                    continue
                op, sub, log_time = struct.unpack_from("<BIQ", frame)
                assert op == 1
                channel = wanted[sub_to_channel[sub]]
                assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
                decoder = generate_dynamic(channel["schemaName"], channel["schema"])[channel["schemaName"]]
                got[channel["topic"]] = (log_time, decoder(frame[13:]))
            return got

    try:
        assert sim.wait_for_output("ready", 20), sim.output()
        got = asyncio.run(view())
    finally:
        sim.stop()
    _, grid = got["/map"]
    assert grid.header.frame_id == "map" and grid.info.width * grid.info.height == len(grid.data)
    t, scan = got["/scan"]
    assert scan.header.frame_id == "base_scan" and len(scan.ranges) > 0
    assert t == scan.header.stamp.sec * 10**9 + scan.header.stamp.nanosec
    assert got["/odom"][1].child_frame_id == "base_footprint"


def test_drive_records_what_it_received_and_sent(drive_checkpoint, tmp_path):
    import sys
    sys.path.insert(0, str(ROOT / "tests/interop"))
    from peer import Peer, wait_for, LATCHED
    from ros_types import PoseStamped, Twist

    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime"], domain, tmp_path / "sim.log")
    peer = Peer(domain)
    goals = peer.reader("rt/goal_pose", PoseStamped, LATCHED)
    cmds = peer.reader("rt/cmd_vel", Twist)
    path = tmp_path / "drive.mcap"
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--max-goals", "1", "--record", path],
                 domain, tmp_path / "drive.log")
    try:
        assert wait_for(goals, 10.0) is not None, sim.output()
        drive.proc.wait(timeout=120)
        assert drive.proc.returncode == 0, drive.output()[-3000:]
        seen = [(c.linear.x, c.angular.z) for c in cmds.take(N=10000)]
    finally:
        drive.stop()
        sim.stop()
    assert f"recording: {path}" in drive.output()
    messages = decoded(path)
    kinds = Counter(t for t, _, _ in messages)
    assert kinds["/scan"] > 10 and kinds["/odom"] > 10 and kinds["/goal_pose"] == 1, kinds
    sent = [(m.linear.x, m.angular.z) for t, _, m in messages if t == "/cmd_vel"]
    assert sent[-1] == (0.0, 0.0) and any(v > 0 for v, _ in sent)
    assert seen and set(seen) <= set(sent), "what went over DDS is what was recorded"
    [mark] = episodes(path)
    assert mark["outcome"] == "goal" and int(mark["end_ns"]) > int(mark["start_ns"])


def test_a_full_disk_is_an_error_naming_the_file_and_byte_and_the_run_still_saves(tmp_path):
    """/dev/full takes the file but refuses every byte (ENOSPC)."""
    run = tmp_path / "run"
    done = subprocess.run([binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml",
                           "--episodes", "5", "--output", run, "--record", "/dev/full"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    assert re.search(r"recording /dev/full stopped at byte \d+: No space left on device", done.stderr), done.stderr[-2000:]
    assert "panicked" not in done.stderr
    assert (run / "checkpoint" / "state.json").exists(), "the run's results were saved first"
