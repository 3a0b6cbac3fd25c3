"""Issue 40 over DDS against sim_stub: a policy trained on generated worlds meets a map that
is published once; a lidar mounted off the centre is placed by TF, so the learner drives the
same trials over DDS as in-process."""

import json
import subprocess

import pytest

from conftest import ROOT, binary
from peer import Node, random_domain

GENERALIST = ROOT / "results/generalisation-mirror/ddqn_per_gen_mirror"
POLICY = ROOT / "results/table2/ddqn_per_paper"
TURTLEBOT3_MOUNT = "[-0.032, 0.0, 0.172, 0.0]"


def sim_stub(domain, log, world, *params):
    return Node([binary("sim_stub"), "--world", world, "--mode", "lockstep", "--domain-id", domain,
                 "--ros-args", "-p", "control_period:=0.25", *params], domain, log)


def run(args, domain, timeout=180):
    return subprocess.run([binary("learner"), *map(str, args)], env={"ROS_DOMAIN_ID": str(domain)},
                          capture_output=True, text=True, timeout=timeout)


# A world file (its map published once, stamped at load) and a generated family (a new map
# every episode, which the reset's reply announces).
@pytest.mark.parametrize("world", [str(ROOT / "params/worlds/paper.yaml"), "gen:barn"])
def test_a_generalist_evaluates_on_the_map_the_simulator_has_without_waiting(world, tmp_path):
    """It used to wait forever for a map stamped after each reset, because the checkpoint was
    trained on gen:mix, whatever the simulator published."""
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log", world)
    try:
        results = tmp_path / "eval.json"
        done = run(["eval", "--checkpoint", GENERALIST, "--transport", "ros2", "--trials", "3", "--seed", "7",
                    "--output", results], domain, timeout=150)
        assert done.returncode == 0, done.stderr[-3000:]
        assert "waiting for a map" not in done.stderr, done.stderr[-3000:]
        trials = json.loads(results.read_text())["trials"]
        assert len(trials) == 3 and sum(t["outcome"] == "goal" for t in trials) >= 2, trials
    finally:
        assert sim.stop() == 0, sim.output()


def test_training_on_generated_worlds_runs_against_a_world_file(tmp_path):
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log", str(ROOT / "params/worlds/paper.yaml"))
    try:
        done = run(["train", "--world", "gen:mix", "--transport", "ros2", "--episodes", "3", "--seed", "1",
                    "--output", tmp_path / "run", "--ros-args", "-p", "route.source:=map", "-p", "envs:=1",
                    "-p", "eval_every:=0", "-p", "reward.max_steps:=20", "-p", "learning_starts:=10"], domain)
        assert done.returncode == 0, done.stderr[-3000:]
        assert "waiting for a map" not in done.stderr, done.stderr[-3000:]
        assert len((tmp_path / "run/metrics.csv").read_text().splitlines()) == 4
    finally:
        assert sim.stop() == 0, sim.output()


def test_a_lidar_behind_the_centre_drives_the_same_trials_over_dds_as_in_process(tmp_path):
    """sim_stub publishes the mount on /tf_static; the learner places every beam in
    base_footprint from it, as it does in-process from the simulator's own mount."""
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log", "paper", "-p", f"lidar.mount:={TURTLEBOT3_MOUNT}")
    try:
        over_dds = tmp_path / "dds.json"
        done = run(["eval", "--checkpoint", POLICY, "--transport", "ros2", "--trials", "6", "--seed", "40",
                    "--output", over_dds], domain)
        assert done.returncode == 0, done.stderr[-3000:]
        assert "TF places base_scan in base_footprint" in done.stderr, done.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()
    inproc = tmp_path / "inproc.json"
    done = run(["eval", "--checkpoint", POLICY, "--trials", "6", "--seed", "40", "--output", inproc,
                "--ros-args", "-p", f"lidar_mount:={TURTLEBOT3_MOUNT}"], domain)
    assert done.returncode == 0, done.stderr[-3000:]
    a, b = (json.loads(p.read_text())["trials"] for p in (over_dds, inproc))
    assert [t["outcome"] for t in a] == [t["outcome"] for t in b]
    assert [t["steps"] for t in a] == [t["steps"] for t in b], "the same decisions, step for step"
    assert all(t["outcome"] == "goal" for t in a), a
