"""The transfer benchmark: each committed policy on the same held-out trials in sim_stub
(in-process) and in the physics simulator (MuJoCo, stepped, over ROS 2), success judged by
each simulator's truth, and the change from one to the other, paired, with 95 % intervals.

    scripts/transfer-bench [--trials 20] [--seed 20261224] [--out results/transfer]

In sim_stub a trial succeeds when the learner reaches the goal (sim_stub's odometry is its
truth). In the physics simulator it succeeds when the robot never touched anything and its
true pose ends within the goal distance (plus 2 cm for the localiser's 30 Hz TF). Time is
sim time from the episode's reset to its end; the ratio is physics over sim_stub on the
trials both reached. Written atomically to OUT/results.json and OUT/table.md.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
LEARNER = ROOT / "target/release/learner"
SIM_STUB = ROOT / "target/release/sim_stub"
GOAL_TOLERANCE = 0.02

CASES = [
    # (label, checkpoint, world)
    # Retrained under the wheel limit (issue 40); the one trained before it beside it.
    ("generalist (map route)", "results/generalisation-wheels/ddqn_per_gen_wheels", "paper"),
    ("generalist (map route)", "results/generalisation-wheels/ddqn_per_gen_wheels", "gen:barn:11"),
    ("generalist, before the wheel limit", "results/generalisation-mirror/ddqn_per_gen_mirror", "paper"),
    ("lidar only", "results/mapless-wheels/ddqn_per_mapless", "paper"),
    ("movers, late-robot shield", "results/movers-wheels/ddqn_per_movers_wheels", "paper:movers=4"),
    ("movers, late-robot shield, LDS-01 in training", "results/movers-wheels/ddqn_per_movers_wheels_lds01_training",
     "paper:movers=4"),
    # The classical rival on the same trials: A* on the world's map, DWA on the live scan.
    ("A* + DWA", None, "paper"),
    ("A* + DWA", None, "gen:barn:11"),
    ("A* + DWA", None, "paper:movers=4"),
]
# The LDS-01's noise, filtered as on a robot (docs/src/ros2-training.md): every run, both
# simulators; `--learner-param=scan_filter.median:=1` after it turns it off.
DEFAULT_LEARNER_PARAMS = ["scan_filter.median:=5"]
BASELINE_GOAL_DISTANCE = 0.2  # the tuned profile's, which `learner baseline` judges by


def run(args, **kwargs):
    done = subprocess.run([str(a) for a in args], capture_output=True, text=True, **kwargs)
    if done.returncode != 0:
        sys.exit(f"transfer-bench: {' '.join(map(str, args[:3]))} failed:\n{done.stderr[-3000:]}")
    return done


def command(checkpoint, world, trials, seed, out):
    """`learner eval` of a checkpoint, or `learner baseline` (A* + DWA) without one."""
    if checkpoint is None:
        return [LEARNER, "baseline", "--world", world, "--trials", trials, "--seed", seed, "--output", out]
    return [LEARNER, "eval", "--checkpoint", ROOT / checkpoint, "--world", world, "--trials", trials, "--seed", seed,
            "--output", out]


def learner_params(params):
    """`-p NAME:=VALUE` for each, after `--ros-args`, for both simulators' runs alike."""
    return [a for p in params for a in ("-p", p)]


def in_process(checkpoint, world, trials, seed, out, params=()):
    extra = ["--ros-args", *learner_params(params)] if params else []
    run([*command(checkpoint, world, trials, seed, out), *extra], timeout=1800)
    return json.loads(Path(out).read_text())["trials"]


