//! Where a training step's time goes, per network size: one gradient step (batch 64), the
//! batched forward pass that picks 16 environments' actions, and environment steps per
//! second from 16 in-process simulators on `paper` acting alone, learning in turn
//! (`replay_ratio` 0.25, one thread of control) and learning beside acting
//! (`parallel_updates`). The tuned profile otherwise; one libtorch thread per thread.
//!
//!   cargo bench -p learner --bench throughput            # 20,000 environment steps a row
//!   cargo bench -p learner --bench throughput -- 50000   # a longer budget

use std::time::Instant;

use learner::{
    agent::Agent,
    config::{Profile, TrainConfig},
    replay::Batch,
    train::Trainer,
};
use rand::SeedableRng;

/// Networks measured: (hidden width, hidden layers).
const NETWORKS: [(i64, u32); 6] = [(64, 2), (64, 3), (128, 2), (256, 2), (512, 2), (512, 3)];

fn main() {
    let steps: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20_000);
    tch::set_num_threads(1);
    println!(
        "| network | update (ms) | forward, 16 rows (ms) | acting only (steps/s) | forward's share | learning in turn (steps/s) | learning beside (steps/s) | beside / in turn | beside / acting |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (hidden, depth) in NETWORKS {
        let config = config(hidden, depth, steps);
        let (update, forward) = unit_costs(&config);
        let acting = rate(&config, Mode::Acting);
        let in_turn = rate(&config, Mode::InTurn);
        let beside = rate(&config, Mode::Beside);
        // The forward pass runs once per lockstep turn of 16 environment steps.
        let share = forward * 1e-3 * acting / 16.0;
        println!(
            "| {depth} × {hidden} | {update:.3} | {forward:.3} | {acting:.0} | {:.0} % | {in_turn:.0} | {beside:.0} | {:.2}× | {:.2} |",
            share * 100.0,
            beside / in_turn,
            beside / acting
        );
    }
}

fn config(hidden: i64, depth: u32, steps: u64) -> TrainConfig {
    let mut c = TrainConfig::profile(Profile::Tuned);
    c.agent.hidden = hidden;
    c.agent.depth = depth;
    c.envs = 16;
    c.steps = steps;
    c.episodes = 0;
    c.threads = 1;
    c.eval_every = 0;
    c.checkpoint_every = 0;
    c
}

/// Milliseconds of one gradient step on a batch of 64, and of one forward pass over 16
/// observations, the median of many.
fn unit_costs(c: &TrainConfig) -> (f64, f64) {
    let (dim, n) = (c.observation.dim(), c.actions.len());
    let mut agent = Agent::new(c.agent.clone(), dim, n, tch::Device::Cpu, 1).expect("agent");
    let row =
        |k: usize| -> Vec<f32> { (0..dim).map(|i| ((i * 7 + k) % 13) as f32 / 13.0).collect() };
    let mut batch = Batch::default();
    for k in 0..64 {
        batch.indices.push(k);
        batch.observations.extend(row(k));
        batch.next_observations.extend(row(k + 1));
        batch.actions.push((k % n) as i64);
        batch.rewards.push(0.1);
        batch.terminals.push(if k % 9 == 0 { 1.0 } else { 0.0 });
        batch.steps.push(3.0);
        batch.weights.push(1.0);
    }
    let median = |mut f: Box<dyn FnMut()>| {
        let mut times: Vec<f64> = (0..200)
            .map(|_| {
                let t = Instant::now();
                f();
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        times[times.len() / 2]
    };
    let update = median(Box::new(|| {
        agent.train(&batch).expect("train");
    }));
    let agent = Agent::new(c.agent.clone(), dim, n, tch::Device::Cpu, 1).expect("agent");
    let observations: Vec<f32> = (0..16).flat_map(row).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let forward = median(Box::new(move || {
        agent.act_batch(&observations, 0.0, &mut rng);
    }));
    (update, forward)
}

enum Mode {
    Acting,
    InTurn,
    Beside,
}

fn rate(c: &TrainConfig, mode: Mode) -> f64 {
    let mut c = c.clone();
    match mode {
        Mode::Acting => {
            // Greedy but for ε 0.05, so nearly every step needs the forward pass.
            c.learning_starts = u64::MAX;
            c.epsilon_start = 0.05;
            c.epsilon_end = 0.05;
        }
        Mode::InTurn => {}
        Mode::Beside => c.parallel_updates = true,
    }
    let dir = std::env::temp_dir().join(format!("pernav-bench-throughput-{}", std::process::id()));
    let mut trainer = Trainer::new(c.clone()).expect("trainer");
    let mut sims = c.inproc_envs().expect("paper world");
    let started = Instant::now();
    trainer.train(&mut sims, &dir, |_| {}).expect("training");
    let seconds = started.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    trainer.env_steps as f64 / seconds
}
