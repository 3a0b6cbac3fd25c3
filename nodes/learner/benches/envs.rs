//! Environment steps per second with learning against the number of in-process
//! environments stepped together (`envs`): the tuned profile on `paper`, one libtorch
//! thread, the same budget for every N, a gradient step per 4 environment steps.
//!
//!   cargo bench -p learner --bench envs            # N = 1, 2, 4, 8, 16; 20,000 steps each
//!   cargo bench -p learner --bench envs -- 50000   # a longer budget

use std::time::Instant;

use learner::{
    config::{Profile, TrainConfig},
    train::Trainer,
};

fn main() {
    let steps: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20_000);
    // With learning (a gradient step per 4 environment steps), then acting alone (no
    // gradient steps: simulation, scans and the batched forward pass).
    for learning in [true, false] {
        table(steps, learning);
    }
}

fn table(steps: u64, learning: bool) {
    println!(
        "\n{}\n\n| envs | env steps | updates | seconds | env steps/s | vs envs = 1 |",
        if learning {
            "with learning (replay ratio 0.25)"
        } else {
            "acting only (no gradient steps)"
        }
    );
    println!("|---|---|---|---|---|---|");
    let mut base = None;
    for envs in [1u32, 2, 4, 8, 16] {
        let mut config = TrainConfig::profile(Profile::Tuned);
        config.envs = envs;
        config.steps = steps;
        config.episodes = 0;
        config.threads = 1;
        config.eval_every = 0;
        config.checkpoint_every = 0;
        if !learning {
            // Greedy but for ε 0.05, so nearly every step needs the forward pass.
            config.learning_starts = u64::MAX;
            config.epsilon_start = 0.05;
            config.epsilon_end = 0.05;
        }
        let dir =
            std::env::temp_dir().join(format!("pernav-bench-envs-{}-{envs}", std::process::id()));
        let mut trainer = Trainer::new(config.clone()).expect("trainer");
        let mut sims = config.inproc_envs().expect("paper world");
        let started = Instant::now();
        trainer.train(&mut sims, &dir, |_| {}).expect("training");
        let seconds = started.elapsed().as_secs_f64();
        let _ = std::fs::remove_dir_all(&dir);
        let rate = trainer.env_steps as f64 / seconds;
        let base = *base.get_or_insert(rate);
        println!(
            "| {envs} | {} | {} | {seconds:.1} | {rate:.0} | {:.2}× |",
            trainer.env_steps,
            trainer.agent.updates,
            rate / base
        );
    }
}
