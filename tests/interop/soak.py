"""The soak benchmark (issue 13, item 6): lockstep training over DDS for a fixed wall time,
an episode reset every few dozen steps, with the learner's and sim_stub's resident memory
and the training rate sampled all along, and the DDS entities of both nodes counted from
the discovery side by an independent peer (PyPI cyclonedds) after warm-up and at the end.
A benchmark, not a test; it holds both cores:

    .venv/bin/python tests/interop/soak.py [MINUTES] [OUT_DIR]

Writes OUT_DIR/soak.csv (one row per sample), OUT_DIR/soak.json (the summary) and
OUT_DIR/soak.png (memory and steps/s against time).
"""

import json
import re
import sys
import time
from datetime import datetime
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from conftest import ROOT, Node, binary, random_domain  # noqa: E402

SAMPLE_EVERY = 5.0
WARM_UP = 60.0
TRAIN_LINE = re.compile(r"^(\S+Z) .* train episode=(\d+) .* steps=(\d+)")


def rss_mb(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def progress(log: str):
    """(seconds since the first line, episodes, env steps) of the newest train line."""
    last = None
    for line in log.splitlines():
        m = TRAIN_LINE.match(line)
        if m:
            last = m
    if not last:
        return None
    return int(last[2]) + 1, int(last[3])


class Census:
    """DDS entities of every other participant, read from the builtin discovery topics as
    any DDS tool sees them (alive instances only)."""

    def __init__(self, domain: int):
        from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsParticipant, BuiltinTopicDcpsPublication,
                                        BuiltinTopicDcpsSubscription)
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState
        from cyclonedds.domain import DomainParticipant

        self.dp = DomainParticipant(domain)
        self.readers = {name: BuiltinDataReader(self.dp, topic) for name, topic in [
            ("participants", BuiltinTopicDcpsParticipant), ("writers", BuiltinTopicDcpsPublication),
            ("readers", BuiltinTopicDcpsSubscription)]}
        self.alive = {name: ReadCondition(r, ViewState.Any | InstanceState.Alive | SampleState.Any)
                      for name, r in self.readers.items()}

    def count(self) -> dict:
        own = str(self.dp.guid)
        counts = {}
        for name, reader in self.readers.items():
            samples = reader.read(N=100_000, condition=self.alive[name])
            keys = {str(s.key) for s in samples
                    if str(getattr(s, "participant_key", s.key)) != own}
            counts[name] = len(keys)
        return counts


def plot(rows, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [r["t"] / 60 for r in rows]
    fig, (mem, rate) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    mem.plot(t, [r["learner_rss_mb"] for r in rows], label="learner")
    mem.plot(t, [r["sim_rss_mb"] for r in rows], label="sim_stub")
    mem.set_ylabel("resident memory (MB)")
    mem.set_ylim(bottom=0)
    mem.legend()
    rate.plot(t, [r["steps_per_s"] for r in rows], color="tab:green")
    rate.set_ylabel("env steps/s (training)")
    rate.set_ylim(bottom=0)
    rate.set_xlabel("minutes")
    fig.suptitle("Lockstep training over DDS (corridor, resets every episode)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main():
    minutes = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    out = Path(sys.argv[2] if len(sys.argv) > 2 else ROOT / "runs" / "soak")
    out.mkdir(parents=True, exist_ok=True)
    domain = random_domain()
    params = ROOT / "params/learner_corridor.yaml"
    sim = Node([binary("sim_stub"), "--world", "corridor", "--mode", "lockstep", "--domain-id", domain,
                "--ros-args", "-p", "control_period:=0.25"], domain, out / "sim.log")
    learner = Node([binary("learner"), "--params", params, "train", "--transport", "ros2", "--output", out / "run",
                    "--steps", "100000000"], domain, out / "learner.log")
    census = Census(domain)
    rows, counts = [], {}
    start = time.monotonic()
    last = (0.0, 0, 0)
    try:
        while (now := time.monotonic() - start) < minutes * 60:
            time.sleep(SAMPLE_EVERY)
            now = time.monotonic() - start
            if learner.proc.poll() is not None or sim.proc.poll() is not None:
                raise SystemExit(f"a node exited early; logs in {out}")
            p = progress(learner.output()) or (0, 0)
            rate = (p[1] - last[2]) / (now - last[0])
            rows.append(dict(t=round(now, 1), learner_rss_mb=round(rss_mb(learner.proc.pid), 1),
                             sim_rss_mb=round(rss_mb(sim.proc.pid), 1), episodes=p[0], steps=p[1],
                             steps_per_s=round(rate, 1)))
            last = (now, p[0], p[1])
            if "warm" not in counts and now >= WARM_UP:
                counts["warm"] = dict(census.count(), episodes=p[0], steps=p[1])
            print(f"[soak] {now / 60:5.1f} min  learner {rows[-1]['learner_rss_mb']:6.1f} MB  sim "
                  f"{rows[-1]['sim_rss_mb']:5.1f} MB  {rate:7.1f} steps/s  episodes {p[0]}", flush=True)
        counts["end"] = dict(census.count(), episodes=rows[-1]["episodes"], steps=rows[-1]["steps"])
    finally:
        learner.stop()
        sim.stop()

    with open(out / "soak.csv", "w") as f:
        f.write(",".join(rows[0]) + "\n")
        for r in rows:
            f.write(",".join(str(v) for v in r.values()) + "\n")
    steady = [r for r in rows if r["t"] >= WARM_UP]
    half = len(steady) // 2
    mean = lambda rs, k: sum(r[k] for r in rs) / len(rs)  # noqa: E731
    summary = dict(
        date=datetime.now().isoformat(timespec="seconds"), minutes=minutes, census=counts,
        resets_between_censuses=counts["end"]["episodes"] - counts["warm"]["episodes"],
        learner_rss_mb=dict(warm=steady[0]["learner_rss_mb"], end=rows[-1]["learner_rss_mb"],
                            max=max(r["learner_rss_mb"] for r in rows)),
        sim_rss_mb=dict(warm=steady[0]["sim_rss_mb"], end=rows[-1]["sim_rss_mb"],
                        max=max(r["sim_rss_mb"] for r in rows)),
        steps_per_s=dict(first_half=round(mean(steady[:half], "steps_per_s"), 1),
                         second_half=round(mean(steady[half:], "steps_per_s"), 1)),
    )
    (out / "soak.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot(rows, out / "soak.png")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
