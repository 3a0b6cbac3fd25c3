"""Issue 41 deployed: `learner drive` over DDS among sim_stub's agents (movers that walk to
goals of their own and steer around the robot), tracking them on the live scan and
publishing the tracks on /tracks, where an rclpy node compares them with sim_stub's ground
truth on /movers."""

import math

import pytest
from nav_msgs.msg import Odometry

from conftest import ROOT
from rclpy_peer import DISTRO, RELIABLE, SENSOR, nodes, physics_sim, random_domain, ros, stamp  # noqa: F401

# One distribution is enough: this tests our nodes among movers, not a distribution's wire
# (and only the Jazzy venv has visualization_msgs).
if DISTRO != "jazzy":
    pytest.skip("run on ROS 2 Jazzy only", allow_module_level=True)

from visualization_msgs.msg import MarkerArray  # noqa: E402

# Trained among path movers on generated worlds, the route from /map (results/movers-wheels).
POLICY = ROOT / "results/movers-wheels/ddqn_per_movers_wheels"
WORLD = "paper:agents=6"


def positions(markers: MarkerArray, ns: str):
    return [(m.pose.position.x, m.pose.position.y) for m in markers.markers if m.ns == ns and m.action == 0]


def test_drive_among_agents_tracks_them_from_the_live_scan(nodes, ros):
    domain = random_domain()
    nodes("sim_stub", "--world", WORLD, "--mode", "realtime", domain=domain)
    r = ros(domain, name="viewer")
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    truth = r.collect(MarkerArray, "/movers", SENSOR)
    tracks = r.collect(MarkerArray, "/tracks", SENSOR)
    assert r.spin_until(lambda: odoms and truth, 15.0)
    drive = nodes("learner", "drive", "--checkpoint", POLICY, "--track-movers", "--goal", "1.5,1.5",
                  "--ros-args", "-p", f"world:={WORLD}", domain=domain)
    assert r.spin_until(lambda: len(tracks) >= 60, 60.0), drive.output()[-3000:]
    # Each track against the nearest true agent of the same moment (sim_stub stamps /movers
    # and /scan with its clock; the tracks carry their scan's stamp).
    by_time = {round(stamp(m.markers[0].header.stamp), 3): positions(m, "movers") for m in truth if m.markers}
    errors, seen = [], set()
    for message in tracks:
        if not message.markers:
            continue
        assert message.markers[0].header.frame_id == "odom"
        at = round(stamp(message.markers[0].header.stamp), 3)
        agents = by_time.get(at)
        if agents is None:
            continue
        for m in message.markers:
            if m.ns == "tracks" and m.action == 0:
                seen.add(m.id)
                p = (m.pose.position.x, m.pose.position.y)
                errors.append(min(math.dist(p, a) for a in agents))
    assert len(errors) >= 50, (len(errors), len(tracks), drive.output()[-2000:])
    errors.sort()
    median = errors[len(errors) // 2]
    print(f"median track error {median:.3f} m over {len(errors)} track-scans, {len(seen)} tracks")
    # The tracker's own test measures 3.9 cm against sim_stub's truth in-process.
    assert median < 0.10, f"median track error {median:.3f} m over {len(errors)} tracks"
    # Velocity arrows come with the tracks, one per track.
    last = next(m for m in reversed(tracks) if positions(m, "tracks"))
    assert len(positions(last, "velocities")) == len(positions(last, "tracks"))
    # And the robot drove meanwhile.
    start, now = odoms[0].pose.pose.position, odoms[-1].pose.pose.position
    assert math.hypot(now.x - start.x, now.y - start.y) > 0.2, drive.output()[-2000:]


def test_drive_with_the_movers_shield_tracks_for_itself_and_publishes_no_tracks(nodes, ros):
    """`shield.movers` runs the tracker on the live scan for the shield alone: the robot
    drives among agents, and /tracks (`--track-movers`'s) has no publisher."""
    domain = random_domain()
    nodes("sim_stub", "--world", WORLD, "--mode", "realtime", domain=domain)
    r = ros(domain, name="viewer")
    odoms = r.collect(Odometry, "/odom", RELIABLE)
    assert r.spin_until(lambda: odoms, 15.0)
    drive = nodes("learner", "drive", "--checkpoint", POLICY, "--goal", "1.5,1.5",
                  "--ros-args", "-p", f"world:={WORLD}", "-p", "shield.movers:=true", domain=domain)
    start = odoms[-1].pose.pose.position

    def moved():
        now = odoms[-1].pose.pose.position
        return math.hypot(now.x - start.x, now.y - start.y) > 0.2

    assert r.spin_until(moved, 60.0), drive.output()[-2000:]
    assert drive.proc.poll() is None, drive.output()[-2000:]
    # The graph has the drive node's endpoints (so an absent one is absent, not undiscovered).
    assert r.node.get_publishers_info_by_topic("/cmd_vel") != []
    assert r.node.get_publishers_info_by_topic("/tracks") == []


@pytest.mark.parametrize("option", [["--track-movers"], ["--ros-args", "-p", "shield.movers:=true"]],
                         ids=["track-movers", "shield-movers"])
def test_drive_refuses_to_track_without_a_world_file_naming_the_option(nodes, ros, option):
    domain = random_domain()
    args = ["learner", "drive", "--checkpoint", POLICY, "--goal", "1,1", *option]
    if "--ros-args" not in option:
        args.append("--ros-args")
    drive = nodes(*args, "-p", "world:=no_such_world", domain=domain)
    r = ros(domain, name="viewer")
    assert r.spin_until(lambda: drive.proc.poll() is not None, 20.0)
    assert drive.proc.returncode != 0
    named = "--track-movers" if "--track-movers" in option else "shield.movers"
    assert named in drive.output(), drive.output()[-2000:]


def test_drive_tracks_the_physics_simulators_agents_from_its_noisy_lidar(nodes, ros, tmp_path):
    """The same in the physics simulator (MuJoCo): its agents steer by velocity sampling with
    goals of its own, its LDS-01 is noisy and mounted 3.2 cm behind the centre, and its time
    is its own. The tracks drive publishes are compared with the simulator's truth
    (~/movers, the scan's stamp)."""
    from geometry_msgs.msg import PoseArray

    domain = random_domain()
    sim = physics_sim(domain, tmp_path, "--world", WORLD)
    try:
        r = ros(domain, name="viewer")
        truth = r.collect(PoseArray, "/physics_sim/movers", RELIABLE)
        tracks = r.collect(MarkerArray, "/tracks", SENSOR)
        assert r.spin_until(lambda: truth, 20.0), sim.output()[-2000:]
        drive = nodes("learner", "drive", "--checkpoint", POLICY, "--track-movers", "--goal", "1.5,1.5",
                      "--ros-args", "-p", f"world:={WORLD}", "-p", "scan_filter.median:=5", "-p", "tracker.range_margin:=0.1",
                      domain=domain)
        assert r.spin_until(lambda: len(tracks) >= 40, 60.0), drive.output()[-3000:]
        by_time = {round(stamp(m.header.stamp), 3): [(p.position.x, p.position.y) for p in m.poses] for m in truth}
        errors = []
        for message in tracks:
            if not message.markers:
                continue
            agents = by_time.get(round(stamp(message.markers[0].header.stamp), 3))
            if agents is None:
                continue
            errors += [min(math.dist(p, a) for a in agents) for p in positions(message, "tracks")]
        assert len(errors) >= 30, (len(errors), len(tracks), drive.output()[-2000:])
        errors.sort()
        median = errors[len(errors) // 2]
        print(f"physics: median track error {median:.3f} m over {len(errors)} track-scans")
        # A looser bound than sim_stub's: wheel odometry drifts off the map frame the truth is
        # in (5.2-11.5 cm measured over 26 runs; placing each scan with the odometry of its own
        # stamp instead of the latest changed nothing: 10.4-11.5 cm against 10.2-10.4 cm over
        # 3 runs each). Without `tracker.range_margin` the
        # LDS-01's noise on far walls makes tracks of its own: a median over 1 m.
        assert median < 0.15, f"median track error {median:.3f} m over {len(errors)} track-scans"
    finally:
        assert sim.stop() == 0, sim.output()[-2000:]
