//! An Ape-X actor (Horgan et al. 2018): drives its robots with a fixed ε of its own and the
//! newest weights the learner published, computes each transition's initial priority
//! |δ| with that copy of the network, and sends them in batches. It never trains.

use std::sync::atomic::{AtomicBool, Ordering};

use pernav_msgs::std_msgs::Header;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{
    agent::Agent,
    config::TrainConfig,
    env::{Outcome, StepJudge},
    replay::{Batch, Transition},
    rollout::{EpisodeSpec, RolloutError, Running},
    transport::{
        Transport, TransportError,
        apex::{self, ActorLink},
        episode_seed,
    },
};

/// What an actor did, for its last log line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ActorStats {
    pub env_steps: u64,
    pub episodes: u64,
    pub batches: u64,
    /// Weights versions loaded.
    pub weights_loaded: u64,
    pub weights_version: u32,
    /// Time spent waiting for the learner to catch up (flow control).
    pub paused: std::time::Duration,
}

/// Why an actor stopped.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    #[error(transparent)]
    Rollout(#[from] RolloutError),
    #[error("{0}")]
    Setup(String),
}

impl From<TransportError> for ActorError {
    fn from(e: TransportError) -> Self {
        ActorError::Rollout(RolloutError::Transport(e))
    }
}

/// Priorities for `transitions` under the actor's copy of θ, θ⁻: |δ| per row.
fn priorities(agent: &Agent, transitions: &[Transition]) -> Vec<f32> {
    let mut batch = Batch::default();
    for t in transitions {
        batch.indices.push(0);
        batch.observations.extend_from_slice(&t.observation);
        batch.actions.push(t.action);
        batch.rewards.push(t.reward);
        batch
            .next_observations
            .extend_from_slice(&t.next_observation);
        batch.terminals.push(if t.terminal { 1.0 } else { 0.0 });
        batch.steps.push(t.steps as f32);
        batch.weights.push(1.0);
    }
    agent.td_errors(&batch).iter().map(|d| d.abs()).collect()
}

fn outcome_code(outcome: Option<Outcome>) -> u8 {
    match outcome {
        Some(Outcome::Goal) => 0,
        Some(Outcome::Collision) => 1,
        _ => 2,
    }
}

