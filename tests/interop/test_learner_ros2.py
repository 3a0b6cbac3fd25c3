"""The learner over real DDS against the sim_stub binary, on a random ROS_DOMAIN_ID."""

import signal
import subprocess
import time

from conftest import ROOT, SAYS_RESETS, binary
from peer import Node, random_domain

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def sim_stub(domain, log):
    # The corridor settings use a 0.25 s control period: the simulator must step the same.
    return Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                 "--ros-args", "-p", "control_period:=0.25"], domain, log)


def train_args(out, transport, episodes, *extra):
    return [binary("learner"), "train", "--params", CORRIDOR, "--transport", transport, "--episodes", str(episodes),
            "--seed", "3", "--output", out, "--ros-args", "-p", "learning_starts:=150", "-p", "envs:=1", *extra]


def rows(path):
    return path.read_text().splitlines()


def without_wall_time(path):
    """validation.csv minus its last column (wall-clock seconds differ between runs)."""
    return [line.rsplit(",", 1)[0] for line in rows(path)]


def train_both(tmp_path, sim, domain, episodes, dds_args, inproc_args=None):
    """Trains over DDS against the running `sim` (stopped after, cleanly), then in-process
    with the same seed and `inproc_args` (default: the same as over DDS). Both must finish,
    and give the same metrics rows and validation curve to the last digit; returns the DDS
    run and its rows."""
    try:
        over_dds = subprocess.run(train_args(tmp_path / "ros2", "ros2", episodes, *dds_args),
                                  env={"ROS_DOMAIN_ID": str(domain)}, capture_output=True, text=True, timeout=300)
        assert over_dds.returncode == 0, over_dds.stderr[-3000:]
    finally:
        assert sim.stop() == 0, sim.output()
    inproc = subprocess.run(train_args(tmp_path / "inproc", "inproc", episodes,
                                       *(dds_args if inproc_args is None else inproc_args)),
                            capture_output=True, text=True, timeout=300)
    assert inproc.returncode == 0, inproc.stderr[-3000:]
    a, b = rows(tmp_path / "ros2" / "metrics.csv"), rows(tmp_path / "inproc" / "metrics.csv")
    assert a == b
    assert without_wall_time(tmp_path / "ros2" / "validation.csv") == \
        without_wall_time(tmp_path / "inproc" / "validation.csv")
    return over_dds, a


def test_lockstep_training_over_dds_equals_in_process(tmp_path):
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log")
    # Same seed: the same episodes, actions, rewards and learning curve, to the last digit.
    _, a = train_both(tmp_path, sim, domain, 20, ("-p", "eval_every:=10"))
    assert len(a) == 21
    assert int(a[-1].split(",")[9]) > 0, "gradient steps were taken"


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
        # A reset that lands while the learner ends an episode and resets it itself is
        # superseded at once by the learner's own (the simulator serves both, the last one
        # wins): there is then no other node's episode to follow, and the call is made again.
        for _ in range(5):
            reply = client.call(random=False, start=Pose(position=Point(x=0.4, y=0.5)), goal=Point(x=2.6, y=0.45))
            assert reply is not None and reply.success, reply
            if learner.wait_for_output("following it", 0.5) or learner.proc.poll() is not None:
                break
        learner.proc.wait(timeout=240)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        log = learner.output()
        assert "following it" in log and "goal_x=2.6" in log, log[-3000:]
        assert len(rows(metrics)) == 26
    finally:
        learner.stop()
        sim.stop()


def metrics(path):
    import csv
    with open(path) as f:
        return list(csv.DictReader(f))


