"""The learner over real DDS against the sim_stub binary, on a random ROS_DOMAIN_ID."""

import signal
import subprocess
import time

from conftest import ROOT, binary
from peer import Node, random_domain

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def sim_stub(domain, log):
    # The corridor settings use a 0.25 s control period: the simulator must step the same.
    return Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                 "--ros-args", "-p", "control_period:=0.25"], domain, log)


def train_args(out, transport, episodes, *extra):
    return [binary("learner"), "train", "--params", CORRIDOR, "--transport", transport, "--episodes", str(episodes),
            "--seed", "3", "--output", out, "--ros-args", "-p", "learning_starts:=150", *extra]


def rows(path):
    return path.read_text().splitlines()


def without_wall_time(path):
    """validation.csv minus its last column (wall-clock seconds differ between runs)."""
    return [line.rsplit(",", 1)[0] for line in rows(path)]


def test_lockstep_training_over_dds_equals_in_process(tmp_path):
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log")
    try:
        over_dds = subprocess.run(train_args(tmp_path / "ros2", "ros2", 20, "-p", "eval_every:=10"),
                                  env={"ROS_DOMAIN_ID": str(domain)}, capture_output=True, text=True, timeout=300)
        assert over_dds.returncode == 0, over_dds.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()
    inproc = subprocess.run(train_args(tmp_path / "inproc", "inproc", 20, "-p", "eval_every:=10"),
                            capture_output=True, text=True, timeout=300)
    assert inproc.returncode == 0, inproc.stderr[-3000:]
    a, b = rows(tmp_path / "ros2" / "metrics.csv"), rows(tmp_path / "inproc" / "metrics.csv")
    assert len(a) == 21
    assert int(a[-1].split(",")[9]) > 0, "gradient steps were taken"
    # Same seed: the same episodes, actions, rewards and learning curve, to the last digit.
    assert a == b
    assert without_wall_time(tmp_path / "ros2" / "validation.csv") == \
        without_wall_time(tmp_path / "inproc" / "validation.csv")


def test_learner_survives_a_killed_and_restarted_simulator(tmp_path):
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim1.log")
    out = tmp_path / "run"
    learner = Node(train_args(out, "ros2", 30, "-p", "eval_every:=0", "-p", "ros2.step_timeout:=0.5"), domain,
                   tmp_path / "learner.log")
    second = None
    try:
        metrics = out / "metrics.csv"
        end = time.monotonic() + 120
        while time.monotonic() < end and not (metrics.exists() and len(rows(metrics)) > 4):
            time.sleep(0.1)
        assert metrics.exists() and len(rows(metrics)) > 4, learner.output()[-3000:]
        sim.stop(signal.SIGKILL)
        time.sleep(1.5)
        assert learner.proc.poll() is None, "the learner must wait for the simulator, not exit"
        second = sim_stub(domain, tmp_path / "sim2.log")
        learner.proc.wait(timeout=240)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        assert len(rows(metrics)) == 31
        log = learner.output()
        assert "re-sending" in log or "restarted" in log or "not answering" in log, log[-3000:]
    finally:
        learner.stop()
        if second:
            second.stop()


def test_learner_follows_an_episode_another_node_starts(tmp_path):
    """A cyclonedds peer, as an rclpy script would, calls reset_episode (cyclone mapping)
    while the learner trains; the learner drops its episode and follows the new one."""
    from peer import Peer, ServiceClient
    from ros_types import Point, Pose, ResetEpisodeRequest, ResetEpisodeResponse

    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25", "-p", "service_mapping:=cyclone"], domain, tmp_path / "sim.log")
    out = tmp_path / "run"
    learner = Node(train_args(out, "ros2", 25, "-p", "eval_every:=0", "-p", "ros2.service_mapping:=cyclone"), domain,
                   tmp_path / "learner.log")
    try:
        client = ServiceClient(Peer(domain), "sim_stub/reset_episode", ResetEpisodeRequest, ResetEpisodeResponse)
        assert client.ready(), sim.output()
        metrics = out / "metrics.csv"
        end = time.monotonic() + 120
        while time.monotonic() < end and not (metrics.exists() and len(rows(metrics)) > 3):
            time.sleep(0.05)
        reply = client.call(random=False, start=Pose(position=Point(x=0.4, y=0.5)), goal=Point(x=2.6, y=0.45))
        assert reply is not None and reply.success, reply
        learner.proc.wait(timeout=240)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        log = learner.output()
        assert "following it" in log and "goal_x=2.6" in log, log[-3000:]
        assert len(rows(metrics)) == 26
    finally:
        learner.stop()
        sim.stop()