def in_physics(checkpoint, world, trials, seed, out, domain, log, extra=(), params=()):
    sim = subprocess.Popen([sys.executable, ROOT / "physics_sim/physics_sim.py", "--world", world, "--mode", "stepped",
                            "--domain", str(domain), "--sim-stub", SIM_STUB, *extra], stdout=open(log, "w"),
                           stderr=subprocess.STDOUT)
    try:
        time.sleep(3.0)
        started = time.monotonic()
        run([*command(checkpoint, world, trials, seed, out), "--transport", "ros2", "--ros-args",
             "-p", "ros2.reset_service:=/physics_sim/reset_episode", "-p", "ros2.global_frame:=map",
             *learner_params(params)],
            timeout=3600, env={**os.environ, "ROS_DOMAIN_ID": str(domain)})
        wall = time.monotonic() - started
    finally:
        sim.terminate()
        sim.wait(20)
    reports = [json.loads(line[6:]) for line in open(log) if line.startswith("truth ")]
    return json.loads(Path(out).read_text())["trials"], reports, wall


def bootstrap(values, statistic, rng, n=5000):
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return [float("nan")] * 2
    draws = [statistic(values[rng.integers(0, len(values), len(values))]) for _ in range(n)]
    return [float(np.percentile(draws, 2.5)), float(np.percentile(draws, 97.5))]


def case(label, checkpoint, world, args, domain, rng, work):
    goal_distance = BASELINE_GOAL_DISTANCE if checkpoint is None else \
        json.loads((ROOT / checkpoint / "state.json").read_text())["config"]["reward"]["goal_distance"]
    stub = in_process(checkpoint, world, args.trials, args.seed, work / "stub.json", args.learner_param)
    phys, reports, wall = in_physics(checkpoint, world, args.trials, args.seed, work / "phys.json", domain,
                                     work / "physics_sim.log", args.physics_arg, args.learner_param)
    rows = []
    for a, b in zip(stub, phys):
        # The trial's last report: a reset the learner retried leaves one of its own first.
        mine = [r for r in reports if r["goal"] == b["goal"] and r["start"][:2] == b.get("start", r["start"])[:2]]
        truth = mine[-1] if mine else None
        ok_phys = truth is not None and truth["contacts"] == 0 and truth["goal_distance"] <= goal_distance + GOAL_TOLERANCE
        rows.append({"index": a["index"], "stub_goal": a["outcome"] == "goal", "physics_goal": bool(ok_phys),
                     "physics_learner_outcome": b["outcome"], "stub_time": a["time"], "physics_time": b["time"],
                     "stub_path": a["path_length"], "physics_path": b["path_length"],
                     "contacts": truth["contacts"] if truth else None,
                     "true_goal_distance": truth["goal_distance"] if truth else None})
    success = lambda key: float(np.mean([r[key] for r in rows]) * 100)  # noqa: E731
    diffs = [100.0 * (r["physics_goal"] - r["stub_goal"]) for r in rows]
    both = [r for r in rows if r["stub_goal"] and r["physics_goal"]]
    ratios = [r["physics_time"] / r["stub_time"] for r in both]
    sim_seconds = sum(r["physics_time"] for r in rows)
    return {"policy": label, "checkpoint": checkpoint, "world": world, "trials": len(rows),
            "sim_stub_success": success("stub_goal"), "physics_success": success("physics_goal"),
            "success_change": float(np.mean(diffs)), "success_change_ci": bootstrap(diffs, np.mean, rng),
            "time_ratio": float(np.mean(ratios)) if ratios else float("nan"),
            "time_ratio_ci": bootstrap(ratios, np.mean, rng),
            "sim_stub_time": float(np.mean([r["stub_time"] for r in both])) if both else float("nan"),
            "physics_time": float(np.mean([r["physics_time"] for r in both])) if both else float("nan"),
            "contacts": sum(r["contacts"] or 0 for r in rows),
            "physics_rate": sim_seconds / wall, "rows": rows}


