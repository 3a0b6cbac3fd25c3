"""Issue 41 deployed: `learner drive` over DDS among sim_stub's agents (movers that walk to
goals of their own and steer around the robot), tracking them on the live scan and
publishing the tracks on /tracks, where an rclpy node compares them with sim_stub's ground
truth on /movers."""

import math

import pytest
from nav_msgs.msg import Odometry

from conftest import ROOT
from rclpy_peer import DISTRO, RELIABLE, SENSOR, nodes, random_domain, ros, stamp  # noqa: F401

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


def test_drive_refuses_to_track_without_a_world_file_naming_the_option(nodes, ros):
    domain = random_domain()
    drive = nodes("learner", "drive", "--checkpoint", POLICY, "--track-movers", "--goal", "1,1",
                  "--ros-args", "-p", "world:=no_such_world", domain=domain)
    r = ros(domain, name="viewer")
    assert r.spin_until(lambda: drive.proc.poll() is not None, 20.0)
    assert drive.proc.returncode != 0
    assert "--track-movers" in drive.output(), drive.output()[-2000:]
