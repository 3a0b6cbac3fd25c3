"""`learner drive` with a policy trained during the test, against a realtime sim_stub."""

import math
import signal
import subprocess
import time

import pytest

from conftest import binary, native_drive
from peer import LATCHED, Node, Peer, drive_to_one_goal, random_domain, wait_for
from ros_types import Header, MapMetaData, OccupancyGrid, Odometry, Path, Point, Pose, PoseStamped, Quaternion, Twist


LATE = ["--ros-args", "-p", "imperfect.command_latency:=1"]


@pytest.mark.parametrize("policy,sim_args,drive_args", [
    ("drive_checkpoint", [], []),
    ("drive_history_checkpoint", [], []),
    ("drive_recurrent_checkpoint", [], []),
    ("drive_trail_checkpoint", [], []),
    ("drive_checkpoint", LATE, ["--ros-args", "-p", "shield.latency:=1"]),
    ("drive_trail_checkpoint", [], ["--ros-args", "-p", "agent.mirror:=true"]),
    ("drive_scan_memory_checkpoint", [], ["--ros-args", "-p", "agent.mirror:=true"]),
], ids=["mlp", "history", "recurrent", "trail", "late_robot_late_shield", "trail_mirror", "scan_memory_mirror"])
def test_drive_brings_the_robot_to_the_goal_and_stops(policy, sim_args, drive_args, request, tmp_path):
    """Also with a policy that stacks observations, a recurrent one and one that sees its
    own trail: drive keeps the stack, the network's state or the trail across ticks (a
    wrong input width fails the Q-network's forward pass); and on a robot whose commands act a
    period late, with the shield that allows for it (it checks arcs from where the last
    command sent leaves the robot); and acting on the mirror, trail sectors and all, and
    with the grid of its lidar's hits (drive keeps one per goal)."""
    sent, _ = drive_to_one_goal(request.getfixturevalue(policy), tmp_path, sim_args, drive_args)
    assert sent and sent[-1].linear.x == 0.0 and sent[-1].angular.z == 0.0, "the last command is a stop"
    assert any(c.linear.x > 0 for c in sent), "it drove"


@pytest.mark.parametrize("policy", ["drive_mapless_checkpoint", "committed_mapless_checkpoint"],
                         ids=["trained_here", "committed"])
def test_a_lidar_only_policy_drives_with_no_map_or_plan(policy, request, tmp_path):
    """The paper's claim at deployment: the route comes from `/plan`, which nobody
    publishes, and a policy without the waypoint feature needs none of it (a waypoint
    policy holds the robot here: test_drive_holds_the_robot_on_bad_plans_and_says_why).
    The committed one too, with each sector's minimum and maximum, over DDS."""
    checkpoint = request.getfixturevalue(policy)
    _, said = drive_to_one_goal(checkpoint, tmp_path, drive_args=["--ros-args", "-p", "route.source:=plan"])
    assert "holding the robot" not in said, said[-3000:]


@pytest.mark.parametrize("policy,drive_args", [
    ("drive_checkpoint", []),
    ("drive_trail_checkpoint", ["--ros-args", "-p", "agent.mirror:=true"]),
    ("committed_mapless_checkpoint", ["--ros-args", "-p", "route.source:=plan"]),
], ids=["mlp", "trail_mirror", "committed_mapless"])
def test_the_binary_without_libtorch_drives_as_learner_drive_does(policy, drive_args, request, tmp_path):
    """`pernav_drive` evaluates the feed-forward network in plain Rust: to the goal and a
    stop, acting on the mirror too, and the committed lidar-only policy with its stack."""
    sent, said = drive_to_one_goal(request.getfixturevalue(policy), tmp_path, drive_args=drive_args,
                                   command=[native_drive()])
    assert sent and sent[-1].linear.x == 0.0 and sent[-1].angular.z == 0.0, "the last command is a stop"
    assert any(c.linear.x > 0 for c in sent), "it drove"
    assert "holding the robot" not in said, said[-3000:]


