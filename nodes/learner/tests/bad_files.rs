//! The bounded, in-suite versions of the `nodes/fuzz` targets: parameter files, world files
//! and checkpoints, mutated from the project's own valid ones, never panic the code that
//! reads them. Each either is refused with an error or yields something usable.

use std::path::{Path, PathBuf};

use learner::{
    checkpoint,
    config::{Profile, TrainConfig},
    train::{Trainer, restore_replay},
};
use pernav_node::Parameters;
use proptest::prelude::*;
use rand::SeedableRng;
use serde_json::Value;
use sim_stub::{Simulator, World, WorldSpec};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap()
}

/// Text edits a fuzzer would make: bytes replaced, cut or duplicated, and YAML-significant
/// characters or extreme numbers dropped in.
fn mutated(base: String) -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        Just(String::new()),
        Just(": ".to_string()),
        Just("\n  ".to_string()),
        Just("[".to_string()),
        Just("{".to_string()),
        Just("-1e308".to_string()),
        Just(".nan".to_string()),
        Just("1e9".to_string()),
        Just("0".to_string()),
        Just("a.b.c".to_string()),
        "[ -~]{0,8}",
    ];
    let len = base.len();
    prop::collection::vec((0..len.max(1), 0..8usize, piece), 1..6).prop_map(move |edits| {
        let mut s = base.clone().into_bytes();
        for (at, cut, piece) in edits {
            let at = at.min(s.len());
            let end = (at + cut).min(s.len());
            s.splice(at..end, piece.into_bytes());
        }
        String::from_utf8_lossy(&s).into_owned()
    })
}

fn params_case(text: &str) {
    let mut p = Parameters::new();
    if p.merge_str(text, Path::new("t.yaml"), "/learner").is_ok() {
        let _ = TrainConfig::from_params(Profile::Tuned, &p);
    }
}

fn world_case(text: &str) {
    let Ok(spec) = WorldSpec::from_yaml(text, "t.yaml") else {
        return;
    };
    let Ok(world) = World::new(spec) else {
        return;
    };
    if let Ok(mut sim) = Simulator::new(world, 3, 50.0) {
        let _ = sim.step(0.25);
        let _ = sim.scan();
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_parameter_files_never_panic(text in mutated(read("params/learner_main.yaml"))) {
        params_case(&text);
    }

    #[test]
    fn mutated_experiment_files_never_panic(
        text in mutated(read("params/experiments/table2.yaml"))
    ) {
        params_case(&text);
    }

    #[test]
    fn random_text_as_parameters_never_panics(text in "[ -~\n]{0,200}") {
        params_case(&text);
    }
}

proptest! {
    // World building grids the map: fewer, costlier cases.
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn mutated_world_files_never_panic(text in mutated(read("params/worlds/paper.yaml"))) {
        world_case(&text);
    }

    #[test]
    fn mutated_small_worlds_never_panic(text in mutated(read("params/worlds/corridor.yaml"))) {
        world_case(&text);
    }
}

/// A real checkpoint with its replay buffer: the corridor trained for a few episodes.
fn checkpoint_json() -> Value {
    let mut params = Parameters::new();
    params
        .merge_file(&root().join("params/learner_corridor.yaml"), "/learner")
        .unwrap();
    for (k, v) in [
        ("steps", "400"),
        ("envs", "1"),
        ("buffer_size", "128"),
        ("batch_size", "8"),
        ("learning_starts", "50"),
        ("checkpoint_replay", "true"),
        ("checkpoint_every", "2"),
    ] {
        params.set_override(k, v).unwrap();
    }
    let config = TrainConfig::from_params(Profile::Tuned, &params).unwrap();
    static RUN: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let run = RUN.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("pernav-bad-files-{}-{run}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut trainer = Trainer::new(config.clone()).unwrap();
    let mut envs = config.inproc_envs().unwrap();
    trainer.train(&mut envs, &dir, |_| {}).unwrap();
    let text = std::fs::read(dir.join("checkpoint/state.json")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    serde_json::from_slice(&text).unwrap()
}

/// Every number in a JSON tree, by JSON pointer.
fn number_paths(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Number(_) => out.push(at),
        Value::Array(a) => {
            // A sample of long arrays is enough: their entries are checked alike.
            for (i, x) in a.iter().enumerate().filter(|(i, _)| i % 17 == 0 || *i < 3) {
                number_paths(x, format!("{at}/{i}"), out);
            }
        }
        Value::Object(m) => {
            for (k, x) in m {
                number_paths(x, format!("{at}/{k}"), out);
            }
        }
        _ => {}
    }
}

fn checkpoint_case(v: &Value) {
    let bytes = serde_json::to_vec(v).unwrap();
    let Ok(ckpt) = checkpoint::parse_state(&bytes, "state.json".into()) else {
        return;
    };
    let Some(state) = ckpt.replay else {
        return;
    };
    let Ok(mut replay) = restore_replay(state, &ckpt.config) else {
        return;
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    if !replay.is_empty() {
        let batch = replay.sample(replay.len().min(8), 0.5, &mut rng);
        let n_actions = ckpt.config.actions.len() as i64;
        assert!(batch.actions.iter().all(|a| (0..n_actions).contains(a)));
        assert!(batch.rewards.iter().all(|r| r.is_finite()));
    }
}

#[test]
fn checkpoints_with_hostile_numbers_are_refused_or_usable() {
    let base = checkpoint_json();
    assert!(
        base["replay"].is_object(),
        "the seed checkpoint holds its replay buffer"
    );
    checkpoint_case(&base);
    let mut paths = vec![];
    number_paths(&base, String::new(), &mut paths);
    let values = [
        -1.0,
        0.0,
        1e308,
        -1e308,
        9_007_199_254_740_993.0,
        0.5,
        1e6,
        24.0,
        25.0,
    ];
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(512));
    runner
        .run(
            &prop::collection::vec((0..paths.len(), 0..values.len()), 1..4),
            |edits| {
                let mut v = base.clone();
                for (p, x) in edits {
                    *v.pointer_mut(&paths[p]).unwrap() = serde_json::json!(values[x]);
                }
                checkpoint_case(&v);
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn a_checkpoint_whose_replay_holds_bad_values_names_the_replay() {
    let base = checkpoint_json();
    for (pointer, value) in [
        ("/replay/storage/actions/0", serde_json::json!(99)),
        ("/replay/storage/rewards/0", serde_json::json!(1e308)),
        ("/replay/priorities/0/0", serde_json::json!(-1.0)),
        ("/replay/storage/len", serde_json::json!(100000)),
    ] {
        let mut v = base.clone();
        *v.pointer_mut(pointer).unwrap() = value;
        let ckpt = checkpoint::parse_state(&serde_json::to_vec(&v).unwrap(), "s.json".into());
        let refused = match ckpt {
            Err(_) => true,
            Ok(c) => restore_replay(c.replay.unwrap(), &c.config).is_err(),
        };
        assert!(
            refused,
            "{pointer} := {v:?} was accepted",
            v = v.pointer(pointer)
        );
    }
}
