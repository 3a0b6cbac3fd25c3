"""Across hosts: sim_stub, an Ape-X actor and the learner each in a network namespace of
its own ("hosts" 10.77.x.1-3 on one bridge, set up and torn down here), discovering each
other by multicast, and with multicast off by configured unicast peers (ROS_STATIC_PEERS).
Needs root and iproute2 (as CI has); skipped, saying why, where namespaces cannot be made."""

import random
import re
import subprocess

import pytest

from conftest import ROOT, SAYS_RESETS, binary
from peer import Node, random_domain

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def sh(*args, check=True):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, check=check)


class Hosts:
    """Three namespaces on one bridge (in a fourth), 10.77.<net>.1-3."""

    def __init__(self, multicast: bool):
        self.tag = f"{random.SystemRandom().randrange(16**4):04x}"
        self.net = random.SystemRandom().randint(1, 250)
        self.switch = f"pn{self.tag}s"
        self.names = [f"pn{self.tag}{h}" for h in "abc"]
        self.ips = [f"10.77.{self.net}.{i + 1}" for i in range(3)]
        sh("ip", "netns", "add", self.switch)
        sh("ip", "-n", self.switch, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", self.switch, "link", "set", "br0", "up")
        for i, (ns, ip) in enumerate(zip(self.names, self.ips)):
            host, port = f"pv{self.tag}{i}", f"pb{self.tag}{i}"
            sh("ip", "netns", "add", ns)
            sh("ip", "link", "add", host, "type", "veth", "peer", "name", port)
            sh("ip", "link", "set", host, "netns", ns)
            sh("ip", "link", "set", port, "netns", self.switch)
            sh("ip", "-n", self.switch, "link", "set", port, "master", "br0", "up")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "addr", "add", f"{ip}/24", "dev", host)
            sh("ip", "-n", ns, "link", "set", host, "multicast", "on" if multicast else "off", "up")
            if multicast:
                sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", host)

    def interface(self, i):
        return sh("ip", "-n", self.names[i], "link", "show", f"pv{self.tag}{i}").stdout

    def remove(self):
        for ns in [*self.names, self.switch]:
            sh("ip", "netns", "del", ns, check=False)


@pytest.fixture
def hosts():
    made = []

    def make(multicast):
        try:
            h = Hosts(multicast)
        except (subprocess.CalledProcessError, FileNotFoundError) as e:
            pytest.skip(f"cannot make network namespaces here: {getattr(e, 'stderr', e)}")
        made.append(h)
        return h

    yield make
    for h in made:
        h.remove()


def run_three_hosts(h, tmp_path, peers=None):
    """sim_stub on host a, an actor driving both its robots on b, the learner on c."""
    domain = random_domain()
    extra = {}
    if peers is not None:
        extra = {i: ";".join(ip for j, ip in enumerate(h.ips) if j != i) for i in range(3)}
    started = []

    def start(i, argv, log):
        env_prefix = ["env", f"ROS_STATIC_PEERS={extra[i]}"] if peers is not None else []
        node = Node(["ip", "netns", "exec", h.names[i], *env_prefix, *argv], domain, tmp_path / log, env=SAYS_RESETS)
        started.append(node)
        return node

    try:
        sim = start(0, [binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--robots", 2,
                        "--ros-args", "-p", "control_period:=0.25"], "sim.log")
        actor = start(1, [binary("learner"), "actor", "--params", CORRIDOR, "--robots", 2], "actor.log")
        learner = start(2, [binary("learner"), "train", "--params", CORRIDOR, "--transport", "actors",
                            "--output", tmp_path / "run", "--ros-args", "-p", "steps:=3000", "-p", "eval_every:=0"],
                        "learner.log")
        learner.proc.wait(timeout=180)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
    finally:
        for n in reversed(started):
            n.stop()
    return sim.output(), actor.output(), learner.output()


def check(sim_log, actor_log, learner_log):
    # The actor drove both robots across the network, got the learner's weights from
    # another host, and the learner counted its steps.
    assert "robot=0" in sim_log and "robot=1" in sim_log, sim_log[-2000:]
    assert "first weights from the learner" in actor_log, actor_log[-2000:]
    steps = int(re.search(r"training done seconds=[\d.]+ env_steps=(\d+)", learner_log).group(1))
    assert steps >= 3000


def test_three_hosts_discover_each_other_by_multicast(hosts, tmp_path):
    h = hosts(multicast=True)
    assert "MULTICAST" in h.interface(0)
    check(*run_three_hosts(h, tmp_path))


def test_three_hosts_without_multicast_discover_each_other_through_static_peers(hosts, tmp_path):
    h = hosts(multicast=False)
    assert "MULTICAST" not in h.interface(0), "multicast is off: only the configured peers can work"
    # The control: without peers the actor on b never reaches the simulator on a.
    domain = random_domain()
    sim = Node(["ip", "netns", "exec", h.names[0], binary("sim_stub"), "--world", "corridor", "--mode", "lockstep"],
               domain, tmp_path / "alone_sim.log", env=SAYS_RESETS)
    actor = Node(["ip", "netns", "exec", h.names[1], binary("learner"), "actor", "--params", CORRIDOR,
                  "--ros-args", "-p", "ros2.wait_warn_every:=1.0"], domain, tmp_path / "alone_actor.log")
    try:
        assert actor.wait_for_output("simulator not answering", 15), actor.output()[-2000:]
        assert "new episode" not in sim.output()
    finally:
        actor.stop()
        sim.stop()
    check(*run_three_hosts(h, tmp_path, peers=True))
