"""`learner experiment` end to end on a tiny grid: every output is written, numbers agree
across files, and a second invocation skips finished runs and retrains only what is missing."""

import json
import subprocess

from conftest import ROOT, binary

TINY = """
name: tiny
profile: tuned
worlds: [corridor, empty]
methods: [dqn, ddqn_per]
seeds: 2
eval_trials: 6
eval_seed: 7
jobs: 2
trajectories: 3
train:
  episodes: 12
  threads: 1
  control_period: 0.25
  learning_starts: 100
  eval_every: 6
  eval_trials: 3
  reward: {max_steps: 40}
ablations:
  - name: one_step
    description: "one-step returns"
    train: {agent: {n_step: 1}}
"""


def run(config, out, *extra):
    return subprocess.run([binary("learner"), "experiment", "--config", config, "--output", out, *extra],
                          capture_output=True, text=True, timeout=600)


def test_experiment_writes_the_table_the_figures_and_every_raw_number(tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY)
    out = tmp_path / "results"
    first = run(config, out)
    assert first.returncode == 0, first.stderr[-3000:]
    for name in ["table2.md", "results.json", "fig3.png", "fig3_empty.png", "trajectories_corridor.png",
                 "trajectories_empty.png"]:
        assert (out / name).exists(), name
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".partial*")), "temporary files are renamed into place"
    report = json.loads((out / "results.json").read_text())
    # The grid, then the ablation: DDQN+PER on the first world, every seed.
    assert len(report["runs"]) == 2 * 2 * 2 + 2
    ablated = [r for r in report["runs"] if r["id"].get("variant")]
    assert [(r["id"]["world"], r["id"]["method"], r["id"]["variant"]) for r in ablated] == \
        [("corridor", "ddqn_per", "one_step")] * 2
    assert (out / "runs" / "corridor" / "ddqn_per-one_step" / "seed1" / "result.json").exists()
    assert [a["variant"] for a in report["ablations"]] == ["one_step"]
    assert report["ablation_effects"][0]["name"] == "one_step − DDQN+PER"
    # The classical baseline on every world's evaluation pairs.
    assert [b["world"] for b in report["baselines"]] == ["corridor", "empty"]
    assert all(b["trials"] == 6 for b in report["baselines"])
    assert report["revision"] and report["command"].split()[1] == "experiment"
    # Every method saw the same evaluation pairs.
    seeds = {tuple(t["seed"] for t in r["trials"]) for r in report["runs"] if r["id"]["world"] == "corridor"}
    assert len(seeds) == 1
    for r in report["runs"]:
        assert len(r["returns"]) == 12 and r["summary"]["trials"] == 6
        assert sum(1 for t in r["trials"] if t.get("path")) == 3
        outcomes = [t["outcome"] for t in r["trials"]]
        assert r["summary"]["successes"] == outcomes.count("goal")
    rows = {(m["world"], m["method"]): m for m in report["methods"]}
    assert all(not m["variant"] for m in report["methods"])
    assert set(rows) == {(w, m) for w in ["corridor", "empty"] for m in ["dqn", "ddqn_per"]}
    for (world, method), m in rows.items():
        per_seed = [r["summary"]["success_rate"] for r in report["runs"]
                    if r["id"]["world"] == world and r["id"]["method"] == method and not r["id"].get("variant")]
        assert m["success"] == per_seed
        assert abs(m["success_mean"]["value"] - sum(per_seed) / 2) < 1e-9
        assert m["success_mean"]["low"] <= m["success_mean"]["value"] <= m["success_mean"]["high"]
    table = (out / "table2.md").read_text()
    assert "| DDQN+PER |" in table and "| 99 | 13.9 | 15.31 |" in table, "beside the paper's numbers"
    assert "PER − uniform" in table and "fig3.png" in table
    assert "## Ablations" in table and "| one_step | one-step returns |" in table
    assert "A* + DWA" in table and "reached 95 %" in table
    assert (out / "ddqn_per_corridor" / "online.safetensors").exists()

    # Finished runs are skipped; a run whose result is gone is trained again.
    lost = out / "runs" / "empty" / "dqn" / "seed1"
    (lost / "result.json").unlink()
    second = run(config, out)
    assert second.returncode == 0, second.stderr[-3000:]
    assert second.stderr.count("already finished") == 9, second.stderr[-3000:]
    again = json.loads((out / "results.json").read_text())
    assert [r["summary"] for r in again["runs"]] == [r["summary"] for r in report["runs"]], \
        "the same seeds give the same results"


