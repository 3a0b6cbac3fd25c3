"""The network sweep on the generalist's task (docs/src/exp-network.md) from results.json:
for each network, over the seven held-out worlds (500 trials each, the same for every arm):
success, the time against A* + DWA's on the same trials, time over the optimal route, and
the steps and wall time to 95 % validation success, with 95 % bootstrap intervals over the
seeds (each seed's figure is its mean over the worlds).

    .venv/bin/python results/network-gen/table.py
"""

import json
import math
import random
import statistics
from pathlib import Path

HERE = Path(__file__).parent


def interval(values, draws=4000):
    """Mean and a 95 % percentile-bootstrap interval, resampling seeds."""
    rng = random.Random(0)
    means = sorted(statistics.fmean(rng.choice(values) for _ in values) for _ in range(draws))
    return statistics.fmean(values), means[int(0.025 * draws)], means[int(0.975 * draws) - 1]


def per_seed(run, baseline):
    """A run's mean success over the held-out worlds, and its geometric-mean time ratio to
    A* + DWA's (mean time to goal over each world's successful trials, as the report gives)."""
    rows = run["held_out"]
    success = statistics.fmean(h["summary"]["success_rate"] for h in rows)
    ratios = [h["summary"]["mean_time"] / baseline[h["summary"]["world"]] for h in rows]
    over = statistics.fmean(h["time"]["time_over_optimal"] for h in rows)
    return success, math.exp(statistics.fmean(math.log(r) for r in ratios)), over


def main():
    results = json.loads((HERE / "results.json").read_text())
    baseline = {b["summary"]["world"]: b["summary"]["mean_time"] for b in results["held_out_baselines"]}
    rows = [("2 × 512 (tuned)", results["methods"][0])] + [(a["description"], a) for a in results["ablations"]]
    print("| network | held-out success % (95 % CI) | time / A* + DWA (95 % CI) | T / OT | "
          "steps to 95 % (median) | min to 95 % (median) | train min / run |")
    print("|---|---|---|---|---|---|---|")
    for label, row in rows:
        variant = row.get("variant") or ""
        runs = [r for r in results["runs"] if r["id"]["method"] == row["method"] and
                (r["id"].get("variant") or "") == variant]
        assert len(runs) == len(row["seeds"]), (label, len(runs))
        seeds = [per_seed(r, baseline) for r in runs]
        s, s_lo, s_hi = interval([x[0] for x in seeds])
        t, t_lo, t_hi = interval([x[1] for x in seeds])
        over = statistics.fmean(x[2] for x in seeds)
        # The report's medians are over the seeds that reached 95 %.
        got = f" ({row['reached_95']} of {len(runs)})" if row["reached_95"] < len(runs) else ""
        steps = f"{row['median_steps_to_95']:,.0f}{got}" if row["reached_95"] else "–"
        minutes = f"{row['median_minutes_to_95']:.2f}" if row["reached_95"] else "–"
        train = statistics.median(r["train_seconds"] for r in runs) / 60
        print(f"| {label} | {s:.2f} [{s_lo:.2f}, {s_hi:.2f}] | {t:.3f} [{t_lo:.3f}, {t_hi:.3f}] | {over:.3f} | "
              f"{steps} | {minutes} | {train:.2f} |")


if __name__ == "__main__":
    main()
