"""The Ape-X messages as a ROS 2 user sees them: rclpy, with pernav_msgs built by colcon,
reads the learner's Weights (transient local) and an actor's TransitionBatch, and the
graph names both topics with their types. Real ROS 2 (rclpy on rmw_fastrtps_cpp)."""

from pernav_msgs.msg import TransitionBatch, Weights

from conftest import ROOT
from rclpy_peer import LATCHED, RELIABLE, nodes, random_domain, ros  # noqa: F401

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def test_rclpy_reads_the_weights_and_the_transitions(nodes, ros, tmp_path):
    domain = random_domain()
    nodes("sim_stub", "--world", "corridor", "--mode", "lockstep", "--robots", "2", "--ros-args", "-p",
          "control_period:=0.25", domain=domain)
    # A budget the test outlives, and the weights at their default rate (every 100 updates,
    # a 1.1 MB sample every 1–2 s): a Fast DDS reader must repair the fragments it lost
    # before KeepLast replaces the version (patches/rustdds answers its NACK_FRAGs whole,
    # packed), or it sees almost none.
    learner = nodes("learner", "train", "--params", CORRIDOR, "--transport", "actors", "--output", tmp_path / "run",
                    "--ros-args", "-p", "steps:=10000000", "-p", "apex.max_backlog:=0", domain=domain)
    actor = nodes("learner", "actor", "--params", CORRIDOR, "--robots", "2", domain=domain)
    r = ros(domain)
    weights = r.collect(Weights, "/pernav/weights", LATCHED)
    batches = r.collect(TransitionBatch, "/pernav/transitions", RELIABLE)
    versions = lambda: len({w.version for w in weights})  # noqa: E731
    assert r.spin_until(lambda: versions() >= 3 and batches, 60.0), \
        f"{versions()} Weights versions, {len(batches)} TransitionBatches\n" + learner.output()[-2000:] + \
        actor.output()[-2000:]
    assert "ERROR" not in learner.output(), learner.output()[-3000:]
    w = weights[-1]
    assert w.version >= 1 and len(w.names) == len(w.ranks) > 0
    assert sum(w.ranks) == len(w.shapes)
    sizes, at = [], 0
    for rank in w.ranks:
        n = 1
        for d in w.shapes[at:at + rank]:
            n *= d
        sizes.append(n)
        at += rank
    assert sum(sizes) == len(w.values), "every parameter's values are there"
    b = batches[-1]
    n = len(b.actions)
    assert n >= 1 and b.actor == "actor_0"
    assert len(b.observations) == len(b.next_observations) == n * b.observation_dim
    assert len(b.rewards) == len(b.priorities) == len(b.terminals) == len(b.steps) == n
    assert all(p >= 0 for p in b.priorities)
    topics = r.topics()
    assert topics.get("/pernav/weights") == ["pernav_msgs/msg/Weights"], topics
    assert topics.get("/pernav/transitions") == ["pernav_msgs/msg/TransitionBatch"], topics
