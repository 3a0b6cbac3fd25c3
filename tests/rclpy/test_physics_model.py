"""The physics simulator's robot as a TurtleBot3 drives (physics_sim/physics_sim.py, MuJoCo,
no ROS traffic): the speed it is commanded on a flat floor, the arc the clipped wheels give,
the motor's lag, its wheels on the floor when it brakes and turns, and movers that yield to
it as sim_stub's do (or push it, when told to), and agents that walk to goals of their own."""

import math
import statistics
import sys

import pytest

from conftest import ROOT, binary
from rclpy_peer import DISTRO

sys.path.insert(0, str(ROOT / "physics_sim"))
import physics_sim as ps  # noqa: E402

pytestmark = pytest.mark.skipif(DISTRO != "jazzy", reason="run on ROS 2 Jazzy only")


@pytest.fixture(scope="module")
def empty():
    return ps.load_world("empty", str(binary("sim_stub")))


def body_twist(sim):
    q, (_, _, yaw) = sim.free_qvel, sim.true_pose()
    v = sim.data.qvel
    return v[q] * math.cos(yaw) + v[q + 1] * math.sin(yaw), v[q + 5]


def contacts(sim):
    m, d = sim.model, sim.data
    return {frozenset((m.geom(c.geom1).name, m.geom(c.geom2).name)) for c in d.contact[:d.ncon]}


def hold(sim, linear, angular, seconds, settle=0.4):
    """Drives one command for `seconds`; the mean body twist after `settle` and the share of
    physics steps with both wheels on the floor."""
    sim.set_command(linear, angular)
    twists, both = [], 0
    steps = int(round(seconds / ps.PHYSICS_DT))
    for i in range(steps):
        sim.step(1)
        if i * ps.PHYSICS_DT >= settle:
            twists.append(body_twist(sim))
            c = contacts(sim)
            both += {frozenset(("floor", "wheel_left")), frozenset(("floor", "wheel_right"))} <= c
    return (statistics.mean(t[0] for t in twists), statistics.mean(t[1] for t in twists), both / len(twists))


def test_it_drives_the_speed_it_is_commanded_with_both_wheels_on_the_floor(empty):
    # With the mass moved behind the axle onto the caster, a caster that dragged (a contact
    # takes the larger condim of its two geoms, so condim="1" alone did not make it
    # frictionless) rocked the robot: 0.206 m/s, both wheels down in 83 % of steps.
    sim = ps.PhysicsSim(empty, noise=False)
    v, w, both = hold(sim, 0.22, 0.0, 2.0)
    assert v == pytest.approx(0.22, rel=0.03) and abs(w) < 0.01
    assert both > 0.99


@pytest.mark.parametrize("command,driven", [((0.22, 1.5), (0.16, 0.75)), ((0.22, -0.75), (0.19, -0.375)),
                                            ((0.0, 1.5), (0.0, 1.5))])
def test_a_turn_drives_the_arc_of_the_clipped_wheels(empty, command, driven):
    sim = ps.PhysicsSim(empty, noise=False)
    v, w, both = hold(sim, *command, 2.0)
    assert v == pytest.approx(driven[0], abs=0.01) and w == pytest.approx(driven[1], rel=0.05)
    assert both > 0.99


def test_the_motor_lags_about_50_ms(empty):
    sim = ps.PhysicsSim(empty, noise=False)
    sim.set_command(0.22, 0.0)
    t = 0.0
    while body_twist(sim)[0] < 0.63 * 0.22:
        sim.step(1)
        t += ps.PHYSICS_DT
        assert t < 0.5
    assert 0.03 <= t <= 0.08


def test_it_stays_on_its_wheels_when_it_brakes_and_turns_hard(empty):
    # With its mass on the axle it tipped forward onto the chassis's rim in such turns.
    sim = ps.PhysicsSim(empty, noise=False)
    for command in [(0.22, 0.0), (0.22, 2.84), (0.22, -2.84), (0.0, 0.0), (-0.22, 0.0), (0.22, 0.0), (0.0, 0.0)]:
        sim.set_command(*command)
        for _ in range(150):
            sim.step(1)
            assert not any("chassis" in pair for pair in contacts(sim)), command


def mover_world(empty):
    world = dict(empty)
    world["movers"] = [{"path": [[-1.0, 0.0], [1.0, 0.0]], "speed": 0.3, "circle": {"radius": 0.1}}]
    return world


@pytest.mark.parametrize("yields", [True, False])
def test_a_mover_yields_to_the_robot_as_sim_stubs_do_or_pushes_it(empty, yields):
    sim = ps.PhysicsSim(mover_world(empty), noise=False, movers_yield=yields)
    sim.place((0.6, 0.0, 0.0), phases=[{"s": 0.0, "direction": 1.0}])
    sim.set_command(0.0, 0.0)
    closest = math.inf
    for _ in range(int(6.0 / ps.PHYSICS_DT)):
        sim.step(1)
        (rx, ry, _), (mx, my) = sim.true_pose(), sim.movers[0].position()
        closest = min(closest, math.hypot(rx - mx, ry - my) - 0.1 - sim.robot_radius)
    moved = math.hypot(sim.true_pose()[0] - 0.6, sim.true_pose()[1])
    if yields:
        assert -1e-3 < closest < 0.01 and moved < 1e-3 and sim.contacts == 0
        assert sim.movers[0].position()[0] < 0.0  # turned back
    else:
        assert sim.contacts > 0 and moved > 0.05


