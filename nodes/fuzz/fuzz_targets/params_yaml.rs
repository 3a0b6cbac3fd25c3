#![no_main]
//! Arbitrary text as a parameter file for both nodes: merged the way `--params` merges it,
//! then deserialized and validated into the learner's and sim_stub's configs.
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use pernav_node::Parameters;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut learner = Parameters::new();
    if learner.merge_str(text, Path::new("fuzz.yaml"), "/learner").is_ok() {
        for profile in [learner::config::Profile::Tuned, learner::config::Profile::Paper] {
            let _ = learner::config::TrainConfig::from_params(profile, &learner);
        }
    }
    let mut sim = Parameters::new();
    if sim.merge_str(text, Path::new("fuzz.yaml"), "/sim_stub").is_ok()
        && let Ok(config) = sim.deserialize::<sim_stub::config::SimConfig>()
    {
        let _ = config.validate();
    }
});
