"""Hostile topic data and requests, from an independent peer (PyPI cyclonedds), against
both nodes: no panic, nothing non-finite learnt from, drops counted and logged at a bounded
rate (the rules: docs/src/hostile-input.md)."""

import json
import math
import threading
import time

from conftest import ROOT, Node, binary, random_domain
from peer import BEST_EFFORT, Peer, ServiceClient, stamp, wait_for, wait_for_match
from ros_types import (Header, LaserScan, Odometry, Point, Pose, Quaternion, ResetEpisodeRequest, ResetEpisodeResponse,
                       Time, Twist, Vector3)

CORRIDOR = ROOT / "params/learner_corridor.yaml"
NAN, INF = float("nan"), float("inf")


def hostile_scans():
    base = dict(angle_min=0.0, angle_max=6.27, angle_increment=6.2832 / 360, range_min=0.12, range_max=3.5)
    yield LaserScan(ranges=[NAN] * 360, **base)
    yield LaserScan(ranges=[-1.0] * 360, **base)
    yield LaserScan(ranges=[0.0] * 360, **base)
    yield LaserScan(ranges=[], **base)
    yield LaserScan(ranges=[1.0] * 7, **base)  # a beam count that changes, below the sectors
    yield LaserScan(ranges=[1.0] * 360, **{**base, "angle_increment": 0.0})
    yield LaserScan(ranges=[1.0] * 360, **{**base, "range_max": 0.1})
    yield LaserScan(header=Header(stamp=Time(sec=-5, nanosec=2_000_000_000)), ranges=[1.0] * 360, **base)


def hostile_odoms():
    yield Odometry(pose=_pose(Pose(position=Point(x=NAN))))
    yield Odometry(pose=_pose(Pose(orientation=Quaternion(w=2.0))))
    yield Odometry(header=Header(stamp=Time(sec=10_000)), pose=_pose(Pose(orientation=Quaternion(w=NAN))))


def _pose(p):
    from ros_types import PoseWithCovariance
    return PoseWithCovariance(pose=p)


def test_sim_stub_takes_hostile_commands_and_requests(tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "paper", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "service_mapping:=cyclone"], domain, tmp_path / "sim.log")
    try:
        peer = Peer(domain)
        odoms = peer.reader("rt/odom", Odometry)
        cmd = peer.writer("rt/cmd_vel", Twist)
        reset = ServiceClient(peer, "sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
        assert wait_for_match(cmd) and reset.ready(), sim.output()
        # The answer to each command is the odometry stamped after the last one (not the
        # next to arrive: the start state, published once at start-up, may come first).
        now = 0.0
        for v, w in [(NAN, 0.0), (0.1, INF), (-INF, NAN), (1e300, -1e300), (0.2, 0.5)] * 20:
            cmd.write(Twist(linear=Vector3(x=v), angular=Vector3(z=w)))
            o = wait_for(odoms, 5.0, lambda m, after=now: stamp(m.header.stamp) > after + 1e-6)
            assert o is not None, "still stepping after a hostile command"
            now = stamp(o.header.stamp)
            t = o.twist.twist
            assert all(math.isfinite(x) for x in (o.pose.pose.position.x, o.pose.pose.position.y, t.linear.x,
                                                  t.angular.z))
            assert abs(t.linear.x) <= 0.22 + 1e-9 and abs(t.angular.z) <= 2.84 + 1e-9, "clamped to the limits"
            if not (math.isfinite(v) and math.isfinite(w)):
                assert (t.linear.x, t.angular.z) == (0.0, 0.0), "a non-finite command stops the robot"
        for start in [Pose(position=Point(x=NAN, y=0.0)), Pose(position=Point(x=-2.5, y=2.5), orientation=Quaternion(w=NAN)),
                      Pose(position=Point(x=INF, y=-INF))]:
            r = reset.call(random=False, start=start, goal=Point(x=2.5, y=-2.5))
            assert r is not None and not r.success and r.message, r
        r = reset.call(random=False, start=Pose(position=Point(x=-2.5, y=2.5)), goal=Point(x=NAN, y=1.0))
        assert r is not None and not r.success, r
        assert sim.proc.poll() is None
    finally:
        assert sim.stop() == 0
    log = sim.output()
    assert "panicked" not in log
    drops = [line for line in log.splitlines() if "sim_stub input: dropped" in line]
    # 60 non-finite commands, logged at most once per 5 s (plus the line at shutdown).
    assert drops and len(drops) <= 3, drops
    assert "since the start: 60" in drops[-1], drops[-1]


def test_learner_trains_through_hostile_scans_and_odometry(tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "realtime", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    out = tmp_path / "run"
    learner = Node([binary("learner"), "train", "--params", CORRIDOR, "--transport", "ros2", "--episodes", "6",
                    "--seed", "3", "--output", out, "--ros-args", "-p", "envs:=1", "-p", "eval_every:=0",
                    "-p", "ros2.mode:=realtime", "-p", "reward.max_steps:=16", "-p", "learning_starts:=10",
                    "-p", "checkpoint_replay:=true"], domain, tmp_path / "learner.log")
    stop = threading.Event()
    peer = Peer(domain)
    scans = peer.writer("rt/scan", LaserScan, BEST_EFFORT)
    odoms = peer.writer("rt/odom", Odometry)

    def flood():
        bad_scans, bad_odoms = list(hostile_scans()), list(hostile_odoms())
        k = 0
        while not stop.is_set():
            scans.write(bad_scans[k % len(bad_scans)])
            odoms.write(bad_odoms[k % len(bad_odoms)])
            k += 1
            time.sleep(0.01)

    thread = threading.Thread(target=flood, daemon=True)
    thread.start()
    try:
        learner.proc.wait(timeout=180)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
    finally:
        stop.set()
        thread.join()
        learner.stop()
        sim.stop()
    log = learner.output()
    assert "panicked" not in log
    assert "learner input: dropped" in log and "scan: fewer beams than sectors" in log, log[-3000:]
    assert "odom: non-finite" in log and "odom: orientation not a unit quaternion" in log, log[-3000:]
    # The transitions it stored are finite (JSON writes a non-finite float as null).
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    storage = state["replay"]["storage"]
    values = [v for key in ("observations", "next_observations", "rewards") for v in storage[key]]
    assert values and all(v is not None and math.isfinite(v) for v in values)
