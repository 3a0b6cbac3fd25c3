"""The learner killed with SIGKILL: `--resume` loses at most one checkpoint interval and,
with the replay buffer in the checkpoint, continues exactly as the run that was never
killed; a kill at any moment (checkpoints being written every episode) leaves a loadable
checkpoint; a disk that refuses a write is a clear error that keeps what was saved."""

import json
import random
import resource
import signal
import subprocess
import time

from conftest import ROOT, Node, binary

CORRIDOR = ROOT / "params/learner_corridor.yaml"


def train(out, episodes, *extra, resume=False):
    return [binary("learner"), "train", "--params", CORRIDOR, "--episodes", str(episodes), "--seed", "5",
            "--output", out, *(["--resume"] if resume else []),
            "--ros-args", "-p", "envs:=1", "-p", "eval_every:=0", "-p", "checkpoint_replay:=true", *extra]


def rows(path):
    return path.read_text().splitlines() if path.exists() else []


def checkpoint_episode(out):
    return json.loads((out / "checkpoint" / "state.json").read_text())["episode"]


def loadable(checkpoint):
    done = subprocess.run([binary("learner"), "eval", "--checkpoint", checkpoint, "--trials", "1",
                           "--output", checkpoint.parent / "probe.json"], capture_output=True, text=True, timeout=60)
    return done.returncode == 0, done.stderr[-2000:]


def test_sigkill_then_resume_continues_as_the_uninterrupted_run(tmp_path):
    whole = tmp_path / "whole"
    done = subprocess.run(train(whole, 60, "-p", "checkpoint_every:=10"), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]

    killed = tmp_path / "killed"
    node = Node(train(killed, 60, "-p", "checkpoint_every:=10"), 0, tmp_path / "first.log")
    end = time.monotonic() + 120
    while time.monotonic() < end and len(rows(killed / "metrics.csv")) < 36 and node.proc.poll() is None:
        time.sleep(0.01)
    node.stop(signal.SIGKILL)
    at_kill = len(rows(killed / "metrics.csv")) - 1
    assert 35 <= at_kill < 60, "killed mid-training"
    kept = checkpoint_episode(killed)
    assert at_kill - kept <= 10, f"lost {at_kill - kept} episodes (> one checkpoint interval)"

    done = subprocess.run(train(killed, 60, "-p", "checkpoint_every:=10", resume=True), capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert rows(killed / "metrics.csv") == rows(whole / "metrics.csv"), "the continuation differs"


def test_a_kill_at_any_moment_leaves_a_loadable_checkpoint(tmp_path):
    out = tmp_path / "run"
    rng = random.Random(11)
    # A checkpoint (with the replay buffer) every episode: most kills land in or near a write.
    args = ("-p", "checkpoint_every:=1")
    episodes = []
    for k in range(6):
        # Each start after the first resumes from what the previous kill left.
        node = Node(train(out, 400, *args, resume=k > 0), 0, tmp_path / f"run{k}.log")
        # Started: the first run has written a checkpoint, a resumed one has read it (reading
        # a replay buffer can take longer than the kill delay on a busy machine).
        end = time.monotonic() + 60
        while time.monotonic() < end and node.proc.poll() is None and not (
                "resumed" in node.output() if k > 0 else (out / "checkpoint" / "state.json").exists()):
            time.sleep(0.01)
        assert node.proc.poll() is None, node.output()[-2000:]
        assert "resumed" in node.output() or k == 0, node.output()[-2000:]
        time.sleep(rng.uniform(0.3, 1.5))
        node.stop(signal.SIGKILL)
        ok, err = loadable(out / "checkpoint")
        assert ok, f"kill {k}: {err}"
        episodes.append(checkpoint_episode(out))
    assert episodes == sorted(episodes) and episodes[-1] > episodes[0], episodes


def test_a_refused_write_is_a_clear_error_and_keeps_the_saved_checkpoint(tmp_path):
    out = tmp_path / "run"
    node = Node(train(out, 200, "-p", "checkpoint_every:=5"), 0, tmp_path / "first.log")
    end = time.monotonic() + 60
    while time.monotonic() < end and not (out / "checkpoint" / "state.json").exists():
        time.sleep(0.01)
    node.stop(signal.SIGKILL)
    before = (out / "checkpoint" / "state.json").read_text()

    def small_disk():
        # Writes past 64 KiB fail with EFBIG (SIGXFSZ ignored), as a full disk fails them.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, 64 * 1024))

    done = subprocess.run(train(out, 200, "-p", "checkpoint_every:=5", resume=True), capture_output=True, text=True,
                          timeout=300, preexec_fn=small_disk)
    assert done.returncode != 0
    assert "checkpoint" in done.stderr and "panicked" not in done.stderr, done.stderr[-2000:]
    assert (out / "checkpoint" / "state.json").read_text() == before, "the saved checkpoint is untouched"
    ok, err = loadable(out / "checkpoint")
    assert ok, err

    # An output path that cannot be a directory: named in the error, nothing written.
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    done = subprocess.run(train(blocker / "run", 5), capture_output=True, text=True, timeout=60)
    assert done.returncode != 0 and str(blocker) in done.stderr and "panicked" not in done.stderr, done.stderr[-2000:]
