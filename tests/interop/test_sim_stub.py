"""sim_stub against an independent peer (PyPI cyclonedds), on a random ROS_DOMAIN_ID."""

import math
import shutil
import signal
import subprocess
import time

import pytest
import yaml

from conftest import ROOT, binary
from peer import BEST_EFFORT, LATCHED, Node, Peer, ServiceClient, random_domain, stamp, wait_for, wait_for_match, yaw
from ros_types import Clock, EmptyRequest, EmptyResponse, LaserScan, Odometry, PoseStamped, ResetEpisodeRequest, \
    ResetEpisodeResponse, Twist, Vector3, Pose, Point, Quaternion, OccupancyGrid, TFMessage, MarkerArray


@pytest.fixture
def sim(tmp_path):
    """Starts sim_stub with extra args on a fresh domain; yields (domain, peer, node)."""
    started = []

    def start(*args, world="paper"):
        domain = random_domain()
        node = Node([binary("sim_stub"), "--world", world, "--domain-id", domain, *args], domain,
                    tmp_path / f"sim_stub_{len(started)}.log")
        started.append(node)
        return domain, Peer(domain), node

    yield start
    for node in started:
        node.stop()


def test_scan_odom_and_clock_follow_the_contract(sim):
    _, peer, node = sim("--mode", "realtime")
    scans = peer.reader("rt/scan", LaserScan, BEST_EFFORT)  # a SensorDataQoS subscriber
    odoms = peer.reader("rt/odom", Odometry)
    clocks = peer.reader("rt/clock", Clock, BEST_EFFORT)
    got_scans, got_odoms, latest_clock = [], [], -1.0
    end = time.monotonic() + 20
    while time.monotonic() < end and (len(got_scans) < 8 or len(got_odoms) < 8):
        for c in clocks.take(N=100):
            latest_clock = max(latest_clock, stamp(c.clock))
        for s in scans.take(N=10):
            got_scans.append(s)
            # A scan is never stamped ahead of the clock it was published with. Until the
            # first clock sample is in there is nothing to compare with: the clock's writer
            # can match after the scan's, and the start state's clock is then not heard.
            if latest_clock >= 0.0:
                assert stamp(s.header.stamp) <= latest_clock + 0.05
        got_odoms += odoms.take(N=10)
        time.sleep(0.01)
    assert len(got_scans) >= 8 and len(got_odoms) >= 8, node.output()
    s = got_scans[-1]
    assert len(s.ranges) == 360
    assert abs(s.angle_increment * len(s.ranges) - 2 * math.pi) < 1e-4
    assert abs(s.angle_max - (s.angle_min + s.angle_increment * 359)) < 1e-4
    assert s.header.frame_id == "base_scan"
    assert (s.range_min, round(s.range_max, 3)) == (pytest.approx(0.12), 3.5)
    assert all(math.isinf(r) or s.range_min <= r <= s.range_max for r in s.ranges)
    assert any(not math.isinf(r) for r in s.ranges)
    o = got_odoms[-1]
    assert (o.header.frame_id, o.child_frame_id) == ("odom", "base_footprint")
    assert len(o.pose.covariance) == 36
    # Sim-time stamps: increasing, scans 0.1 s of sim time apart (10 Hz).
    stamps = [stamp(x.header.stamp) for x in got_scans]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert min(gaps) >= 0.099 and sorted(gaps)[len(gaps) // 2] == pytest.approx(0.1, abs=0.021)


def step(cmd_writer, odoms, last_stamp, v, w):
    """Lockstep: one command, then the odometry stamped after `last_stamp`, the sim time of
    the state the command was sent in (0.0 for a fresh simulator). Never "the next
    odometry": sim_stub publishes its start state once when it comes up, and a reader that
    matched before that publication receives it (about half the time, depending on how
    discovery races the node's start), so it is no answer to any command."""
    cmd_writer.write(Twist(linear=Vector3(x=v), angular=Vector3(z=w)))
    o = wait_for(odoms, 5.0, lambda m: stamp(m.header.stamp) > last_stamp + 1e-6)
    assert o is not None, "no odometry after a command in lockstep mode"
    return o


def test_cmd_vel_moves_odometry_as_the_kinematics_predict(sim):
    _, peer, node = sim("--mode", "lockstep", world="empty")
    odoms = peer.reader("rt/odom", Odometry)
    cmd = peer.writer("rt/cmd_vel", Twist)
    assert wait_for_match(cmd), node.output()
    # Lockstep publishes only after a command or a reset: a zero command gives the start state.
    first = step(cmd, odoms, 0.0, 0.0, 0.0)
    # Spin up (acceleration limits), then 20 steps of 0.1 s at constant (v, w).
    v, w = 0.15, 0.4
    o = first
    for _ in range(5):
        o = step(cmd, odoms, stamp(o.header.stamp), v, w)
    t0, x0, y0, th0 = stamp(o.header.stamp), o.pose.pose.position.x, o.pose.pose.position.y, yaw(o.pose.pose.orientation)
    for _ in range(20):
        o = step(cmd, odoms, stamp(o.header.stamp), v, w)
    dt = stamp(o.header.stamp) - t0
    assert dt == pytest.approx(2.0, abs=1e-6)
    r = v / w
    # Closed-form unicycle arc.
    x = x0 + r * (math.sin(th0 + w * dt) - math.sin(th0))
    y = y0 - r * (math.cos(th0 + w * dt) - math.cos(th0))
    assert o.pose.pose.position.x == pytest.approx(x, abs=1e-6)
    assert o.pose.pose.position.y == pytest.approx(y, abs=1e-6)
    assert math.remainder(yaw(o.pose.pose.orientation) - (th0 + w * dt), 2 * math.pi) == pytest.approx(0, abs=1e-6)
    assert (o.twist.twist.linear.x, o.twist.twist.angular.z) == (pytest.approx(v), pytest.approx(w))


def test_reset_services_in_cyclone_mapping(sim):
    _, peer, node = sim("--mode", "lockstep", "--ros-args", "-p", "service_mapping:=cyclone")
    odoms = peer.reader("rt/odom", Odometry)
    goals = peer.reader("rt/goal_pose", PoseStamped, LATCHED)
    cmd = peer.writer("rt/cmd_vel", Twist)
    reset_world = ServiceClient(peer, "reset_world", EmptyRequest, EmptyResponse)
    reset_episode = ServiceClient(peer, "sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
    assert wait_for_match(cmd) and reset_world.ready() and reset_episode.ready(), node.output()
    start = step(cmd, odoms, 0.0, 0.0, 0.0)
    first_goal = wait_for(goals, 10.0)
    assert first_goal is not None, "goal_pose is transient local: a late reader gets it"
    o = start
    for _ in range(10):
        o = step(cmd, odoms, stamp(o.header.stamp), 0.2, 0.3)
    moved = math.hypot(o.pose.pose.position.x - start.pose.pose.position.x, o.pose.pose.position.y - start.pose.pose.position.y)
    assert moved > 0.1

    assert reset_world.call() is not None, node.output()
    back = wait_for(odoms, 5.0)
    assert back is not None
    assert back.pose.pose.position.x == pytest.approx(start.pose.pose.position.x, abs=1e-9)
    assert back.pose.pose.position.y == pytest.approx(start.pose.pose.position.y, abs=1e-9)
    assert yaw(back.pose.pose.orientation) == pytest.approx(yaw(start.pose.pose.orientation), abs=1e-9)
    assert back.twist.twist.linear.x == 0.0

    # A seeded random episode: success, a new goal on /goal_pose, the same episode for the same seed.
    r1 = reset_episode.call(random=True, use_seed=True, seed=42)
    assert r1 is not None and r1.success, r1
    g = wait_for(goals, 5.0)
    assert g is not None and (g.pose.position.x, g.pose.position.y) == (pytest.approx(r1.goal.x), pytest.approx(r1.goal.y))
    r2 = reset_episode.call(random=True, use_seed=True, seed=42)
    assert r2.success and r2.episode == r1.episode + 1
    assert (r2.start.position.x, r2.goal.y) == (r1.start.position.x, r1.goal.y)
    at = wait_for(odoms, 5.0, lambda m: abs(m.pose.pose.position.x - r2.start.position.x) < 1e-9)
    assert at is not None, "odometry shows the new start"

    # A start inside an obstacle (the circle at (0.6, -0.6)) is refused and changes nothing.
    bad = reset_episode.call(random=False, start=Pose(position=Point(x=0.6, y=-0.6)), goal=Point(x=2.5, y=2.5))
    assert bad is not None and not bad.success and "obstacle" in bad.message, bad
    assert bad.episode == r2.episode
    o = step(cmd, odoms, stamp(at.header.stamp), 0.0, 0.0)
    assert o.pose.pose.position.x == pytest.approx(r2.start.position.x, abs=1e-9)
    # A given, valid episode is taken as is.
    ok = reset_episode.call(random=False, start=Pose(position=Point(x=-2.5, y=2.5), orientation=Quaternion(z=0.0, w=1.0)),
                            goal=Point(x=2.5, y=-2.5))
    assert ok.success and ok.episode == r2.episode + 1 and ok.goal.x == 2.5


def test_a_reset_request_sets_the_lockstep_period_and_a_bad_one_is_refused(sim):
    """The learner sends its control period with each reset: from that episode on one
    command steps that much sim time, and the reply says the period in effect. Zero keeps
    it; a period that is not a number of seconds in [0, 60] is refused, naming the field,
    and changes nothing."""
    # The parameter's default period, 0.1 s.
    _, peer, node = sim("--mode", "lockstep", "--ros-args", "-p", "service_mapping:=cyclone")
    odoms = peer.reader("rt/odom", Odometry)
    scans = peer.reader("rt/scan", LaserScan)
    cmd = peer.writer("rt/cmd_vel", Twist)
    reset_episode = ServiceClient(peer, "sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
    assert wait_for_match(cmd) and reset_episode.ready(), node.output()

    def period_of_a_step():
        o = wait_for(odoms, 5.0)
        assert o is not None, node.output()
        after = step(cmd, odoms, stamp(o.header.stamp), 0.1, 0.0)
        return stamp(after.header.stamp) - stamp(o.header.stamp)

    first = reset_episode.call(random=True, use_seed=True, seed=5)
    assert first.success and first.control_period == pytest.approx(0.1), first
    assert period_of_a_step() == pytest.approx(0.1, abs=1e-9)
    ours = reset_episode.call(random=True, use_seed=True, seed=5, control_period=0.25)
    assert ours.success and ours.control_period == pytest.approx(0.25), ours
    assert period_of_a_step() == pytest.approx(0.25, abs=1e-9)
    scan = wait_for(scans, 5.0, lambda s: s.scan_time > 0.2)
    assert scan is not None, "LaserScan's scan_time is the period"
    kept = reset_episode.call(random=True, use_seed=True, seed=6, control_period=0.0)
    assert kept.success and kept.control_period == pytest.approx(0.25), kept
    for bad in (-0.1, 61.0, float("nan"), float("inf")):
        refused = reset_episode.call(random=True, use_seed=True, seed=7, control_period=bad)
        assert refused is not None and not refused.success and "control_period" in refused.message, refused
        assert refused.episode == kept.episode and refused.control_period == pytest.approx(0.25), refused
    assert period_of_a_step() == pytest.approx(0.25, abs=1e-9)


def test_resets_in_realtime_keep_scans_a_scan_period_apart(sim):
    """A reset publishes everything at once (off the 10 Hz grid, as it must: the world
    changed), and the schedule restarts from it, so the next scan is 0.1 s of sim time
    later, not at the old schedule's next slot (which was one physics tick, 0.02 s, after
    the first publish at start)."""
    _, peer, node = sim("--mode", "realtime", "--ros-args", "-p", "service_mapping:=cyclone")
    scans = peer.reader("rt/scan", LaserScan)
    reset_world = ServiceClient(peer, "reset_world", EmptyRequest, EmptyResponse)
    reset_episode = ServiceClient(peer, "sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
    assert reset_world.ready() and reset_episode.ready(), node.output()
    stamps = []

    def collect(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stamps.extend(stamp(s.header.stamp) for s in scans.take(N=100))
            time.sleep(0.01)

    collect(0.5)
    for i in range(6):
        # Off the scan grid: a reset lands between two scheduled scans.
        time.sleep(0.013 * (i + 1))
        if i % 2:
            assert reset_world.call() is not None, node.output()
        else:
            r = reset_episode.call(random=True, use_seed=True, seed=7 + i)
            assert r is not None and r.success, r
        collect(0.4)
    # Only the gap that ends at a reset's scan may be short (a reset may also restart sim
    # time: no gap there); the one after it is a whole period. With the old schedule a
    # reset's scan was followed by the old slot's, two short gaps in a row.
    gaps = [b - a if b > a else None for a, b in zip(stamps, stamps[1:])]
    short = [i for i, g in enumerate(gaps) if g is not None and g < 0.099]
    shown = " ".join(f"{t:.2f}" for t in stamps)
    assert len([g for g in gaps if g]) >= 15, (shown, node.output())
    assert len(short) <= 6, shown
    assert not any(i + 1 in short for i in short), shown


def test_sigterm_exits_cleanly(sim):
    _, peer, node = sim("--mode", "realtime", world="empty")
    scans = peer.reader("rt/scan", LaserScan, BEST_EFFORT)
    assert wait_for(scans, 10.0) is not None, node.output()
    t = time.monotonic()
    assert node.stop(signal.SIGTERM) == 0, node.output()
    assert time.monotonic() - t < 3.0
    assert "shutting down" in node.output()


@pytest.mark.skipif(not (shutil.which("chrt") and shutil.which("taskset")), reason="needs util-linux's chrt and taskset")
def test_a_starved_node_removes_every_reader_and_writer_as_it_stops(tmp_path):
    """rustdds' removal queues held 4 entries, each drop waiting 20 ms for room: a node whose
    event loop got no CPU as it stopped logged `Cannot remove Writer ... Full` (patches/README.md).
    At SCHED_IDLE on one core beside a busy loop it gets next to none, so each stop did; the
    other core is left to the tests running beside this one."""
    domain = random_domain()
    on_core_0 = ["taskset", "--cpu-list", "0"]
    node = Node([*on_core_0, "chrt", "--idle", "0", binary("sim_stub"), "--world", "empty", "--mode", "realtime",
                 "--domain-id", domain], domain, tmp_path / "sim_stub.log")
    hogs = []
    try:
        scans = Peer(domain).reader("rt/scan", LaserScan, BEST_EFFORT)
        assert wait_for(scans, 10.0) is not None, node.output()
        hogs = [subprocess.Popen([*on_core_0, "yes"], stdout=subprocess.DEVNULL) for _ in range(2)]
        time.sleep(0.3)
        assert node.stop(signal.SIGINT, timeout=20.0) == 0, node.output()
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
        node.stop()
    assert "shutting down" in node.output()
    assert "Cannot remove" not in node.output(), node.output()[-3000:]


@pytest.mark.parametrize("args, needle", [
    (["--ros-args", "-p", "physics_rate:=-5"], "physics_rate"),
    (["--ros-args", "-p", "mode:=turbo"], "mode"),
    (["--ros-args", "-p", "bogus_param:=1"], "bogus_param"),
    (["--ros-args", "-p", "service_mapping:=zenoh"], "service_mapping"),
    (["--world", "/nonexistent/world.yaml"], "world"),
    (["--domain-id", "999"], "domain"),
    (["--robots", "0"], "robots"),
    (["--ros-args", "-p", "robots:=100000"], "robots"),
])
def test_bad_parameters_are_refused_with_the_field_named(args, needle):
    done = subprocess.run([binary("sim_stub"), *map(str, args)], capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert needle in done.stderr, done.stderr
    assert "panicked" not in done.stderr


def test_bad_world_file_is_refused_with_the_field_named(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text((ROOT / "params/worlds/empty.yaml").read_text() + "obstacles:\n  - circle: {center: [0, 0], radius: -1}\n")
    done = subprocess.run([binary("sim_stub"), "--world", world], capture_output=True, text=True, timeout=30)
    assert done.returncode != 0 and "obstacles[0].radius" in done.stderr, done.stderr


def test_shipped_params_file_and_overrides_resolve():
    done = subprocess.run([binary("sim_stub"), "--params", ROOT / "params/sim_stub.yaml", "--print-config", "--mode", "lockstep",
                           "--ros-args", "-p", "seed:=7", "-p", "world:=corridor"], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert "mode: lockstep" in done.stdout and "seed: 7" in done.stdout and "world: corridor" in done.stdout


def test_a_copied_binary_finds_the_shipped_worlds(tmp_path):
    """The worlds are compiled in: a sim_stub copied away from the source tree still loads
    `paper`, and an unknown name lists the shipped ones."""
    copy = tmp_path / "bin" / "sim_stub"
    copy.parent.mkdir()
    shutil.copy2(binary("sim_stub"), copy)
    domain = random_domain()
    node = Node([copy, "--world", "paper", "--mode", "lockstep", "--domain-id", domain], domain, tmp_path / "copy.log")
    try:
        end = time.monotonic() + 10
        while "ready" not in node.output() and node.proc.poll() is None and time.monotonic() < end:
            time.sleep(0.05)
        assert "ready" in node.output() and "world=paper" in node.output(), node.output()
    finally:
        assert node.stop() == 0
    done = subprocess.run([copy, "--world", "atlantis"], capture_output=True, text=True, timeout=30, cwd=tmp_path)
    assert done.returncode != 0 and "atlantis" in done.stderr and "paper" in done.stderr, done.stderr


def test_many_robots_each_under_its_own_prefix_step_on_their_own_commands(sim):
    _, peer, node = sim("--mode", "lockstep", "--robots", "3", "--ros-args", "-p", "service_mapping:=cyclone")
    odoms = [peer.reader(f"rt/robot_{i}/odom", Odometry) for i in range(3)]
    scans = [peer.reader(f"rt/robot_{i}/scan", LaserScan) for i in range(3)]
    cmds = [peer.writer(f"rt/robot_{i}/cmd_vel", Twist) for i in range(3)]
    unprefixed = peer.reader("rt/odom", Odometry)
    resets = [ServiceClient(peer, f"robot_{i}/sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
              for i in range(3)]
    assert all(wait_for_match(c) for c in cmds) and all(r.ready() for r in resets), node.output()
    # Robot 1 steps; robots 0 and 2 hear nothing new (lockstep: only their own commands
    # step them).
    start = [step(c, o, 0.0, 0.0, 0.0) for c, o in zip(cmds, odoms)]
    for s in scans:
        assert wait_for(s, 5.0) is not None
    o = start[1]
    for _ in range(8):
        o = step(cmds[1], odoms[1], stamp(o.header.stamp), 0.2, 0.0)
    assert stamp(o.header.stamp) == pytest.approx(stamp(start[1].header.stamp) + 0.8, abs=1e-6)
    assert math.hypot(o.pose.pose.position.x - start[1].pose.pose.position.x,
                      o.pose.pose.position.y - start[1].pose.pose.position.y) > 0.05
    for i in (0, 2):
        assert not odoms[i].take(N=10), f"robot {i} did not step"
    # Each robot's reset service starts that robot's episode only.
    r = resets[2].call(random=True, use_seed=True, seed=5)
    assert r is not None and r.success, node.output()
    at = wait_for(odoms[2], 5.0, lambda m: abs(m.pose.pose.position.x - r.start.position.x) < 1e-9)
    assert at is not None, "robot 2's odometry shows its new start"
    assert not odoms[0].take(N=10) and not odoms[1].take(N=10)
    # The same seed gives the same episode on another robot: every copy is the same world.
    r0 = resets[0].call(random=True, use_seed=True, seed=5)
    assert (r0.start.position.x, r0.goal.x) == (pytest.approx(r.start.position.x), pytest.approx(r.goal.x))
    # With several robots nothing is published under the unprefixed names.
    assert not unprefixed.take(N=1)


def test_one_robot_keeps_the_unprefixed_names(sim):
    _, peer, node = sim("--mode", "lockstep", "--robots", "1")
    odoms = peer.reader("rt/odom", Odometry)
    cmd = peer.writer("rt/cmd_vel", Twist)
    assert wait_for_match(cmd), node.output()
    assert step(cmd, odoms, 0.0, 0.0, 0.0) is not None


def test_map_and_tf_tree_as_map_server_and_robot_state_publisher_give_them(sim):
    """/map: the world at 0.05 m in frame `map`, transient local (a late reader gets it);
    /tf_static map → odom (identity) and base_footprint → base_scan (the lidar's mount, as
    robot_state_publisher sends a URDF's fixed joints); /tf odom → base_footprint at each
    step, stamped like the odometry."""
    _, peer, node = sim("--mode", "lockstep", world="paper")
    time.sleep(1.0)  # join late: both latched topics must still arrive
    maps = peer.reader("rt/map", OccupancyGrid, LATCHED)
    statics = peer.reader("rt/tf_static", TFMessage, LATCHED)
    tfs = peer.reader("rt/tf", TFMessage)
    odoms = peer.reader("rt/odom", Odometry)
    cmd = peer.writer("rt/cmd_vel", Twist)
    assert wait_for_match(cmd), node.output()
    m = wait_for(maps, 10.0)
    assert m is not None, node.output()
    assert m.header.frame_id == "map"
    assert m.info.resolution == pytest.approx(0.05)
    # paper's bounds: 6 m × 6 m from (-3, -3).
    assert (m.info.width, m.info.height) == (120, 120)
    assert (m.info.origin.position.x, m.info.origin.position.y) == (-3.0, -3.0)
    assert len(m.data) == m.info.width * m.info.height
    assert set(m.data) <= {0, 100}
    # Row-major from the origin: the bottom row is the outer wall, the circle at (0.6, -0.6)
    # of radius 0.3 is occupied at its centre, and the open floor at (-2.5, -1.0) is free.
    cell = lambda x, y: m.data[int((y + 3.0) / 0.05) * m.info.width + int((x + 3.0) / 0.05)]  # noqa: E731
    assert all(v == 100 for v in m.data[:m.info.width])
    assert cell(0.6, -0.6) == 100 and cell(-2.5, -1.0) == 0
    s = wait_for(statics, 10.0)
    assert s is not None
    t, mount = s.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("map", "odom")
    assert (t.transform.translation.x, t.transform.translation.y, t.transform.rotation.w) == (0.0, 0.0, 1.0)
    assert (mount.header.frame_id, mount.child_frame_id) == ("base_footprint", "base_scan")
    assert (mount.transform.translation.x, mount.transform.translation.z) == (0.0, 0.0), "paper's lidar is centred"
    o = step(cmd, odoms, 0.0, 0.2, 0.5)
    o = step(cmd, odoms, stamp(o.header.stamp), 0.2, 0.5)
    tf = wait_for(tfs, 5.0, lambda x: stamp(x.transforms[0].header.stamp) == stamp(o.header.stamp))
    assert tf is not None, "a /tf of the step's stamp"
    (base,) = tf.transforms
    assert (base.header.frame_id, base.child_frame_id) == ("odom", "base_footprint")
    assert base.transform.translation.x == o.pose.pose.position.x
    assert base.transform.translation.y == o.pose.pose.position.y
    assert yaw(base.transform.rotation) == pytest.approx(yaw(o.pose.pose.orientation), abs=1e-12)


@pytest.mark.parametrize("family", ["barn", "rooms", "clutter"])
def test_a_generated_world_dumps_to_a_file_that_loads_as_the_same_world(family, tmp_path):
    name = f"gen:{family}:17"
    dump = subprocess.run([binary("sim_stub"), "--world", name, "--dump-world"], capture_output=True, text=True, timeout=30)
    assert dump.returncode == 0, dump.stderr
    assert f"name: {name}" in dump.stdout and "obstacles:" in dump.stdout
    again = subprocess.run([binary("sim_stub"), "--world", name, "--dump-world"], capture_output=True, text=True, timeout=30)
    assert again.stdout == dump.stdout, "the same seed, the same world"
    other = subprocess.run([binary("sim_stub"), "--world", f"gen:{family}:18", "--dump-world"], capture_output=True,
                           text=True, timeout=30)
    assert other.stdout != dump.stdout
    path = tmp_path / "world.yaml"
    path.write_text(dump.stdout)
    back = subprocess.run([binary("sim_stub"), "--world", path, "--dump-world"], capture_output=True, text=True, timeout=30)
    assert back.returncode == 0 and back.stdout == dump.stdout, back.stderr


@pytest.mark.parametrize("world, needle", [("gen:forest:1", "forest"), ("gen:barn:x", "seed"),
                                           ("gen:barn:-1", "seed"), ("gen:barn:movers=x", "movers=")])
def test_bad_generated_world_names_are_refused(world, needle):
    done = subprocess.run([binary("sim_stub"), "--world", world], capture_output=True, text=True, timeout=30)
    assert done.returncode != 0 and "world" in done.stderr and needle in done.stderr, done.stderr
    assert "panicked" not in done.stderr


def test_a_new_world_each_episode_republishes_the_map(sim):
    _, peer, node = sim("--mode", "lockstep", "--ros-args", "-p", "service_mapping:=cyclone", world="gen:rooms")
    maps = peer.reader("rt/map", OccupancyGrid, LATCHED)
    odoms = peer.reader("rt/odom", Odometry)
    reset = ServiceClient(peer, "sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
    assert reset.ready(), node.output()
    first = wait_for(maps, 10.0)
    assert first is not None, node.output()
    seen = []
    for seed in (4, 5, 4):
        r = reset.call(random=True, use_seed=True, seed=seed)
        assert r is not None and r.success, r
        start = wait_for(odoms, 5.0, lambda m: abs(m.pose.pose.position.x - r.start.position.x) < 1e-9)
        m = wait_for(maps, 5.0)
        assert m is not None, "a new map for the new world"
        assert stamp(m.header.stamp) == stamp(start.header.stamp), "stamped with the episode's start"
        seen.append(list(m.data))
    assert seen[0] != seen[1] and seen[0] == seen[2], "the world follows the seed"


MOVERS_WORLD = """
name: crossing
bounds: {min: [0, 0], max: [4, 3]}
walls:
  - polyline: [[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]
start_region: {min: [0.5, 1.4], max: [0.6, 1.6]}
goal_region: {min: [3.4, 1.4], max: [3.6, 1.6]}
episode: {min_separation: 1.0, clearance: 0.1, start_yaw: [0, 0]}
movers:
  - {circle: {radius: 0.15}, path: [[2, 0.5], [2, 2.5]], speed: 0.3}
  - {box: {size: [0.3, 0.2]}, path: [[3, 0.4], [3.5, 0.4]], speed: 0.0}
"""


def test_movers_are_published_as_markers_seen_by_the_lidar_and_absent_from_the_map(sim, tmp_path):
    """/movers (visualization_msgs/MarkerArray, frame `map`): a DELETEALL, then a cylinder and
    a box where the simulator has them; the scan meets the pacing disc where its marker is;
    /map has the walls only."""
    world = tmp_path / "crossing.yaml"
    world.write_text(MOVERS_WORLD)
    _, peer, node = sim("--mode", "lockstep", world=str(world))
    movers = peer.reader("rt/movers", MarkerArray)
    maps = peer.reader("rt/map", OccupancyGrid, LATCHED)
    odoms = peer.reader("rt/odom", Odometry)
    scans = peer.reader("rt/scan", LaserScan)
    cmd = peer.writer("rt/cmd_vel", Twist)
    assert wait_for_match(cmd), node.output()
    m = wait_for(maps, 10.0)
    assert m is not None, node.output()
    cell = lambda x, y: m.data[int(y / 0.05) * m.info.width + int(x / 0.05)]  # noqa: E731
    assert cell(2.0, 1.5) == 0 and cell(3.25, 0.4) == 0, "movers are never in the map"
    o, seen = None, []
    for _ in range(12):
        o = step(cmd, odoms, 0.0 if o is None else stamp(o.header.stamp), 0.0, 0.0)
        t = stamp(o.header.stamp)
        a = wait_for(movers, 5.0, lambda x: stamp(x.markers[0].header.stamp) == t)
        s = wait_for(scans, 5.0, lambda x: stamp(x.header.stamp) == t)
        assert a is not None and s is not None, node.output()
        clear, disc, box = a.markers
        assert clear.action == 3 and (disc.action, box.action) == (0, 0)
        assert {mk.header.frame_id for mk in a.markers} == {"map"} and disc.ns == "movers"
        assert (disc.type, disc.scale.x, disc.scale.y) == (3, pytest.approx(0.3), pytest.approx(0.3))
        assert (box.type, box.scale.x, box.scale.y) == (1, pytest.approx(0.3), pytest.approx(0.2))
        assert disc.pose.orientation.w == 1.0
        p = (disc.pose.position.x, disc.pose.position.y)
        assert p[0] == pytest.approx(2.0) and 0.5 - 1e-9 <= p[1] <= 2.5 + 1e-9
        seen.append(p[1])
        # The beam toward the disc's centre stops at its edge (the robot faces +x from 0.55 m).
        rx, ry = o.pose.pose.position.x, o.pose.pose.position.y
        bearing = math.atan2(p[1] - ry, p[0] - rx) - yaw(o.pose.pose.orientation)
        beam = round((bearing % (2 * math.pi)) / s.angle_increment) % len(s.ranges)
        distance = math.hypot(p[0] - rx, p[1] - ry) - 0.15
        assert s.ranges[beam] == pytest.approx(distance, abs=0.02), (beam, s.ranges[beam], distance)
    # 0.3 m/s for 0.1 s a step: it paced, 0.03 m a step (or turned at an end).
    moves = [abs(b - a) for a, b in zip(seen, seen[1:])]
    assert max(moves) == pytest.approx(0.03, abs=1e-6) and sum(moves) > 0.2


def test_a_generated_world_takes_a_mover_count(sim, tmp_path):
    dump = subprocess.run([binary("sim_stub"), "--world", "gen:clutter:5:movers=3", "--dump-world"],
                          capture_output=True, text=True, timeout=30)
    assert dump.returncode == 0, dump.stderr
    world = yaml.safe_load(dump.stdout)
    assert len(world["movers"]) == 3 and world["name"] == "gen:clutter:5:movers=3"
    plain = subprocess.run([binary("sim_stub"), "--world", "gen:clutter:5", "--dump-world"],
                           capture_output=True, text=True, timeout=30)
    assert "movers:" not in plain.stdout
    _, peer, node = sim("--mode", "lockstep", world="gen:barn:movers=4")
    movers = peer.reader("rt/movers", MarkerArray)
    odoms = peer.reader("rt/odom", Odometry)
    cmd = peer.writer("rt/cmd_vel", Twist)
    assert wait_for_match(cmd), node.output()
    step(cmd, odoms, 0.0, 0.0, 0.0)
    a = wait_for(movers, 5.0)
    assert a is not None, node.output()
    assert len(a.markers) == 1 + 4


def test_imperfections_are_node_parameters(sim):
    """-p imperfect.*: dropped beams read NaN at about the rate, and a command latency of two
    control periods holds the robot still for two steps."""
    _, peer, node = sim("--mode", "lockstep", "--ros-args", "-p", "imperfect.lidar_dropout:=0.3",
                        "-p", "imperfect.command_latency:=2", world="empty")
    odoms = peer.reader("rt/odom", Odometry)
    scans = peer.reader("rt/scan", LaserScan)
    cmd = peer.writer("rt/cmd_vel", Twist)
    assert wait_for_match(cmd), node.output()
    o = step(cmd, odoms, 0.0, 0.2, 0.0)
    start = (o.pose.pose.position.x, o.pose.pose.position.y)
    xs = []
    for _ in range(4):
        o = step(cmd, odoms, stamp(o.header.stamp), 0.2, 0.0)
        xs.append(math.hypot(o.pose.pose.position.x - start[0], o.pose.pose.position.y - start[1]))
    # The first command (sent at t = 0) starts the robot two periods later, at t = 0.2 s:
    # still after the second step, then 0.02 m a step (0.2 m/s for 0.1 s).
    assert xs[0] == 0.0, xs
    assert xs[1] > 0.01 and xs[3] > xs[2] > xs[1], xs
    s = wait_for(scans, 5.0, lambda m: stamp(m.header.stamp) == stamp(o.header.stamp))
    assert s is not None
    nan = sum(math.isnan(r) for r in s.ranges)
    assert 60 <= nan <= 160, nan


@pytest.mark.parametrize("param, field", [("imperfect.lidar_dropout:=2.0", "imperfect.lidar_dropout"),
                                          ("imperfect.command_latency:=1000", "imperfect.command_latency"),
                                          ("imperfect.lidar_profile:=lds02", "lidar_profile")])
def test_bad_imperfections_are_named(param, field):
    done = subprocess.run([binary("sim_stub"), "--world", "empty", "--ros-args", "-p", param],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode != 0 and field in done.stderr, done.stderr
    assert "panicked" not in done.stderr