def test_realtime_training_waits_out_stale_sensors(tmp_path):
    """ros2.mode realtime against a free-running sim_stub: a fixed control rate, the newest
    scan and odometry. The simulator killed mid-episode makes the learner stop the robot and
    wait (it never steps on stale data); a new simulator (sim time from 0) restarts the episode.
    (Pauses with SIGSTOP/SIGCONT are test_pauses.py's.)"""
    domain = random_domain()
    realtime = [binary("sim_stub"), "--world", "corridor", "--mode", "realtime", "--domain-id", domain]
    sim = Node(realtime, domain, tmp_path / "sim.log")
    out = tmp_path / "run"
    learner = Node(train_args(out, "ros2", 4, "-p", "eval_every:=0", "-p", "ros2.mode:=realtime",
                              "-p", "reward.max_steps:=16", "-p", "learning_starts:=10", "-p", "ros2.step_timeout:=0.4"),
                   domain, tmp_path / "learner.log")
    second = None
    try:
        path = out / "metrics.csv"
        end = time.monotonic() + 60
        while time.monotonic() < end and not (path.exists() and len(rows(path)) >= 2):
            time.sleep(0.05)
        assert path.exists() and len(rows(path)) >= 2, learner.output()[-3000:]
        time.sleep(0.6)  # into the next episode's steps
        sim.stop(signal.SIGKILL)
        time.sleep(1.5)
        assert learner.proc.poll() is None, "the learner waits for the simulator"
        second = Node(realtime, domain, tmp_path / "sim2.log")
        learner.proc.wait(timeout=120)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        log = learner.output()
        assert "robot stopped, waiting" in log, log[-3000:]
        assert "running the episode again" in log, log[-3000:]
        m = metrics(path)
        assert len(m) == 4
        for row in m:
            steps = int(row["steps"])
            assert 0 < steps <= 16
            # The control rate holds: stamps advance about one 0.25 s period a step (scans come
            # at 10 Hz), neither racing ahead as in lockstep nor stalling.
            assert 0.2 * steps <= float(row["sim_time"]) <= 0.4 * steps + 0.2, row
        assert "command-to-scan latency" in log
    finally:
        learner.stop()
        sim.stop()
        if second:
            second.stop()


def test_std_srvs_resets_take_the_goal_from_goal_pose(tmp_path):
    """Gazebo-style episodes: std_srvs/Empty /reset_world puts the robot back at its start,
    the goal is the one on /goal_pose (transient local, as sim_stub and RViz publish it)."""
    from peer import LATCHED, Peer, wait_for
    from ros_types import PoseStamped

    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log")
    out = tmp_path / "run"
    learner = Node(train_args(out, "ros2", 4, "-p", "eval_every:=0", "-p", "ros2.reset:=std_srvs",
                              "-p", "ros2.reset_service:=/reset_world", "-p", "reward.max_steps:=20"),
                   domain, tmp_path / "learner.log")
    try:
        goal = wait_for(Peer(domain).reader("rt/goal_pose", PoseStamped, LATCHED), 10.0)
        assert goal is not None, sim.output()
        learner.proc.wait(timeout=120)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        m = metrics(out / "metrics.csv")
        assert len(m) == 4
        for row in m:
            assert abs(float(row["goal_x"]) - goal.pose.position.x) < 1e-9
            assert abs(float(row["goal_y"]) - goal.pose.position.y) < 1e-9
            assert int(row["steps"]) > 0
    finally:
        learner.stop()
        sim.stop()


def test_std_srvs_resets_take_goals_from_the_parameter(tmp_path):
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log")
    out = tmp_path / "run"
    learner = Node(train_args(out, "ros2", 3, "-p", "eval_every:=0", "-p", "ros2.reset:=std_srvs",
                              "-p", "ros2.reset_service:=/reset_simulation", "-p", "reward.max_steps:=10",
                              "-p", "ros2.goals:=[[2.5, 0.4], [2.6, 0.6]]"),
                   domain, tmp_path / "learner.log")
    try:
        learner.proc.wait(timeout=120)
        assert learner.proc.returncode == 0, learner.output()[-3000:]
        goals = [(float(r["goal_x"]), float(r["goal_y"])) for r in metrics(out / "metrics.csv")]
        assert goals == [(2.5, 0.4), (2.6, 0.6), (2.5, 0.4)]
    finally:
        learner.stop()
        sim.stop()


def test_n_robots_over_dds_train_exactly_as_n_in_process_environments(tmp_path):
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--robots", "4", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log", env=SAYS_RESETS)
    # Four robots over DDS are four in-process environments: the same episodes on the same
    # slots, the same batched actions, the same learning curve, to the last digit.
    _, a = train_both(tmp_path, sim, domain, 24, ("-p", "eval_every:=12", "-p", "ros2.robots:=4"),
                      ("-p", "eval_every:=12", "-p", "envs:=4"))
    assert len(a) == 25
    # Every robot was driven: each of the four served a reset.
    log = sim.output()
    for i in range(4):
        assert f"robot={i}" in log, log[-3000:]


