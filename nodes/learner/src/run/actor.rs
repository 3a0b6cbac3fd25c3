//! An Ape-X actor (Horgan et al. 2018): drives its robots with a fixed ε of its own and the
//! newest weights the learner published, computes each transition's initial priority
//! |δ| with that copy of the network, and sends them in batches. It never trains.

use std::sync::atomic::{AtomicBool, Ordering};

use pernav_msgs::std_msgs::Header;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::env::shield::Surroundings;

use crate::{
    agent::Agent,
    config::TrainConfig,
    env::{Outcome, StepJudge},
    optim::OptimError,
    replay::{Batch, Transition},
    rollout::{EpisodeSpec, RolloutError, Running},
    run::lockstep::{Lockstep, Steps},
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

/// The actor's turns of the loop: episodes from its own stream, its own ε, transitions
/// kept for the next batch; an episode whose step fails is given up (its transitions so
/// far were real), one that cannot start is drawn again.
struct Acting<'a> {
    agent: Agent,
    config: &'a TrainConfig,
    name: String,
    epsilon: f64,
    stream: u64,
    rng: ChaCha8Rng,
    next_episode: u64,
    pending: Vec<Transition>,
    /// (return, steps, outcome) of episodes finished since the last batch.
    finished: Vec<(f32, u32, u8)>,
    steps_since: u32,
    env_steps: u64,
}

impl<T: Transport> Steps<T> for Acting<'_> {
    type Tag = ();
    type Error = ActorError;

    fn start(
        &mut self,
        env: &mut T,
        spec: &EpisodeSpec,
    ) -> Result<Option<(Running, ())>, ActorError> {
        loop {
            let seed = episode_seed(self.stream, self.next_episode);
            self.next_episode += 1;
            match Running::start(env, spec, 0, seed, None) {
                Ok(r) => return Ok(Some((r, ()))),
                Err(TransportError::EpisodeChanged(changed)) => {
                    let r = Running::start(env, spec, 0, seed, Some(*changed))?;
                    return Ok(Some((r, ())));
                }
                Err(e @ (TransportError::Restarted | TransportError::Interrupted(_))) => {
                    tracing::warn!(actor = %self.name, "{e}; starting another episode");
                }
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn act(&mut self, features: &[f32], memory: &mut [f32], around: &[Surroundings]) -> Vec<i64> {
        let allowed = self.config.shield_masks(true, around.iter().copied());
        self.agent.act_batch_within(
            features,
            memory,
            self.epsilon,
            &mut self.rng,
            allowed.as_deref(),
        )
    }

    fn transition(&mut self, t: Transition) -> Result<(), OptimError> {
        if t.is_finite() {
            self.pending.push(t);
        }
        Ok(())
    }

    fn stepped(&mut self) {
        self.env_steps += 1;
        self.steps_since += 1;
    }

    fn failed(
        &mut self,
        _: &mut T,
        _: &EpisodeSpec,
        _: Running,
        _: (),
        error: RolloutError,
    ) -> Result<Option<(Running, ())>, ActorError> {
        match error {
            RolloutError::Transport(
                e @ (TransportError::Restarted
                | TransportError::Interrupted(_)
                | TransportError::EpisodeChanged(_)),
            ) => {
                tracing::warn!(actor = %self.name, "{e}; starting another episode");
                Ok(None)
            }
            e => Err(e.into()),
        }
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
    if config.agent.recurrent {
        return Err(ActorError::Setup(
            "parameter `agent.recurrent`: Ape-X actors send transitions, not sequences; \
             train a recurrent agent with `learner train`"
                .into(),
        ));
    }
    let obs_dim = config.observation.dim();
    let mut agent = Agent::new(
        config.agent.clone(),
        obs_dim,
        config.actions.len(),
        crate::q_network::default_device(),
        config.seed.wrapping_add(u64::from(index)),
    )
    .map_err(|e| ActorError::Setup(format!("building the network: {e}")))?;
    config.set_acting(&mut agent).map_err(ActorError::Setup)?;
    let name = format!("actor_{index}");
    let epsilon = config.apex.epsilon(index);
    // Every actor its own episode stream, apart from the learner's validation stream.
    let stream = config.seed ^ (u64::from(index) + 1).wrapping_mul(0xa076_1d64_78bd_642f);
    let rng = ChaCha8Rng::seed_from_u64(stream);
    tracing::info!(actor = %name, epsilon, robots = envs.len(), "actor starting");

    let judge = StepJudge {
        config: config.reward.clone(),
    };
    let planner = crate::run::planner::RoutePlanner::new(config)
        .map_err(|e| ActorError::Rollout(RolloutError::Map(e)))?;
    let movers_map = config.movers_map(envs);
    let spec = EpisodeSpec {
        observation: &config.observation,
        actions: &config.actions,
        judge: &judge,
        record_path: false,
        n_step: config.agent.n_step,
        gamma: config.agent.gamma,
        planner: &planner,
        memory: 0,
        sequences: None,
        tracker: config.tracks_movers().then_some(&config.tracker),
        static_world: movers_map.as_ref(),
    };
    let mut stats = ActorStats::default();
    let mut lockstep = Lockstep::new(envs.len());
    let mut acting = Acting {
        agent,
        config,
        name: name.clone(),
        epsilon,
        stream,
        rng,
        next_episode: 0,
        pending: vec![],
        finished: vec![],
        steps_since: 0,
        env_steps: 0,
    };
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
    while !stop.load(Ordering::Relaxed) && (max_steps == 0 || acting.env_steps < max_steps) {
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
                .and_then(|p| acting.agent.load_parameters(&p))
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
        for ended in lockstep.step(&mut acting, envs, &spec)? {
            acting.finished.push((
                ended.result.episode_return as f32,
                ended.result.steps,
                outcome_code(ended.result.outcome),
            ));
            stats.episodes += 1;
        }
        stats.env_steps = acting.env_steps;
        let Acting {
            agent,
            pending,
            finished,
            steps_since,
            ..
        } = &mut acting;
        if pending.len() >= config.apex.batch as usize {
            let p = priorities(agent, pending);
            let pairs: Vec<(Transition, f32)> = pending.drain(..).zip(p).collect();
            let mut batch = apex::pack(&pairs, obs_dim);
            batch.header = Header {
                stamp: apex::wall_now(),
                frame_id: String::new(),
            };
            batch.actor = name.clone();
            batch.weights_version = stats.weights_version;
            batch.env_steps = std::mem::take(steps_since);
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
