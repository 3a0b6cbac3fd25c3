"""scripts/compare/run.py end to end on a tiny budget: every method trains, is exported or
checkpointed, scored by `learner eval` on the same 100 pairs, and lands in the table."""

import json
import subprocess
import sys

from conftest import ROOT


def test_the_side_by_side_runs_every_method_and_scores_them_on_the_same_pairs(tmp_path):
    done = subprocess.run([sys.executable, ROOT / "scripts/compare/run.py", "--steps", "1000", "--seeds", "1",
                           "--eval-every", "500", "--output", tmp_path / "out", "--runs", tmp_path / "runs"],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert set(results["methods"]) == {"learner_ddqn_per", "cleanrl_ddqn_per", "sb3_dqn_tuned", "sb3_dqn_defaults"}
    for method, row in results["methods"].items():
        evaluation = json.loads((tmp_path / "runs" / method / "0" / "eval.json").read_text())
        assert evaluation["summary"]["trials"] == 100 and evaluation["summary"]["seed"] == results["eval_seed"]
        seeds = [t["seed"] for t in evaluation["trials"]]
        assert row["success"]["value"] == evaluation["summary"]["success_rate"]
        if method == "learner_ddqn_per":
            first = seeds
        assert seeds == first, "every method is scored on the same pairs"
    table = (tmp_path / "out" / "python.md").read_text()
    assert table.count("\n| ") == 5, table  # the header and a row per method
