#![no_main]
//! Arbitrary bytes as a checkpoint's `state.json`: parsed and validated as `--resume` and
//! `--checkpoint` do, then its replay buffer restored, sampled and pushed to, as a resumed
//! run would first do with it.
use libfuzzer_sys::fuzz_target;
use rand::SeedableRng;

fuzz_target!(|data: &[u8]| {
    let Ok(ckpt) = learner::checkpoint::parse_state(data, "state.json".into()) else {
        return;
    };
    let Some(state) = ckpt.replay else {
        return;
    };
    let Ok(mut replay) = learner::train::restore_replay(state, &ckpt.config) else {
        return;
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    if !replay.is_empty() {
        let _ = replay.sample(replay.len().min(4), 0.5, &mut rng);
    }
    let dim = ckpt.config.observation.dim();
    replay.push(learner::replay::Transition {
        observation: vec![0.0; dim],
        action: 0,
        reward: 0.0,
        next_observation: vec![0.0; dim],
        terminal: false,
        steps: 1,
        demonstration: false,
    });
});