def test_a_bad_experiment_file_is_refused_with_the_field_named(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text(TINY.replace("seeds: 2", "seeds: 0"))
    done = run(config, tmp_path / "out")
    assert done.returncode != 0 and "`seeds`" in done.stderr
    config.write_text(TINY.replace("episodes: 12", "episodes: 12\n  batch_size: -1"))
    done = run(config, tmp_path / "out")
    assert done.returncode != 0 and "batch_size" in done.stderr


GENERALIST = """
name: gen
profile: tuned
worlds: [gen:mix]
methods: [ddqn_per]
seeds: 2
eval_trials: 6
eval_seed: 11
held_out: [gen:barn, corridor]
baseline_mapless: true
policy: ddqn_per_gen
jobs: 2
trajectories: 2
train:
  episodes: 8
  threads: 1
  envs: 2
  learning_starts: 100
  eval_every: 8
  eval_trials: 2
  reward: {max_steps: 40}
  route: {source: map}
ablations:
  - name: no_time_term
    description: "the profile's step reward"
    train: {reward: {step: -0.02}}
"""


def test_a_generalist_is_evaluated_on_held_out_worlds_beside_the_baseline(tmp_path):
    config = tmp_path / "gen.yaml"
    config.write_text(GENERALIST)
    out = tmp_path / "results"
    done = run(config, out)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((out / "results.json").read_text())
    assert (out / "ddqn_per_gen" / "online.safetensors").exists(), "the policy under its given name"
    assert (out / "runs" / "gen_mix" / "ddqn_per" / "seed1" / "result.json").exists()
    for r in report["runs"]:
        held = {h["summary"]["world"]: h for h in r["held_out"]}
        assert list(held) == ["gen:barn", "corridor"]
        for h in held.values():
            assert h["summary"]["trials"] == 6 and h["summary"]["seed"] == 11
            t = h["time"]
            assert 0.0 <= t["barn_score"] <= 0.5 and t["optimal_time"] > 0
            if h["summary"]["successes"]:
                # Nobody beats the shortest route at top speed.
                assert t["time_over_optimal"] >= 1.0
            # One time per trial, in trial order, for the paired comparison: the reached
            # ones' mean is the summary's mean time.
            reached = [x for x in t["times"] if x is not None]
            assert len(t["times"]) == 6 and len(reached) == h["summary"]["successes"]
            if reached:
                assert abs(sum(reached) / len(reached) - h["summary"]["mean_time"]) < 1e-9
        # Paths kept on the fixed world only (a generated family changes world every trial).
        assert len(held["corridor"]["paths"]) == 2 and "paths" not in held["gen:barn"]
    bases = {b["summary"]["world"]: b for b in report["held_out_baselines"]}
    assert list(bases) == ["gen:barn", "corridor"]
    # The baseline on the same trials: the same optimal times as the learned runs'.
    for world, b in bases.items():
        assert b["time"]["optimal_time"] == report["runs"][0]["held_out"][list(bases).index(world)]["time"]["optimal_time"]
    rows = {(h["world"], h["method"], h["variant"]) for h in report["held_out"]}
    assert rows == {(w, "ddqn_per", v) for w in ["gen:barn", "corridor"] for v in ["", "no_time_term"]}
    for h in report["held_out"]:
        runs = [r for r in report["runs"] if r["id"].get("variant", "") == h["variant"]]
        per_seed = [next(o for o in r["held_out"] if o["summary"]["world"] == h["world"])["summary"]["success_rate"]
                    for r in runs]
        assert h["success"] == per_seed and h["seeds"] == [0, 1]
        # Paired with A* + DWA on the trials both reached, recomputed from the raw times.
        base = bases[h["world"]]["time"]["times"]
        times = [next(o for o in r["held_out"] if o["summary"]["world"] == h["world"])["time"]["times"] for r in runs]
        common = [(x[i], base[i]) for x in times for i in range(6) if x[i] is not None and base[i] is not None]
        if common:
            p = h["paired_time"]
            assert abs(p["value"] - sum(a for a, _ in common) / sum(b for _, b in common)) < 1e-9
            assert p["low"] <= p["value"] <= p["high"]
        else:
            assert h["paired_time"] is None
    # A* + DWA with no map too, on the same trials (the same optimal times), and on the
    # training world's pairs.
    mapless = {b["summary"]["world"]: b for b in report["held_out_mapless"]}
    assert list(mapless) == ["gen:barn", "corridor"]
    for world, b in mapless.items():
        assert b["summary"]["trials"] == 6 and b["time"]["optimal_time"] == bases[world]["time"]["optimal_time"]
    assert [b["world"] for b in report["mapless_baselines"]] == ["gen:mix"]
    table = (out / "table2.md").read_text()
    assert "| `corridor` | A* + DWA, no map (classical: lidar hits so far) |" in table
    assert "## Held-out worlds" in table and "| `gen:barn` | A* + DWA (classical) |" in table
    assert "BARN score" in table and "T / OT" in table and "| DDQN+PER `no_time_term` |" in table
    assert (out / "trajectories_corridor.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (out / "trajectories_gen_mix.png").exists()


def test_the_baseline_runs_on_a_generated_family_without_a_route_source(tmp_path):
    out = tmp_path / "b.json"
    done = subprocess.run([binary("learner"), "baseline", "--world", "gen:rooms", "--trials", "4", "--seed", "3",
                           "--output", str(out)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads(out.read_text())["summary"]
    assert summary["trials"] == 4 and summary["world"] == "gen:rooms"


def test_the_mapless_baseline_reaches_its_goals_knowing_only_what_the_lidar_hit(tmp_path):
    def baseline(*extra):
        out = tmp_path / f"b{len(extra)}.json"
        done = subprocess.run([binary("learner"), "baseline", "--world", "paper", "--trials", "5", "--seed", "3",
                               "--record-paths", "5", "--output", str(out), *extra],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        return json.loads(out.read_text())
    known, unknown = baseline(), baseline("--mapless")
    assert known["summary"]["success_rate"] == 100.0
    assert unknown["summary"]["success_rate"] == 100.0
    assert [t["seed"] for t in known["trials"]] == [t["seed"] for t in unknown["trials"]]
    # Planning on the hits alone, it drives other paths than with the map.
    paths = [(a["path"], b["path"]) for a, b in zip(known["trials"], unknown["trials"])]
    assert any(a != b for a, b in paths)


def test_eval_takes_a_generated_family_and_plans_each_trials_route_on_its_map(tmp_path):
    # The committed lidar-only policy trained on `paper` with its route on the world file
    # (`route.source: world`); a family has a new world every trial, so `eval` plans on each
    # one's map, as the experiment does.
    policy = ROOT / "results/mapless-paper/ddqn_per_mapless"

    def evaluate(name, *params):
        out = tmp_path / f"{name}.json"
        done = subprocess.run([binary("learner"), "eval", "--checkpoint", str(policy), "--world", "gen:rooms",
                               "--trials", "4", "--seed", "3", "--output", str(out),
                               *(["--ros-args", *[a for p in params for a in ("-p", p)]] if params else [])],
                              capture_output=True, text=True, timeout=300)
        return done, out

    done, out = evaluate("auto")
    assert done.returncode == 0, done.stderr[-2000:]
    auto = json.loads(out.read_text())
    assert auto["summary"]["trials"] == 4 and auto["summary"]["world"] == "gen:rooms"
    done, out = evaluate("map", "route.source:=map")
    assert done.returncode == 0, done.stderr[-2000:]
    assert [t["outcome"] for t in json.loads(out.read_text())["trials"]] == [t["outcome"] for t in auto["trials"]]
    # Asked for the world file, it says why it cannot.
    done, _ = evaluate("file", "route.source:=world")
    assert done.returncode != 0 and "route.source" in done.stderr, done.stderr[-2000:]


DYNAMIC = """
name: dyn
profile: tuned
worlds: [gen:mix:movers=2]
methods: [ddqn_per]
seeds: 1
eval_trials: 12
eval_seed: 11
held_out: [paper, paper:movers=8]
conditions:
  - name: noisy
    imperfect: {lidar_dropout: 0.1, command_latency: 1}
jobs: 1
trajectories: 0
train:
  episodes: 6
  threads: 1
  envs: 2
  learning_starts: 100
  eval_every: 6
  eval_trials: 2
  reward: {max_steps: 60}
  route: {source: map}
"""


def test_held_out_worlds_with_movers_and_conditions_count_mover_collisions(tmp_path):
    """Movers and imperfect sensors in the held-out table: a row per world and condition, for
    the runs and for A* + DWA, with the collisions that were a mover's counted apart."""
    config = tmp_path / "dyn.yaml"
    config.write_text(DYNAMIC)
    out = tmp_path / "results"
    done = run(config, out)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((out / "results.json").read_text())
    cases = [("paper", ""), ("paper", "noisy"), ("paper:movers=8", ""), ("paper:movers=8", "noisy")]
    bases = [(b["summary"]["world"], b.get("condition", "")) for b in report["held_out_baselines"]]
    assert bases == cases
    (r,) = report["runs"]
    assert [(h["summary"]["world"], h.get("condition", "")) for h in r["held_out"]] == cases
    for b in report["held_out_baselines"] + r["held_out"]:
        assert 0 <= b["mover_collisions"] <= b["summary"]["collisions"]
        if b["summary"]["world"] == "paper":
            assert b["mover_collisions"] == 0, "no movers, no mover collisions"
    by = {(b["summary"]["world"], b.get("condition", "")): b for b in report["held_out_baselines"]}
    # Eight movers in the paper room: A* + DWA, which sees them only on the scan, is hit.
    assert by[("paper:movers=8", "")]["mover_collisions"] > 0
    # The condition is what the robot had: the same pairs, other outcomes.
    assert by[("paper", "noisy")]["time"]["times"] != by[("paper", "")]["time"]["times"]
    table = (out / "table2.md").read_text()
    assert "| `paper:movers=8` (noisy) | A* + DWA (classical) |" in table
    assert "collisions (with movers)" in table
    rows = {(h["world"], h["condition"]) for h in report["held_out"]}
    assert rows == set(cases)


def test_a_bad_condition_is_named(tmp_path):
    config = tmp_path / "bad.yaml"
    config.write_text(DYNAMIC.replace("lidar_dropout: 0.1", "lidar_dropout: 3"))
    done = run(config, tmp_path / "out")
    assert done.returncode != 0 and "conditions[0].imperfect.lidar_dropout" in done.stderr, done.stderr[-2000:]


CROWDS = """
name: crowds-tiny
profile: tuned
worlds: [gen:mix:movers=2:agents=2]
methods: [ddqn_per]
seeds: 1
eval_trials: 8
eval_seed: 13
held_out: [paper:movers=8, paper:agents=4]
baseline_tracked: true
baseline_oracle: true
oracle_budget: 50000
jobs: 1
trajectories: 0
train:
  episodes: 6
  threads: 1
  envs: 2
  learning_starts: 100
  eval_every: 6
  eval_trials: 2
  reward: {max_steps: 160}
  route: {source: map}
"""


def test_the_oracle_and_the_tracked_rival_stand_beside_the_learned_rows(tmp_path):
    """Issue 41's rows: A* + DWA, tracked and the oracle on the held-out trials of path
    movers and of agents; every row's share of the oracle's success with its failures split
    by the oracle's verdict; the learned row's failed trials with the verdict on each."""
    config = tmp_path / "crowds.yaml"
    config.write_text(CROWDS)
    out = tmp_path / "results"
    done = run(config, out)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((out / "results.json").read_text())
    worlds = ["paper:movers=8", "paper:agents=4"]
    for key in ("held_out_baselines", "held_out_tracked", "held_out_oracle"):
        assert [b["summary"]["world"] for b in report[key]] == worlds, key
    (run_,) = report["runs"]
    for o in report["held_out_oracle"]:
        assert len(o["oracle"]) == 8 and len(o["outcomes"]) == 8
        learned = next(h for h in run_["held_out"] if h["summary"]["world"] == o["summary"]["world"])
        assert len(learned["outcomes"]) == 8
        # Among movers the metrics people report are there, for every row.
        for row in [o, learned]:
            assert row["summary"]["mean_min_mover_gap"] is not None
            assert 0 <= row["summary"]["mean_discomfort"] <= 1
    ceiling = {(c["world"], c["label"]): c for c in report["ceiling"]}
    for world in worlds:
        oracle = next(c for (w, label), c in ceiling.items() if w == world and label.startswith("oracle"))
        assert oracle["share"]["value"] == 100.0 or oracle["success"] == 0
        learned = ceiling[(world, "DDQN+PER")]
        failures = learned["avoidable"] + learned["unavoidable"] + learned["unknown"]
        assert failures == 8 - round(learned["success"] * 8 / 100)
    # Eight path movers in the paper room beat A* + DWA that does not predict more often
    # than they beat the oracle.
    by = {o["summary"]["world"]: o["summary"]["success_rate"] for o in report["held_out_oracle"]}
    plain = {b["summary"]["world"]: b["summary"]["success_rate"] for b in report["held_out_baselines"]}
    assert by["paper:movers=8"] > plain["paper:movers=8"]
    table = (out / "table2.md").read_text()
    assert "| `paper:movers=8` | A* + DWA, tracked" in table
    assert "## Against the ceiling" in table and "discomfort %" in table
    failed = [t for t in report["failed_trials"] if t["world"] == "paper:movers=8"]
    assert failed, "an 8-mover room and a barely trained policy: it fails some trial"
    assert "failed trials" in (out / "failed_trials.md").read_text().lower()
