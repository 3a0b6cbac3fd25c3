"""The network sweep's table (docs/src/exp-network.md) from results.json and A* + DWA's
trials on the same pairs (baseline_paper.json, `learner baseline --world paper --trials 100
--seed 20261229`): success, time to goal, the time paired trial by trial against A* + DWA
(mean of the per-trial ratios over trials both finished, with a 95 % bootstrap interval
over seeds and trials), and training wall time per run.

    .venv/bin/python results/network/table.py
"""

import json
import random
import statistics
from pathlib import Path

HERE = Path(__file__).parent


def paired(runs, baseline):
    """Mean of t_policy / t_A* over trials both reached, and a 95 % bootstrap interval
    resampling seeds, then trials within each."""
    theirs = {t["index"]: t["time"] for t in baseline["trials"] if t["outcome"] == "goal"}
    per_seed = [[t["time"] / theirs[t["index"]] for t in run["trials"]
                 if t["outcome"] == "goal" and t["index"] in theirs] for run in runs]
    mean = statistics.fmean(r for seed in per_seed for r in seed)
    rng, draws = random.Random(0), []
    for _ in range(2000):
        seeds = [rng.choice(per_seed) for _ in per_seed]
        draws.append(statistics.fmean(rng.choice(s) for s in seeds for _ in s))
    draws.sort()
    return mean, draws[50], draws[1949]


def main():
    results = json.loads((HERE / "results.json").read_text())
    baseline = json.loads((HERE / "baseline_paper.json").read_text())
    rows = [("2 × 512 (tuned)", results["methods"][0])] + [(a["description"], a) for a in results["ablations"]]
    print("| network | success % (95 % CI) | time to goal (s) | time / A* + DWA, paired (95 % CI) | train min / run |")
    print("|---|---|---|---|---|")
    for label, row in rows:
        runs = [r for r in results["runs"] if r["id"]["method"] == row["method"] and
                (r["id"].get("variant") or "") == (row.get("variant") or "")]
        assert len(runs) == len(row["seeds"]), (label, len(runs))
        ratio, low, high = paired(runs, baseline)
        s = row["success_mean"]
        minutes = statistics.median(r["train_seconds"] for r in runs) / 60
        print(f"| {label} | {s['value']:.1f} [{s['low']:.1f}, {s['high']:.1f}] | {row['time_to_goal']:.1f} | "
              f"{ratio:.3f} [{low:.3f}, {high:.3f}] | {minutes:.2f} |")


if __name__ == "__main__":
    main()
