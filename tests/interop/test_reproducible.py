"""A fixed-seed run gives byte-identical metrics, run after run and build after build.

The golden files under `golden/` were written by the commands below at the commit named in
their README, before the house was rearranged (issue 43: the agent, configuration, trainer
and ROS 2 transport split into modules); the refactor and anything after it must give the
same bytes. A change that means to change training (a new default, another update order)
writes them anew and says so in its commit.

libtorch's BLAS (MKL) picks its kernels by CPU, and two kernels may round differently:
`MKL_CBWR=COMPATIBLE` makes it take the same on every x86 machine, for the golden runs and
the test alike."""

import os
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT, binary

GOLDEN = Path(__file__).parent / "golden"

# Each run: its name (the golden file's stem) and its `learner train` arguments past
# `--output`. Both pin what a profile's default would otherwise decide, so a new default
# changes no golden file; the second steps four environments together with the mirror.
RUNS = {
    "ddqn_per_corridor": ["--params", ROOT / "params/learner_corridor.yaml", "--episodes", "40", "--seed", "7",
                          "--envs", "1", "--ros-args", "-p", "learning_starts:=60", "-p", "eval_every:=10",
                          "-p", "eval_trials:=3", "-p", "agent.hidden:=64", "-p", "agent.depth:=2",
                          "-p", "replay_ratio:=0.5"],
    "dqn_uniform_mirror_envs4": ["--params", ROOT / "params/learner_corridor.yaml", "--episodes", "24", "--seed",
                                 "11", "--envs", "4", "--algorithm", "dqn", "--replay", "uniform", "--ros-args",
                                 "-p", "learning_starts:=60", "-p", "eval_every:=0", "-p", "agent.hidden:=64",
                                 "-p", "agent.depth:=2",
                                 "-p", "agent.mirror:=true", "-p", "agent.mirror_replay:=true"],
}


def train(out, args):
    env = {**os.environ, "MKL_CBWR": "COMPATIBLE", "RUST_LOG": "warn"}
    done = subprocess.run([binary("learner"), "train", "--output", out, *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return out


@pytest.mark.parametrize("name", sorted(RUNS))
def test_a_fixed_seed_run_writes_the_golden_metrics_byte_for_byte(name, tmp_path):
    run = train(tmp_path / "run", RUNS[name])
    golden = (GOLDEN / f"{name}.metrics.csv").read_bytes()
    ours = (run / "metrics.csv").read_bytes()
    assert ours.count(b"\n") == golden.count(b"\n"), "as many episodes"
    assert ours == golden, next(
        f"first difference in row {i}:\n  golden {g!r}\n  ours   {o!r}"
        for i, (g, o) in enumerate(zip(golden.splitlines(), ours.splitlines())) if g != o)
    validation = GOLDEN / f"{name}.validation.csv"
    if validation.exists():
        # wall_time, the last column, is the one that may differ.
        strip = lambda text: [line.rsplit(",", 1)[0] for line in text.splitlines()]  # noqa: E731
        assert strip((run / "validation.csv").read_text()) == strip(validation.read_text())