def test_training_on_the_map_topic_over_dds_equals_in_process_on_the_rasterised_world(tmp_path):
    """route.source: map plans on sim_stub's /map over DDS and on the same rasterised grid
    in-process: the same waypoints and progress, so the same episodes to the last digit."""
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log")
    over_dds, a = train_both(tmp_path, sim, domain, 20, ("-p", "route.source:=map", "-p", "eval_every:=10"))
    assert "new map" in over_dds.stdout + over_dds.stderr, "the route came from /map"
    assert len(a) == 21


def test_without_a_map_the_learner_waits_and_says_so(tmp_path):
    domain = random_domain()
    sim = sim_stub(domain, tmp_path / "sim.log")
    learner = Node(train_args(tmp_path / "out", "ros2", 5, "-p", "route.source:=map", "-p", "route.wait_warn_every:=0.5",
                              "-r", "map:=no_map_here"), domain, tmp_path / "learner.log")
    try:
        assert learner.wait_for_output("waiting for a map to plan the route on", 20.0), learner.output()[-3000:]
        assert learner.proc.poll() is None, "it waits rather than fails"
    finally:
        learner.stop()
        sim.stop()


def test_a_new_world_each_episode_over_dds_equals_in_process(tmp_path):
    """`gen:clutter` without a seed: sim_stub draws each episode's world from the reset's seed
    and republishes /map stamped with the episode's start; the learner plans on that map.
    The same worlds, routes and learning curve as in-process, to the last digit."""
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "gen:clutter", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, tmp_path / "sim.log")
    args = ("-p", "world:=gen:clutter", "-p", "route.source:=map", "-p", "eval_every:=6", "-p", "reward.max_steps:=40")
    over_dds, a = train_both(tmp_path, sim, domain, 12, args)
    assert len(a) == 13
    # A new world each episode: goals spread over distinct worlds, and a map for each.
    assert len({tuple(r.split(",")[-2:]) for r in a[1:]}) == 12
    assert (over_dds.stdout + over_dds.stderr).count("new map") >= 12


def test_a_new_world_each_episode_needs_the_map_route(tmp_path):
    done = subprocess.run(train_args(tmp_path / "x", "inproc", 1, "-p", "world:=gen:barn"), capture_output=True,
                          text=True, timeout=60)
    assert done.returncode != 0 and "route.source" in done.stderr, done.stderr[-2000:]


def test_the_simulator_takes_the_learners_period_from_the_reset(tmp_path):
    """sim_stub left at its own lockstep period (0.1 s) and the corridor settings' 0.25 s:
    the learner sends its period with each reset, sim_stub steps by it, and training over
    DDS equals in-process to the last digit, with no word of a mismatch."""
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain], domain,
               tmp_path / "sim.log")
    over_dds, _ = train_both(tmp_path, sim, domain, 6, ("-p", "eval_every:=3"))
    said = over_dds.stdout + over_dds.stderr
    assert "of sim time" not in said, said[-3000:]
    assert "lockstep period from the reset request" in sim.output() and "control_period=0.25" in sim.output()


def test_movers_imperfections_and_a_recurrent_policy_over_dds_equal_in_process(tmp_path):
    """Issue 21's pieces together: a new generated world with movers each episode, every
    kind of imperfection, a recurrent policy that also stacks two observations, and a shield
    that allows for the late commands (it reads the last command sent per episode). Over
    DDS (sim_stub applies the imperfections) and in-process (the learner's simulator does),
    the same seed gives the same episodes and learning curve, to the last digit."""
    imperfect = ["imperfect.lidar_profile:=lds01", "imperfect.lidar_dropout:=0.05", "imperfect.lidar_bias:=0.01",
                 "imperfect.odom_drift:=0.02",
                 "imperfect.command_latency:=1", "imperfect.actuation_noise:=0.05"]
    domain = random_domain()
    sim = Node([binary("sim_stub"), "--world", "gen:barn:movers=3", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25", *(a for p in imperfect for a in ("-p", p))], domain,
               tmp_path / "sim.log")
    args = ("-p", "world:=gen:barn:movers=3", "-p", "route.source:=map", "-p", "eval_every:=6",
            "-p", "reward.max_steps:=40", "-p", "agent.recurrent:=true", "-p", "agent.recurrent_hidden:=32",
            "-p", "agent.burn_in:=2", "-p", "agent.unroll:=4", "-p", "observation.history:=2",
            "-p", "shield.latency:=1")
    _, a = train_both(tmp_path, sim, domain, 12, args, (*args, *(a for p in imperfect for a in ("-p", p))))
    assert len(a) == 13
    assert int(a[-1].split(",")[9]) > 0, "gradient steps were taken (on sequences)"
