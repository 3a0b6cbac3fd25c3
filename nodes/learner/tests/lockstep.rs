//! The lockstep loop as training and evaluation run it (fill the free slots, one batched
//! forward pass, every command out, then every answer in), pinned by a record made before
//! its three copies (training, evaluation, the Ape-X actor) became one stepper: the same
//! fixed-seed run must give the same bytes. Learning never starts in it, so the record does
//! not rest on libtorch's float rounding on one CPU: the actions are ε-draws and greedy
//! picks of an untrained network, and everything else is the project's own f64 code.
//!
//! `PERNAV_WRITE_FIXTURES=1 cargo test -p learner --test lockstep` writes the record anew.

use std::path::{Path, PathBuf};

use learner::{
    checkpoint,
    config::{Profile, TrainConfig},
    eval,
    train::Trainer,
};
use pernav_node::Parameters;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/lockstep")
}

/// Generated worlds (a new one each episode), the route from the map, three environments,
/// validation twice mid-run (which restarts the episodes in flight).
fn config() -> TrainConfig {
    let mut params = Parameters::new();
    for (k, v) in [
        ("world", "gen:mix"),
        ("seed", "11"),
        ("route.source", "map"),
        ("envs", "3"),
        ("episodes", "24"),
        ("steps", "0"),
        ("eval_every", "8"),
        ("eval_trials", "3"),
        ("learning_starts", "1000000"),
        ("reward.max_steps", "80"),
        ("threads", "1"),
        // The network the record was made with (the tuned default until issue 43).
        ("agent.hidden", "512"),
        ("agent.depth", "2"),
    ] {
        params.set_override(k, v).unwrap();
    }
    TrainConfig::from_params(Profile::Tuned, &params).unwrap()
}

/// What the run left: metrics.csv, validation.csv without its wall-time column, and the
/// evaluation's trials as JSON.
fn run() -> [(String, String); 3] {
    let config = config();
    let dir = std::env::temp_dir().join(format!("pernav-lockstep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut envs = config.inproc_envs().unwrap();
    let mut trainer = Trainer::new(config.clone()).unwrap();
    trainer.train(&mut envs, &dir, |_| {}).unwrap();
    drop(trainer);
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let validation: String = std::fs::read_to_string(dir.join("validation.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(head, _)| head).to_string() + "\n")
        .collect();
    let (agent, eval_config) =
        checkpoint::load_agent(&dir.join("checkpoint"), tch::Device::Cpu).unwrap();
    let mut four = eval_config.inproc_envs().unwrap();
    four.push(eval_config.inproc().unwrap());
    let (_, trials) = eval::evaluate(&agent, &eval_config, &mut four, 10, 5, 2, |_| {}).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    [
        ("metrics.csv".into(), metrics),
        ("validation.csv".into(), validation),
        (
            "eval.json".into(),
            serde_json::to_string_pretty(&trials).unwrap() + "\n",
        ),
    ]
}

#[test]
fn a_fixed_seed_run_gives_the_recorded_bytes() {
    let outputs = run();
    if std::env::var_os("PERNAV_WRITE_FIXTURES").is_some() {
        std::fs::create_dir_all(fixtures()).unwrap();
        for (name, text) in &outputs {
            std::fs::write(fixtures().join(name), text).unwrap();
        }
        return;
    }
    for (name, text) in &outputs {
        let recorded = std::fs::read_to_string(fixtures().join(name))
            .unwrap_or_else(|e| panic!("{name}: {e} (PERNAV_WRITE_FIXTURES=1 writes it)"));
        assert!(text.lines().count() > 3, "{name} has rows");
        if *text != recorded {
            let first = text
                .lines()
                .zip(recorded.lines())
                .position(|(a, b)| a != b)
                .unwrap_or(text.lines().count().min(recorded.lines().count()));
            panic!(
                "{name} differs from the record at line {}:\n  now:      {:?}\n  recorded: {:?}",
                first + 1,
                text.lines().nth(first),
                recorded.lines().nth(first)
            );
        }
    }
}