def test_the_binary_without_libtorch_links_no_libtorch_and_refuses_a_recurrent_policy(
        drive_recurrent_checkpoint, tmp_path):
    linked = subprocess.run(["ldd", native_drive()], capture_output=True, text=True, check=True).stdout
    assert "torch" not in linked and "c10" not in linked, linked
    done = subprocess.run([native_drive(), "--checkpoint", drive_recurrent_checkpoint],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode != 0
    assert "config.agent.recurrent" in done.stderr and "learner drive" in done.stderr, done.stderr
    done = subprocess.run([native_drive(), "--checkpoint", tmp_path / "none"], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode != 0 and "state.json" in done.stderr, done.stderr


def test_drive_stops_the_robot_when_the_sensors_go_silent(drive_checkpoint, tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    peer = Peer(domain)
    cmds = peer.reader("rt/cmd_vel", Twist)
    # A goal in the far corner keeps it driving until the simulator dies.
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--goal=-1.8,-1.8"], domain,
                 tmp_path / "drive.log")
    try:
        moving = wait_for(cmds, 20.0, lambda c: c.linear.x > 0)
        assert moving is not None, drive.output()[-3000:]
        sim.stop(signal.SIGKILL)
        # (Not just "a zero Twist arrives": the policy's own action table has (0, 0).)
        assert drive.wait_for_output("silent", 3.0, poll=0.02), "silence noticed within 0.5 s (plus a tick)"
        time.sleep(0.3)
        sent = cmds.take(N=10000)
        assert sent and (sent[-1].linear.x, sent[-1].angular.z) == (0.0, 0.0), "the last command is a stop"
        assert drive.stop(signal.SIGTERM) == 0
    finally:
        drive.stop()
        sim.stop()


def _grid(**changes):
    """A valid 4 m × 4 m free map of `empty` in frame `map`, with fields replaced."""
    info = MapMetaData(resolution=0.05, width=80, height=80,
                       origin=Pose(position=Point(x=-2.0, y=-2.0), orientation=Quaternion(w=1.0)))
    grid = OccupancyGrid(header=Header(frame_id="map"), info=info, data=[0] * 6400)
    for k, v in changes.items():
        target, name = (grid.info, k[5:]) if k.startswith("info_") else (grid, k)
        setattr(target, name, v)
    return grid


def _pose(x, y):
    return PoseStamped(header=Header(frame_id="map"), pose=Pose(position=Point(x=x, y=y), orientation=Quaternion(w=1.0)))


def _held_saying(drive, cmds, needle, timeout=10.0):
    """drive says `needle` while holding the robot (zero Twist), and is still running."""
    assert drive.wait_for_output(needle, timeout), (needle, drive.output()[-3000:])
    time.sleep(0.5)
    sent = cmds.take(N=10000)
    assert all((c.linear.x, c.angular.z) == (0.0, 0.0) for c in sent), "held still"
    assert drive.proc.poll() is None, drive.output()[-3000:]


def test_drive_holds_the_robot_on_bad_maps_and_says_why(drive_checkpoint, tmp_path):
    """Every bad /map is refused naming its field and the robot stays put; a start in an
    occupied or unknown cell, or a map in a frame TF does not reach, the same; none of it
    stops drive, and a good map lets it go."""
    domain = random_domain()
    # sim_stub's own map goes elsewhere: the peer is /map's only publisher.
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain,
                "--ros-args", "-r", "map:=/sim_map"], domain, tmp_path / "sim.log")
    peer = Peer(domain)
    cmds = peer.reader("rt/cmd_vel", Twist)
    maps = peer.writer("rt/map", OccupancyGrid, LATCHED)
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--goal", "1.0,1.0",
                  "--ros-args", "-p", "route.source:=map"], domain, tmp_path / "drive.log")
    try:
        _held_saying(drive, cmds, "no map on /map yet", 20.0)
        for grid, field in [
            (_grid(info_resolution=0.0), "info.resolution"),
            (_grid(info_resolution=float("nan")), "NaN m per cell"),
            (_grid(info_width=81), "`data`"),
            (_grid(info_width=0, data=[]), "info.width"),
            (_grid(info_origin=Pose(position=Point(x=float("nan")), orientation=Quaternion(w=1.0))), "info.origin.position"),
            (_grid(info_origin=Pose(orientation=Quaternion(w=0.2))), "info.origin.orientation"),
            (_grid(header=Header(frame_id="")), "header.frame_id"),
            (_grid(data=[100] * 6400), "the start"),
            (_grid(data=[-1] * 6400), "unknown cell"),
            (_grid(header=Header(frame_id="elsewhere")), "no transform from \"elsewhere\""),
        ]:
            maps.write(grid)
            _held_saying(drive, cmds, field)
        maps.write(_grid())
        moving = wait_for(cmds, 20.0, lambda c: c.linear.x > 0)
        assert moving is not None, drive.output()[-3000:]
        assert "panicked" not in drive.output()
    finally:
        drive.stop()
        sim.stop()


def test_drive_holds_the_robot_on_bad_plans_and_says_why(drive_checkpoint, tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "empty", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    peer = Peer(domain)
    cmds = peer.reader("rt/cmd_vel", Twist)
    plans = peer.writer("rt/plan", Path)
    drive = Node([binary("learner"), "drive", "--checkpoint", drive_checkpoint, "--goal", "1.0,1.0",
                  "--ros-args", "-p", "route.source:=plan"], domain, tmp_path / "drive.log")
    try:
        _held_saying(drive, cmds, "no plan on /plan yet", 20.0)
        for plan, field in [
            (Path(header=Header(frame_id="map")), "`poses`: empty"),
            (Path(header=Header(frame_id="map"), poses=[_pose(0.0, 0.0), _pose(float("nan"), 1.0)]), "poses[1]"),
            (Path(header=Header(frame_id=""), poses=[_pose(1.0, 1.0)]), "header.frame_id"),
            (Path(header=Header(frame_id="elsewhere"), poses=[_pose(1.0, 1.0)]), "no transform from \"elsewhere\""),
            (Path(header=Header(frame_id="map"), poses=[_pose(0.0, 0.0), _pose(-1.0, -1.0)]), "does not end at the goal"),
        ]:
            plans.write(plan)
            _held_saying(drive, cmds, field)
        plans.write(Path(header=Header(frame_id="map"), poses=[_pose(0.0, 0.0), _pose(1.0, 1.0)]))
        moving = wait_for(cmds, 20.0, lambda c: c.linear.x > 0)
        assert moving is not None, drive.output()[-3000:]
        assert "panicked" not in drive.output()
    finally:
        drive.stop()
        sim.stop()