def against_classical(results, rng, sims=("stub", "physics")):
    """Each learned row's time over A* + DWA's on the same world, in each simulator, paired
    over the trials both reached there (below 1: faster), with a 95 % interval: the standing
    the policy had in sim_stub beside the one it keeps in the physics."""
    classical = {r["world"]: r for r in results if r["checkpoint"] is None}
    for r in results:
        rival = classical.get(r["world"])
        if r["checkpoint"] is None or rival is None or rival["trials"] != r["trials"]:
            continue
        for sim in sims:
            pairs = [(a[f"{sim}_time"], b[f"{sim}_time"]) for a, b in zip(r["rows"], rival["rows"])
                     if a[f"{sim}_goal"] and b[f"{sim}_goal"]]
            ratios = [a / b for a, b in pairs]
            r[f"{sim}_vs_classical"] = float(np.mean(ratios)) if ratios else float("nan")
            r[f"{sim}_vs_classical_ci"] = bootstrap(ratios, np.mean, rng)


def table(results):
    lines = ["| policy | world | trials | sim_stub success % | physics success % | change (points, 95 % CI) | "
             "time sim_stub / physics (s) | time ratio (95 % CI) | time vs A* + DWA, sim_stub (95 % CI) | "
             "time vs A* + DWA, physics (95 % CI) | contacts | physics × real time |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def rival(r, sim):
        if f"{sim}_vs_classical" not in r:
            return "–"
        lo, hi = r[f"{sim}_vs_classical_ci"]
        return f"{r[f'{sim}_vs_classical']:.3f} [{lo:.3f}, {hi:.3f}]"

    for r in results:
        lo, hi = r["success_change_ci"]
        tlo, thi = r["time_ratio_ci"]
        lines.append(f"| {r['policy']} | {r['world']} | {r['trials']} | {r['sim_stub_success']:.1f} | "
                     f"{r['physics_success']:.1f} | {r['success_change']:+.1f} [{lo:+.1f}, {hi:+.1f}] | "
                     f"{r['sim_stub_time']:.1f} / {r['physics_time']:.1f} | {r['time_ratio']:.3f} [{tlo:.3f}, {thi:.3f}] | "
                     f"{rival(r, 'stub')} | {rival(r, 'physics')} | {r['contacts']} | {r['physics_rate']:.1f} |")
    return "\n".join(lines) + "\n"


def write_atomically(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False) as f:
        f.write(text)
    os.replace(f.name, path)


def main():
    ap = argparse.ArgumentParser(prog="transfer-bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=20261224, help="the trials' seed (learner eval --seed)")
    ap.add_argument("--out", type=Path, default=ROOT / "results/transfer")
    ap.add_argument("--only", default=None, help="run the cases whose policy or world contains this")
    ap.add_argument("--learner-param", action="append", default=[],
                    help="a learner parameter for both simulators' runs (repeatable; after the default "
                         f"{' '.join(DEFAULT_LEARNER_PARAMS)}), e.g. --learner-param=shield.margin:=0.05")
    ap.add_argument("--physics-arg", action="append", default=[],
                    help="an argument for the physics simulator (repeatable), e.g. --physics-arg=--no-noise")
    ap.add_argument("--domain", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "0")) or 171)
    args = ap.parse_args()
    args.learner_param = DEFAULT_LEARNER_PARAMS + args.learner_param
    if args.trials < 1:
        ap.error("--trials must be at least 1")
    for binary in (LEARNER, SIM_STUB):
        if not binary.exists():
            sys.exit(f"transfer-bench: {binary} is missing (cargo build --release)")
    rng = np.random.default_rng(0)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, checkpoint, world) in enumerate(CASES):
            if args.only and args.only not in label and args.only not in world:
                continue
            work = Path(tmp) / str(k)
            work.mkdir()
            print(f"[transfer-bench] {label} on {world} ({args.trials} trials)", file=sys.stderr, flush=True)
            results.append(case(label, checkpoint, world, args, args.domain, rng, work))
            print(table(results[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    against_classical(results, rng)
    write_atomically(args.out / "results.json",
                     json.dumps({"seed": args.seed, "physics_args": args.physics_arg, "learner_params": args.learner_param,
                                 "results": results}, indent=1) + "\n")
    write_atomically(args.out / "table.md", table(results))
    print(table(results))


if __name__ == "__main__":
    main()
