"""Shared fixtures for pernav's cross-process and interop tests.

The binaries come from `cargo build --release` (scripts/test builds them first); set
PERNAV_BIN_DIR to test another build.
"""

import os
import random
import signal
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN_DIR = Path(os.environ.get("PERNAV_BIN_DIR", ROOT / "target" / "release"))


def own_domains() -> list[int]:
    """The domains this test process may use (0 is left to real ROS graphs).

    Under pytest-xdist each worker has its own residue class, so two tests running at once
    never share a domain; PERNAV_DOMAIN_SLOT=i/n does the same for suites run side by side
    (scripts/test runs the rclpy suites of two distributions at once)."""
    slot, slots = 0, 1
    if "/" in os.environ.get("PERNAV_DOMAIN_SLOT", ""):
        slot, slots = (int(x) for x in os.environ["PERNAV_DOMAIN_SLOT"].split("/"))
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    slot, slots = slot * workers + int(worker.removeprefix("gw")), slots * workers
    return [d for d in range(1, highest_domain() + 1) if d % slots == slot]


def highest_domain() -> int:
    """The highest domain whose DDS ports (7400 + 250 d onward, RTPS's mapping) all lie below
    the kernel's ephemeral range, so that no other process's outgoing socket can hold one
    (a Cyclone peer on domain 177 once failed to bind 51650, "address in use"); 100 with
    Linux's default 32768-60999, never above 200 (every port below 65535)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            low = int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        low = 32768
    highest = (low - 7400) // 250 - 1
    return min(highest, 200) if highest >= 20 else 200


def random_domain() -> int:
    """A domain no parallel test uses."""
    return random.SystemRandom().choice(own_domains())


def another_domain(domain: int) -> int:
    """A second domain of this process's own, for a test that needs two."""
    mine = own_domains()
    return mine[(mine.index(domain) + 1) % len(mine)]


# The environment under which sim_stub logs each reset (`new episode robot=i`, at debug).
SAYS_RESETS = {"RUST_LOG": "info,sim_stub=debug,rustdds=warn,ros2_client=warn"}


class Node:
    """A managed child process (sim_stub, learner): stopped on exit, SIGTERM then SIGKILL."""

    def __init__(self, argv, domain: int, log_path, env=None):
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
               "RUST_LOG": os.environ.get("RUST_LOG", "info,rustdds=warn,ros2_client=warn"), **(env or {})}
        self.log_path = log_path
        self.log = open(log_path, "w")
        self.proc = subprocess.Popen([str(a) for a in argv], env=env, stdout=self.log, stderr=subprocess.STDOUT)

    def stop(self, sig=signal.SIGTERM, timeout=5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        return self.proc.returncode

    def output(self) -> str:
        if not self.log.closed:
            self.log.flush()
        return open(self.log_path).read()

    def wait_for_output(self, text: str, timeout: float, poll: float = 0.05) -> bool:
        """Whether `text` appears in the log within `timeout` seconds."""
        end = time.monotonic() + timeout
        while text not in self.output() and time.monotonic() < end:
            time.sleep(poll)
        return text in self.output()


def binary(name: str) -> Path:
    path = BIN_DIR / name
    if not path.exists():
        pytest.fail(f"{path} is missing: run `cargo build --release --workspace` first")
    return path


def native_drive() -> Path:
    """`pernav_drive`, built without libtorch (scripts/test installs it into target/drive)."""
    path = Path(os.environ.get("PERNAV_DRIVE_BIN", ROOT / "target/drive/bin/pernav_drive"))
    if not path.exists():
        pytest.fail(f"{path} is missing: cargo install --locked --path nodes/learner --no-default-features "
                    "--features jazzy --bin pernav_drive --root target/drive --target-dir target")
    return path


@pytest.fixture(scope="module")
def drive_checkpoint(tmp_path_factory):
    """A policy for the `learner drive` tests: the corridor settings trained on the open
    `empty` room (goals in every direction)."""
    out = tmp_path_factory.mktemp("drive") / "run"
    done = subprocess.run([binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--seed", "2",
                           "--world", "empty", "--episodes", "100", "--output", out,
                           "--ros-args", "-p", "reward.max_steps:=200"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return out / "best"


@pytest.fixture(scope="module")
def drive_history_checkpoint(tmp_path_factory):
    """As `drive_checkpoint`, with a policy that stacks its last 3 observations."""
    out = tmp_path_factory.mktemp("drive-history") / "run"
    done = subprocess.run([binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--seed", "2",
                           "--world", "empty", "--episodes", "100", "--output", out,
                           "--ros-args", "-p", "reward.max_steps:=200", "-p", "observation.history:=3"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return out / "best"


def _drive_policy(tmp_path_factory, name, *params):
    out = tmp_path_factory.mktemp(name) / "run"
    extra = [arg for p in params for arg in ("-p", p)]
    done = subprocess.run([binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--seed", "2",
                           "--world", "empty", "--episodes", "100", "--output", out,
                           "--ros-args", "-p", "reward.max_steps:=200", *extra],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return out / "best"


@pytest.fixture(scope="module")
def drive_recurrent_checkpoint(tmp_path_factory):
    """As `drive_checkpoint`, with a recurrent Q-network (GRU, trained on sequences)."""
    return _drive_policy(tmp_path_factory, "drive-recurrent", "agent.recurrent:=true", "agent.recurrent_hidden:=64",
                         "agent.burn_in:=4")


@pytest.fixture(scope="module")
def drive_mapless_checkpoint(tmp_path_factory):
    """As `drive_checkpoint`, lidar only: no route waypoint in the observation."""
    return _drive_policy(tmp_path_factory, "drive-mapless", "observation.waypoint:=false")


@pytest.fixture(scope="module")
def drive_trail_checkpoint(tmp_path_factory):
    """As `drive_mapless_checkpoint`, with its odometry trail in 8 sectors as input."""
    return _drive_policy(tmp_path_factory, "drive-trail", "observation.waypoint:=false", "observation.trail:=8")


@pytest.fixture(scope="module")
def drive_scan_memory_checkpoint(tmp_path_factory):
    """As `drive_trail_checkpoint`, with a 5 × 5 grid of its lidar's hits as input too."""
    return _drive_policy(tmp_path_factory, "drive-scan-memory", "observation.waypoint:=false", "observation.trail:=8",
                         "observation.scan_memory:=5")


@pytest.fixture(scope="session")
def committed_mapless_checkpoint():
    """The committed lidar-only policy (`results/mapless/ddqn_per_mapless`): minmax sectors,
    the trail, a stack of 4, acting on its mirror; trained on generated worlds."""
    return ROOT / "results/mapless/ddqn_per_mapless"


@pytest.fixture(scope="session")
def cdr_tool():
    """Runs `pernav_cdr MODE TYPE` on `text` and returns its stdout."""
    tool = binary("pernav_cdr")

    def run(mode: str, ros_type: str, text: str) -> str:
        done = subprocess.run(
            [tool, mode, ros_type], input=text, capture_output=True, text=True, timeout=60
        )
        assert done.returncode == 0, done.stderr
        return done.stdout

    return run
