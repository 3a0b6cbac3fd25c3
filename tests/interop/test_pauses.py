"""A node paused with SIGSTOP and resumed with SIGCONT (Ctrl-Z then `fg`, a debugger, an
overloaded host) carries on: three pauses of each node in the middle of lockstep and of
realtime training, and training finishes. (rustdds 0.15.1 left its event loops on the EINTR
a resumed epoll_wait returns; patches/rustdds fixes that.)"""

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, Node, binary, random_domain
from peer import BEST_EFFORT, Peer, wait_for
from ros_types import LaserScan

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def rows(path):
    return path.read_text().splitlines() if path.exists() else []


def pause(node, seconds=0.7):
    os.kill(node.proc.pid, signal.SIGSTOP)
    time.sleep(seconds)
    os.kill(node.proc.pid, signal.SIGCONT)


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_training_goes_on_through_pauses_of_either_node(mode, tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", mode, "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log")
    out = tmp_path / "run"
    extra = ["-p", "ros2.mode:=realtime", "-p", "reward.max_steps:=16"] if mode == "realtime" else []
    episodes = 14 if mode == "realtime" else 60
    learner = Node([binary("learner"), "train", "--params", CORRIDOR, "--transport", "ros2", "--episodes", str(episodes),
                    "--seed", "3", "--output", out, "--ros-args", "-p", "learning_starts:=50", "-p", "envs:=1",
                    "-p", "eval_every:=0", "-p", "ros2.step_timeout:=0.5", *extra], domain, tmp_path / "learner.log")
    try:
        metrics = out / "metrics.csv"
        end = time.monotonic() + 60
        while time.monotonic() < end and len(rows(metrics)) < 2:
            time.sleep(0.05)
        assert len(rows(metrics)) >= 2, learner.output()[-3000:]
        for who in [sim, learner] * 3:
            before = len(rows(metrics))
            pause(who)
            # Episodes keep finishing after the pause.
            end = time.monotonic() + 30
            while time.monotonic() < end and len(rows(metrics)) <= before and learner.proc.poll() is None:
                time.sleep(0.05)
            assert len(rows(metrics)) > before or learner.proc.poll() == 0, \
                (who.proc.args[0], learner.output()[-2000:], sim.output()[-2000:])
        learner.proc.wait(timeout=180)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        assert len(rows(metrics)) == episodes + 1
        # The simulator still publishes after its pauses.
        if mode == "realtime":
            assert wait_for(Peer(domain).reader("rt/scan", LaserScan, BEST_EFFORT), 10.0) is not None, sim.output()[-2000:]
        for log in (sim.output(), learner.output()):
            assert "poll failed" not in log and "Failed in waiting of poll" not in log, log[-2000:]
    finally:
        learner.stop()
        sim.stop()


def test_a_stalled_reliable_subscriber_stalls_nobody(tmp_path):
    """A process with reliable readers on /scan and /odom that stops reading (here: stopped
    with SIGSTOP): lockstep training still runs to the end."""
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log")
    stalled = Node([sys.executable, Path(__file__).with_name("subscribers.py"), domain, 1, "--stall"], domain,
                   tmp_path / "stalled.log")
    out = tmp_path / "run"
    learner = None
    try:
        assert stalled.wait_for_output("ready", 30), stalled.output()
        os.kill(stalled.proc.pid, signal.SIGSTOP)
        learner = Node([binary("learner"), "train", "--params", CORRIDOR, "--transport", "ros2", "--episodes", "60",
                        "--seed", "3", "--output", out, "--ros-args", "-p", "learning_starts:=50", "-p", "envs:=1",
                        "-p", "eval_every:=0"], domain, tmp_path / "learner.log")
        learner.proc.wait(timeout=180)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        assert len(rows(out / "metrics.csv")) == 61
    finally:
        os.kill(stalled.proc.pid, signal.SIGCONT)
        stalled.stop(signal.SIGKILL)
        if learner:
            learner.stop()
        sim.stop()


def test_extra_subscribers_never_stall_the_lockstep_loop(tmp_path):
    """Ten more participants reading /scan and /odom: every lockstep step still gets its
    scan at once. (rustdds 0.15.1 let fragments of samples it already had start
    reassemblies that never completed, until the assembler evicted the one it needed: the
    loop stalled until a re-send. patches/rustdds fixes it.)"""
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log")
    readers = Node([sys.executable, Path(__file__).with_name("subscribers.py"), domain, 10], domain,
                   tmp_path / "readers.log")
    out = tmp_path / "run"
    learner = None
    try:
        assert readers.wait_for_output("ready", 30), readers.output()
        # A long step timeout: a lost observation would show as a re-send warning.
        learner = Node([binary("learner"), "train", "--params", CORRIDOR, "--transport", "ros2", "--episodes", "80",
                        "--seed", "3", "--output", out, "--ros-args", "-p", "learning_starts:=50", "-p", "envs:=1",
                        "-p", "eval_every:=0", "-p", "ros2.step_timeout:=3.0"], domain, tmp_path / "learner.log")
        learner.proc.wait(timeout=300)
        log = learner.output()
        assert learner.proc.returncode == 0, log[-3000:]
        assert "re-sending" not in log, [line for line in log.splitlines() if "re-sending" in line][:5]
    finally:
        readers.stop(signal.SIGKILL)
        if learner:
            learner.stop()
        sim.stop()
