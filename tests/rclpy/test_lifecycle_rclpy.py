"""`drive -p managed:=true` as nav2_lifecycle_manager drives its servers: rclpy clients of
the lifecycle_msgs services (from PyPI: not our definitions) walk it through configure,
activate, deactivate, cleanup and shutdown against sim_stub, and it commands the robot
only while active."""

import pytest
from geometry_msgs.msg import Twist
from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState

from conftest import ROOT
from rclpy_peer import RELIABLE, nodes, random_domain, ros  # noqa: F401

POLICY = ROOT / "results/table2/ddqn_per_paper"


class Lifecycle:
    """The rclpy side of nav2_lifecycle_manager: clients of `/learner`'s services."""

    def __init__(self, r):
        self.r = r
        n = r.node
        self.change = n.create_client(ChangeState, "/learner/change_state")
        self.get = n.create_client(GetState, "/learner/get_state")
        self.states = n.create_client(GetAvailableStates, "/learner/get_available_states")
        self.transitions = n.create_client(GetAvailableTransitions, "/learner/get_available_transitions")
        self.graph = n.create_client(GetAvailableTransitions, "/learner/get_transition_graph")
        self.events = r.collect(TransitionEvent, "/learner/transition_event", RELIABLE)

    def set(self, transition_id: int = 0, label: str = "") -> bool:
        request = ChangeState.Request()
        request.transition.id, request.transition.label = transition_id, label
        return self.r.call(self.change, request, timeout=20.0).success

    def state(self) -> str:
        return self.r.call(self.get, GetState.Request()).current_state.label


def test_drive_is_a_lifecycle_node_that_commands_only_while_active(nodes, ros):
    domain = random_domain()
    sim = nodes("sim_stub", "--world", "paper", "--mode", "realtime", domain=domain)
    drive = nodes("learner", "drive", "--checkpoint", POLICY, "--ros-args", "-p", "managed:=true", domain=domain)
    r = ros(domain, name="lifecycle_manager")
    cmds = r.collect(Twist, "/cmd_vel", RELIABLE)
    lc = Lifecycle(r)

    assert lc.state() == "unconfigured", drive.output()[-2000:]
    labels = {s.label for s in r.call(lc.states, GetAvailableStates.Request()).available_states}
    assert {"unconfigured", "inactive", "active", "finalized", "configuring", "activating"} <= labels
    available = r.call(lc.transitions, GetAvailableTransitions.Request()).available_transitions
    assert [t.transition.label for t in available] == ["configure", "shutdown"]
    assert len(r.call(lc.graph, GetAvailableTransitions.Request()).available_transitions) == 7

    # Out of order: refused, the node stays where it was.
    assert not lc.set(Transition.TRANSITION_ACTIVATE)
    assert lc.state() == "unconfigured"

    # Configure loads the checkpoint; inactive, it sends nothing though a goal is waiting.
    assert lc.set(Transition.TRANSITION_CONFIGURE), drive.output()[-2000:]
    assert lc.state() == "inactive"
    assert not lc.set(Transition.TRANSITION_CONFIGURE), "configure twice"
    r.spin_for(1.5)
    assert not cmds, f"an inactive node commanded the robot: {cmds[:3]}"

    # Active: it drives toward sim_stub's goal.
    assert lc.set(label="activate")
    assert lc.state() == "active"
    assert r.spin_until(lambda: any(c.linear.x > 0 for c in cmds), 10.0), drive.output()[-2000:]

    # Deactivate stops the robot at once and sends nothing more.
    assert lc.set(Transition.TRANSITION_DEACTIVATE)
    assert r.spin_until(lambda: cmds and cmds[-1].linear.x == 0.0 and cmds[-1].angular.z == 0.0, 2.0)
    sent = len(cmds)
    r.spin_for(1.0)
    assert len(cmds) == sent, f"commands after deactivate: {cmds[sent:][:3]}"

    assert lc.set(Transition.TRANSITION_CLEANUP)
    assert lc.state() == "unconfigured"
    # Configured again (the checkpoint loaded anew), then shut down from inactive.
    assert lc.set(Transition.TRANSITION_CONFIGURE)
    assert lc.set(label="shutdown")
    assert r.spin_until(lambda: drive.proc.poll() is not None, 10.0), drive.output()[-2000:]
    assert drive.proc.returncode == 0, drive.output()[-2000:]

    # Every transition on ~/transition_event: into the transition state and out of it.
    r.spin_for(0.2)
    walk = [(e.start_state.id, e.goal_state.id) for e in lc.events]
    U, I, A, F = (State.PRIMARY_STATE_UNCONFIGURED, State.PRIMARY_STATE_INACTIVE, State.PRIMARY_STATE_ACTIVE,
                  State.PRIMARY_STATE_FINALIZED)
    CONF, ACT, DEACT, CLEAN, SHUT = (State.TRANSITION_STATE_CONFIGURING, State.TRANSITION_STATE_ACTIVATING,
                                     State.TRANSITION_STATE_DEACTIVATING, State.TRANSITION_STATE_CLEANINGUP,
                                     State.TRANSITION_STATE_SHUTTINGDOWN)
    assert walk == [(U, CONF), (CONF, I), (I, ACT), (ACT, A), (A, DEACT), (DEACT, I), (I, CLEAN), (CLEAN, U),
                    (U, CONF), (CONF, I), (I, SHUT), (SHUT, F)], walk
    assert sim.proc.poll() is None


def test_a_checkpoint_that_cannot_load_fails_configure_and_the_node_keeps_serving(nodes, ros, tmp_path):
    domain = random_domain()
    drive = nodes("learner", "drive", "--checkpoint", tmp_path / "missing", "--ros-args", "-p", "managed:=true",
                  domain=domain)
    r = ros(domain, name="lifecycle_manager")
    lc = Lifecycle(r)
    assert not lc.set(Transition.TRANSITION_CONFIGURE)
    assert lc.state() == "unconfigured"
    assert "configure failed" in drive.output() and "state.json" in drive.output(), drive.output()[-2000:]
    assert drive.proc.poll() is None, "the node keeps running"
    assert lc.set(label="shutdown")
    assert r.spin_until(lambda: drive.proc.poll() is not None, 10.0)


@pytest.mark.parametrize("value", ["yes", "1"])
def test_managed_takes_a_boolean_naming_the_parameter(nodes, value):
    drive = nodes("learner", "drive", "--checkpoint", POLICY, "--ros-args", "-p", f"managed:={value}",
                  domain=random_domain())
    assert drive.proc.wait(timeout=30) != 0
    assert "parameter `managed`" in drive.output(), drive.output()[-2000:]