def test_agents_walk_to_goals_of_their_own_and_keep_apart_and_off_the_walls():
    """Six agents in `paper` (sim_stub's trial 5 starts them) walk 20 s around a robot that
    stands still: they stay in free space and apart, draw new goals, and never touch it."""
    sim_stub = str(binary("sim_stub"))
    world = ps.load_world("paper:agents=6", sim_stub)
    trial = ps.Trials("paper:agents=6", sim_stub)(5)
    sim = ps.PhysicsSim(world, seed=3, noise=False)
    agents = [m for m in sim.movers if isinstance(m, ps.Agent)]
    assert len(agents) == 6
    sim.place((0.5, -0.1, 0.0), trial["goal"], trial.get("movers"))
    assert [a.position() for a in agents] == [tuple(m["at"]) for m in trial["movers"]]
    sim.set_command(0.0, 0.0)
    walked, apart, to_robot, goals = [0.0] * 6, math.inf, math.inf, [set() for _ in agents]
    for _ in range(200):  # 20 s
        before = [a.position() for a in agents]
        sim.step(50)
        rx, ry, _ = sim.true_pose()
        for k, a in enumerate(agents):
            walked[k] += math.dist(before[k], a.position())
            goals[k].add(a.goal)
            assert sim.agent_space[a.radius].free(*a.position()), (k, a.position())
            to_robot = min(to_robot, math.hypot(a.x - rx, a.y - ry) - a.radius - sim.robot_radius)
            for b in agents[k + 1:]:
                apart = min(apart, math.dist(a.position(), b.position()) - a.radius - b.radius)
    assert min(walked) > 0.5, walked
    assert sum(len(g) > 1 for g in goals) >= 3, "agents draw new goals on arrival"
    assert apart > 0.0 and to_robot > 0.0 and sim.contacts == 0, (apart, to_robot, sim.contacts)


@pytest.mark.parametrize("sees_robot", [True, False])
def test_an_agent_walks_around_the_robot_in_its_way_unless_it_is_invisible(empty, sees_robot):
    """One agent from (-1, 0) to a goal region just past a robot standing at the origin:
    seeing it, it goes round; blind to it (CrowdNav's invisible robot), it walks into it."""
    world = dict(empty)
    world["movers"] = [{"circle": {"radius": 0.15}, "speed": 0.25, "agent": {
        "start": [-1.0, 0.0], "region": {"min": [0.9, -0.05], "max": [1.1, 0.05]}, "sees_robot": sees_robot}}]
    sim = ps.PhysicsSim(world, noise=False)
    sim.place((0.0, 0.0, 0.0))
    sim.set_command(0.0, 0.0)
    agent, closest = sim.movers[0], math.inf
    for _ in range(80):  # 8 s: far enough to pass
        sim.step(50)
        closest = min(closest, math.hypot(agent.x, agent.y) - agent.radius - sim.robot_radius)
    if sees_robot:
        assert closest > 0.0 and sim.contacts == 0 and agent.x > 0.5, (closest, sim.contacts, agent.position())
    else:
        assert sim.contacts > 0, (closest, agent.position())


def test_a_box_agent_is_refused_naming_the_mover(empty):
    world = dict(empty)
    world["movers"] = [{"box": {"size": [0.2, 0.2]}, "speed": 0.2, "agent": {"start": [0.5, 0.5]}}]
    with pytest.raises(ps.WorldError, match=r"movers\[0\]"):
        ps.PhysicsSim(world)


def test_the_benchmark_pairs_a_policy_with_a_star_and_dwa_on_the_trials_both_reached():
    import numpy as np
    import transfer_bench as tb

    def row(time, goal=True, stub=(10.0, True)):
        return {"physics_time": time, "physics_goal": goal, "stub_time": stub[0], "stub_goal": stub[1]}

    learned = {"checkpoint": "x", "world": "paper", "trials": 3,
               "rows": [row(10.0), row(30.0, False, (11.0, True)), row(9.0, True, (12.0, False))]}
    classical = {"checkpoint": None, "world": "paper", "trials": 3, "rows": [row(10.0), row(20.0), row(10.0)]}
    elsewhere = {"checkpoint": "y", "world": "gen:barn:11", "trials": 3, "rows": [row(1.0)] * 3}
    tb.against_classical([learned, classical, elsewhere], np.random.default_rng(0))
    assert learned["physics_vs_classical"] == pytest.approx(0.95)  # (1.0 + 0.9) / 2, the failed trial left out
    lo, hi = learned["physics_vs_classical_ci"]
    assert 0.9 <= lo <= 0.95 <= hi <= 1.0
    # In sim_stub on the trials both reached there: (1.0 + 1.1) / 2, the third failed in sim_stub.
    assert learned["stub_vs_classical"] == pytest.approx(1.05)
    assert "physics_vs_classical" not in elsewhere and "physics_vs_classical" not in classical
    shown = {"policy": "p", "sim_stub_success": 100.0, "physics_success": 100.0, "success_change": 0.0,
             "success_change_ci": [0.0, 0.0], "sim_stub_time": 1.0, "physics_time": 1.0, "time_ratio": 1.0,
             "time_ratio_ci": [1.0, 1.0], "contacts": 0, "physics_rate": 1.0}
    line = tb.table([{**shown, **learned}, {**shown, **classical}]).splitlines()[2]
    assert "| 1.050 [" in line and "| 0.950 [" in line
