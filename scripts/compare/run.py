"""Table II's Python section: `learner train` (DDQN+PER, `tuned`) beside Stable-Baselines3
DQN (its defaults, and tuned as far as it allows) and the CleanRL-style DDQN+PER of
scripts/compare/ddqn_per.py, all on pernav's `paper` world with the same budget, seeds
and validation pairs; each policy scored by `learner eval` on the same 100 unseen pairs.

    .venv/bin/python scripts/compare/run.py            # 4 methods × 5 seeds, ≈ 45 min on 2 cores
    .venv/bin/python scripts/compare/run.py --quick    # 2 seeds, 30,000 steps, ≈ 6 min

Writes results/python/{results.json,python.md} (with --quick: runs/python-quick/).
Two runs at a time, one thread each. A run that already has its evaluation is not run
again (delete its directory under runs/ to redo it). Wall times are training time with
validation left out, for every method.
"""

import argparse
import json
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
LEARNER = ROOT / "target/release/learner"
PY = sys.executable
EVAL_SEED = 20261215  # Table II's evaluation seed: used for no tuning and no validation
TARGET = 95.0

METHODS = {
    "learner_ddqn_per": "learner train (Rust, DDQN+PER, `tuned`)",
    "cleanrl_ddqn_per": "CleanRL-style DDQN+PER (PyTorch, one file, `tuned` settings)",
    "sb3_dqn_tuned": "Stable-Baselines3 DQN, tuned to `tuned` as far as it allows",
    "sb3_dqn_defaults": "Stable-Baselines3 DQN, its defaults",
}


def train_command(method, seed, out, steps, eval_every):
    if method == "learner_ddqn_per":
        # Validation every ≈ eval_every steps (episodes average ≈ 140 steps in `paper`); its
        # wall time leaves its validations out, as the scripts' do.
        return [LEARNER, "train", "--seed", str(seed), "--steps", str(steps), "--output", out,
                "--ros-args", "-p", "threads:=1", "-p", f"eval_every:={max(1, eval_every // 140)}", "-p", "checkpoint_every:=0"]
    if method == "cleanrl_ddqn_per":
        return [PY, ROOT / "scripts/compare/ddqn_per.py", "--seed", str(seed), "--output", out,
                "--total-timesteps", str(steps), "--eval-every", str(eval_every)]
    preset = method.removeprefix("sb3_dqn_")
    return [PY, ROOT / "scripts/compare/sb3_dqn.py", "--preset", preset, "--seed", str(seed), "--output", out,
            "--total-timesteps", str(steps), "--eval-every", str(eval_every)]


def run(method, seed, runs, steps, eval_every):
    """Trains and evaluates one run, unless it already has its evaluation (a rerun resumes)."""
    out = runs / method / str(seed)
    if (out / "eval.json").exists():
        return
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    with open(out / "train.log", "w") as log:
        done = subprocess.run([str(c) for c in train_command(method, seed, out, steps, eval_every)],
                              stdout=log, stderr=subprocess.STDOUT, env={**_env(), "OMP_NUM_THREADS": "1"})
    if done.returncode != 0:
        raise SystemExit(f"{method} seed {seed}: training failed, see {out / 'train.log'}")
    done = subprocess.run([str(LEARNER), "eval", "--checkpoint", str(out / "best"), "--trials", "100", "--seed",
                           str(EVAL_SEED), "--output", str(out / "eval.json"), "--ros-args", "-p", "threads:=1"],
                          capture_output=True, text=True, env=_env())
    if done.returncode != 0:
        raise SystemExit(f"{method} seed {seed}: learner eval failed: {done.stderr[-2000:]}")


def training_wall(out):
    """Seconds of training, validation left out: the learner's final checkpoint's, the
    scripts' summary's."""
    if (out / "summary.json").exists():
        return json.loads((out / "summary.json").read_text())["wall_time"]
    return json.loads((out / "checkpoint" / "state.json").read_text())["wall_time"]


def _env():
    import os
    return {**os.environ, "RUST_LOG": "warn"}


def curve(out):
    """(env_steps, success, wall) rows of a run's validations, learner's or a script's."""
    path = out / ("validation.csv" if (out / "validation.csv").exists() else "metrics.csv")
    lines = path.read_text().splitlines()[1:]
    rows = []
    for line in lines:
        f = line.split(",")
        if path.name == "validation.csv":  # episode,env_steps,success_rate,wall_time
            rows.append((int(f[1]), float(f[2]), float(f[3])))
        else:  # env_steps,updates,success_rate,wall_time
            rows.append((int(f[0]), float(f[2]), float(f[3])))
    return rows


