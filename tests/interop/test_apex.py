"""Ape-X over DDS: `learner actor` processes drive the robots of one `sim_stub --robots N`
and feed one `learner train --transport actors`, on a random ROS_DOMAIN_ID. Actors die,
join late and outlive a learner restart; training goes on."""

import re
import signal
import time

from conftest import ROOT, binary
from peer import Node, random_domain

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def sim(domain, tmp_path, robots=4):
    return Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--robots", robots,
                 "--domain-id", domain, "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log")


def actor(domain, tmp_path, index, first_robot, name=None):
    return Node([binary("learner"), "actor", "--params", CORRIDOR, "--index", index, "--actors", 2, "--robots", 2,
                 "--first-robot", first_robot, "--domain-id", domain],
                domain, tmp_path / f"{name or f'actor{index}'}.log")


def learner(domain, tmp_path, out, *extra, name="learner"):
    return Node([binary("learner"), "train", "--params", CORRIDOR, "--transport", "actors", "--output", out,
                 "--domain-id", domain, *extra], domain, tmp_path / f"{name}.log")


def rows(path):
    return path.read_text().splitlines() if path.exists() else []


def wait_until(predicate, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not predicate():
        time.sleep(0.1)
    return predicate()


def test_actors_feed_a_learner_that_learns_through_a_late_actor_and_a_dead_one(tmp_path):
    domain = random_domain()
    nodes = [sim(domain, tmp_path)]
    out = tmp_path / "run"
    try:
        first = actor(domain, tmp_path, 0, 0)
        nodes.append(first)
        train = learner(domain, tmp_path, out)
        nodes.append(train)
        # Past 100 gradient steps the learner has published a second version of its weights
        # (metrics.csv's 10th column is the updates so far).
        assert wait_until(lambda: len(rows(out / "metrics.csv")) > 1
                          and int(rows(out / "metrics.csv")[-1].split(",")[9]) >= 150, 120), train.output()[-3000:]
        # A late actor gets the current weights at once (transient local), not version 1.
        late = actor(domain, tmp_path, 1, 2)
        nodes.append(late)
        assert late.wait_for_output("first weights from the learner", 20), late.output()[-2000:]
        version = int(re.search(r"first weights from the learner actor=actor_1 version=(\d+)", late.output()).group(1))
        assert version > 1, late.output()[-2000:] + train.output()[-3000:]
        # The first actor dies; the late one carries the run to its end.
        time.sleep(2)
        first.stop(signal.SIGKILL)
        train.proc.wait(timeout=240)
        assert train.proc.returncode == 0, train.output()[-3000:]
    finally:
        for n in reversed(nodes):
            n.stop()
    log = train.output()
    assert "training done" in log, log[-3000:]
    # Transitions from stale weights were used, and their age was logged.
    assert "weights age in versions" in log, log[-3000:]
    steps = int(re.search(r"training done seconds=[\d.]+ env_steps=(\d+)", log).group(1))
    assert steps >= 12000
    # It learnt the corridor from the actors' data alone.
    validation = rows(out / "validation.csv")[1:]
    assert max(int(r.split(",")[2]) for r in validation) >= 80, validation
    late_log = late.output()
    assert "actor_1" in late_log and "weights refused" not in late_log


def test_running_actors_find_a_learner_restarted_with_resume(tmp_path):
    domain = random_domain()
    nodes = [sim(domain, tmp_path)]
    out = tmp_path / "run"
    try:
        nodes += [actor(domain, tmp_path, 0, 0), actor(domain, tmp_path, 1, 2)]
        first = learner(domain, tmp_path, out, "--ros-args", "-p", "checkpoint_every:=50", "-p", "checkpoint_replay:=true")
        nodes.append(first)
        assert wait_until(lambda: (out / "checkpoint" / "state.json").exists() and len(rows(out / "metrics.csv")) > 70,
                          120), first.output()[-3000:]
        first.stop(signal.SIGKILL)
        second = learner(domain, tmp_path, out, "--resume", name="learner2")
        nodes.append(second)
        second.proc.wait(timeout=240)
        assert second.proc.returncode == 0, second.output()[-3000:]
    finally:
        for n in reversed(nodes):
            n.stop()
    log = second.output()
    assert "resumed" in log and "training done" in log, log[-3000:]
    # The running actors fed the new learner: from where it resumed to its budget.
    resumed_at = int(re.search(r"resumed episode=\d+ env_steps=(\d+)", log).group(1))
    steps = int(re.search(r"training done seconds=[\d.]+ env_steps=(\d+)", log).group(1))
    assert resumed_at < 12000 <= steps, log[-3000:]
    # Both actors switched to the new learner's weights.
    for a in nodes[1:3]:
        assert "weights from another learner" in a.output(), a.output()[-2000:]


def test_a_learner_without_actors_waits_and_logs_no_error(tmp_path):
    domain = random_domain()
    train = learner(domain, tmp_path, tmp_path / "run")
    try:
        # Its status line comes every 10 s: it waits for actors and says how many it has.
        assert train.wait_for_output("actors=0", 20), train.output()[-2000:]
        assert train.proc.poll() is None, "it waits for actors rather than exiting"
    finally:
        train.stop()
    assert "ERROR" not in train.output(), train.output()[-2000:]


def test_an_actor_whose_simulator_is_gone_stops_on_sigterm(tmp_path):
    """Its lockstep step re-sends until a simulator answers, so it never reaches the stop
    flag; the signal still ends it, after a short grace, with code 0."""
    domain = random_domain()
    actor = Node([binary("learner"), "actor", "--params", CORRIDOR, "--ros-args", "-p", "ros2.wait_warn_every:=1.0"],
                 domain, tmp_path / "actor.log")
    try:
        assert actor.wait_for_output("simulator not answering", 15), actor.output()[-2000:]
        actor.proc.send_signal(signal.SIGTERM)
        assert actor.proc.wait(timeout=10) == 0, actor.output()[-2000:]
        assert "exiting" in actor.output()
    finally:
        actor.stop()