/// Runs actor `index` on `envs` until `stop` is set or `max_steps` environment steps
/// (0: no limit) are done.
///
/// # Errors
/// The network cannot be built, or a transport failed for good.
pub fn run_actor<T: Transport>(
    config: &TrainConfig,
    index: u32,
    envs: &mut [T],
    link: &ActorLink,
    stop: &AtomicBool,
    max_steps: u64,
) -> Result<ActorStats, ActorError> {
    let obs_dim = config.observation.dim();
    let mut agent = Agent::new(
        config.agent.clone(),
        obs_dim,
        config.actions.len(),
        crate::q_network::default_device(),
        config.seed.wrapping_add(u64::from(index)),
    )
    .map_err(|e| ActorError::Setup(format!("building the network: {e}")))?;
    let name = format!("actor_{index}");
    let epsilon = config.apex.epsilon(index);
    // Every actor its own episode stream, apart from the learner's validation stream.
    let stream = config.seed ^ (u64::from(index) + 1).wrapping_mul(0xa076_1d64_78bd_642f);
    let mut rng = ChaCha8Rng::seed_from_u64(stream);
    tracing::info!(actor = %name, epsilon, robots = envs.len(), "actor starting");

    let judge = StepJudge {
        config: config.reward.clone(),
    };
    let planner = crate::run::planner::RoutePlanner::new(config)
        .map_err(|e| ActorError::Rollout(RolloutError::Map(e)))?;
    let spec = EpisodeSpec {
        observation: &config.observation,
        actions: &config.actions,
        judge: &judge,
        record_path: false,
        n_step: config.agent.n_step,
        gamma: config.agent.gamma,
        planner: &planner,
    };
    let mut stats = ActorStats::default();
    let mut slots: Vec<Option<Running>> = envs.iter().map(|_| None).collect();
    let mut next_episode = 0u64;
    let mut pending: Vec<Transition> = vec![];
    let mut finished: Vec<(f32, u32, u8)> = vec![];
    let mut steps_since = 0u32;
    let mut features = vec![];
    let mut warned_no_learner = false;
    // The publisher of the weights in use.
    let mut learner: Option<String> = None;
    let mut backlog = 0u64;
    let max_backlog = config.apex.max_backlog;
    // A learner already running: start from its current weights, not from the older ones
    // its history may send first. None: act with our own until some arrive.
    let mut first = link.current_weights(
        std::time::Duration::from_secs(2),
        std::time::Duration::from_millis(300),
    );
    while !stop.load(Ordering::Relaxed) && (max_steps == 0 || stats.env_steps < max_steps) {
        // Flow control: while the learner owes too many gradient steps, wait for weights
        // that say it caught up (at most 2 s: it may be gone, and the next one will want data).
        let paused = std::time::Instant::now();
        let mut newest = first.take().or_else(|| link.newest_weights());
        while max_backlog > 0
            && newest.as_ref().map_or(backlog, |(w, _)| w.backlog) > max_backlog
            && paused.elapsed() < std::time::Duration::from_secs(2)
            && !stop.load(Ordering::Relaxed)
        {
            std::thread::sleep(std::time::Duration::from_millis(5));
            if let Some(w) = link.newest_weights() {
                newest = Some(w);
            }
        }
        stats.paused += paused.elapsed();
        if let Some((w, publisher)) = newest {
            backlog = w.backlog;
            match apex::weights_parameters(&w)
                .map_err(|e| e.to_string())
                .and_then(|p| agent.load_parameters(&p))
            {
                Ok(()) => {
                    if stats.weights_loaded == 0 {
                        tracing::info!(actor = %name, version = w.version, "first weights from the learner");
                    } else if learner.as_ref() != Some(&publisher) {
                        tracing::info!(actor = %name, version = w.version, "weights from another learner (restarted?); following it");
                    }
                    learner = Some(publisher);
                    stats.weights_loaded += 1;
                    stats.weights_version = w.version;
                }
                Err(e) => tracing::warn!(actor = %name, "weights refused: {e}"),
            }
        }
        for (slot, env) in slots.iter_mut().zip(envs.iter_mut()) {
            while slot.is_none() {
                let seed = episode_seed(stream, next_episode);
                next_episode += 1;
                match Running::start(env, &spec, 0, seed, None) {
                    Ok(r) => *slot = Some(r),
                    Err(TransportError::EpisodeChanged(changed)) => {
                        *slot = Some(Running::start(env, &spec, 0, seed, Some(*changed))?);
                    }
                    Err(e @ (TransportError::Restarted | TransportError::Interrupted(_))) => {
                        tracing::warn!(actor = %name, "{e}; starting another episode");
                    }
                    Err(e) => return Err(e.into()),
                }
            }
        }
        features.clear();
        for running in slots.iter().flatten() {
            features.extend_from_slice(running.features());
        }
        let allowed = config.shield_masks(true, slots.iter().flatten().map(|r| &r.sensed().scan));
        let mut actions = agent
            .act_batch_within(&features, epsilon, &mut rng, allowed.as_deref())
            .into_iter();
        let sent: Vec<Result<(), RolloutError>> = slots
            .iter_mut()
            .zip(envs.iter_mut())
            .map(|(slot, env)| match slot.as_mut() {
                Some(running) => running.send(env, &spec, actions.next().unwrap_or_default()),
                None => Ok(()),
            })
            .collect();
        for ((slot, env), sent) in slots.iter_mut().zip(envs.iter_mut()).zip(sent) {
            let Some(running) = slot.as_mut() else {
                continue;
            };
            let mut emit = |t: Transition| {
                if t.is_finite() {
                    pending.push(t);
                }
                Ok(())
            };
            match sent.and_then(|()| running.finish(env, &spec, &mut emit)) {
                Ok(done) => {
                    stats.env_steps += 1;
                    steps_since += 1;
                    if let Some(result) = done {
                        finished.push((
                            result.episode_return as f32,
                            result.steps,
                            outcome_code(result.outcome),
                        ));
                        stats.episodes += 1;
                        *slot = None;
                    }
                }
                Err(RolloutError::Transport(
                    e @ (TransportError::Restarted
                    | TransportError::Interrupted(_)
                    | TransportError::EpisodeChanged(_)),
                )) => {
                    // Its transitions so far were real; the episode is given up.
                    tracing::warn!(actor = %name, "{e}; starting another episode");
                    *slot = None;
                }
                Err(e) => return Err(e.into()),
            }
        }
        if pending.len() >= config.apex.batch as usize {
            let p = priorities(&agent, &pending);
            let pairs: Vec<(Transition, f32)> = pending.drain(..).zip(p).collect();
            let mut batch = apex::pack(&pairs, obs_dim);
            batch.header = Header {
                stamp: apex::wall_now(),
                frame_id: String::new(),
            };
            batch.actor = name.clone();
            batch.weights_version = stats.weights_version;
            batch.env_steps = std::mem::take(&mut steps_since);
            for (ret, steps, outcome) in finished.drain(..) {
                batch.episode_returns.push(ret);
                batch.episode_steps.push(steps);
                batch.episode_outcomes.push(outcome);
            }
            // Warn once each time the learner goes missing.
            let present = link.learner_present();
            if !present && !warned_no_learner {
                tracing::warn!(actor = %name, "no learner reads the transitions yet; sending anyway");
            }
            warned_no_learner = !present;
            link.publish(batch)?;
            stats.batches += 1;
        }
    }
    tracing::info!(
        actor = %name,
        env_steps = stats.env_steps,
        episodes = stats.episodes,
        batches = stats.batches,
        weights_version = stats.weights_version,
        paused_s = stats.paused.as_secs_f64(),
        "actor done"
    );
    Ok(stats)
}