def bootstrap(values, rng, resamples=10_000):
    """Mean with a 95 % percentile-bootstrap interval over seeds (as the learner's stats.rs)."""
    x = np.asarray([v for v in values if v is not None], float)
    if len(x) == 0:
        return None
    means = rng.choice(x, (resamples, len(x))).mean(axis=1)
    return {"value": float(x.mean()), "low": float(np.percentile(means, 2.5)),
            "high": float(np.percentile(means, 97.5)), "n": int(len(x))}


def show(e, digits=1, unit=""):
    if e is None:
        return "never"
    s = f"{e['value']:.{digits}f}{unit} [{e['low']:.{digits}f}, {e['high']:.{digits}f}]"
    return s + (f" ({e['n']} of the seeds)" if e.get("of") and e["n"] < e["of"] else "")


def update_cost(method, out):
    """Seconds per gradient step: the scripts time it; the learner's is its profile's."""
    summary = out / "summary.json"
    if summary.exists():
        return json.loads(summary.read_text())["update_time"]
    return None


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--seeds", type=int)
    p.add_argument("--steps", type=int)
    p.add_argument("--methods", nargs="+", choices=list(METHODS), default=list(METHODS))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--output", type=Path, help="where results.json and python.md go")
    p.add_argument("--runs", type=Path, help="where the runs go (default runs/python or runs/python-quick)")
    p.add_argument("--eval-every", type=int, default=2_000, help="environment steps between validations")
    args = p.parse_args()
    seeds = args.seeds or (2 if args.quick else 5)
    steps = args.steps or (30_000 if args.quick else 100_000)
    output = args.output or ROOT / ("runs/python-quick" if args.quick else "results/python")
    runs = args.runs or ROOT / "runs" / ("python-quick" if args.quick else "python")
    eval_every = args.eval_every
    if not LEARNER.exists():
        raise SystemExit(f"{LEARNER} missing: cargo build --release first")

    jobs = [(m, s) for s in range(seeds) for m in args.methods]
    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(lambda j: run(*j, runs, steps, eval_every), jobs))

    rng = np.random.default_rng(0)
    results = {"steps": steps, "seeds": seeds, "eval_seed": EVAL_SEED, "eval_trials": 100, "target": TARGET,
               "methods": {}}
    for m in args.methods:
        per_seed = []
        for s in range(seeds):
            out = runs / m / str(s)
            ev = json.loads((out / "eval.json").read_text())["summary"]
            rows = curve(out)
            hit = next((r for r in rows if r[1] >= TARGET), None)
            per_seed.append({"seed": s, "success": ev["success_rate"], "collisions": ev["collisions"],
                             "timeouts": ev["timeouts"], "mean_time": ev["mean_time"],
                             "steps_to_target": hit[0] if hit else None, "wall_to_target": hit[2] if hit else None,
                             "wall": training_wall(out), "update_time": update_cost(m, out)})
        row = {"description": METHODS[m], "seeds": per_seed}
        for key in ("success", "collisions", "timeouts", "mean_time", "steps_to_target", "wall_to_target", "wall",
                    "update_time"):
            row[key] = bootstrap([x[key] for x in per_seed], rng)
            if row[key] is not None:
                row[key]["of"] = seeds
        results["methods"][m] = row

    output.mkdir(parents=True, exist_ok=True)
    tmp = output / "results.json.tmp"
    tmp.write_text(json.dumps(results, indent=1))
    tmp.rename(output / "results.json")
    lines = [f"# Python RL libraries beside `learner train` (`paper`, {steps:,} environment steps, {seeds} seeds)", "",
             f"Success on 100 unseen pairs (`learner eval --seed {EVAL_SEED}`, greedy under the shield), mean over "
             "seeds with 95 % bootstrap intervals; steps and wall time to the first validation (50 pairs) at "
             f"≥ {TARGET:.0f} %; the update step's cost per gradient step.", "",
             "| method | success % | collisions | timeouts | time to goal s | steps to 95 % | wall to 95 % s "
             "| wall s | update ms |", "|---|---|---|---|---|---|---|---|---|"]
    for m, row in results["methods"].items():
        ms = None if row["update_time"] is None else {k: (v * 1e3 if isinstance(v, float) else v)
                                                      for k, v in row["update_time"].items()}
        lines.append(f"| {row['description']} | {show(row['success'])} | {show(row['collisions'])} | "
                     f"{show(row['timeouts'])} | {show(row['mean_time'])} | {show(row['steps_to_target'], 0)} | "
                     f"{show(row['wall_to_target'])} | {show(row['wall'])} | "
                     f"{'cargo bench (docs: python.md)' if ms is None else show(ms, 2)} |")
    (output / "python.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
