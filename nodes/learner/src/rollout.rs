//! One episode: observe, act, step, judge, until goal, collision or timeout.

use pernav_msgs::geometry_msgs::Point;

use crate::{
    env::{ActionTable, Observation, ObservationConfig, Outcome, StepJudge},
    optim::OptimError,
    replay::Transition,
    transport::{Sensed, Transport, TransportError},
};

/// Everything an episode needs besides the policy.
pub struct EpisodeSpec<'a> {
    pub observation: &'a ObservationConfig,
    pub actions: &'a ActionTable,
    pub judge: &'a StepJudge,
    /// Keep the robot's positions and the goal in the result (for drawing trajectories).
    pub record_path: bool,
}

/// How an episode went.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeResult {
    pub outcome: Option<Outcome>,
    pub steps: u32,
    #[serde(rename = "return")]
    pub episode_return: f64,
    /// Sim seconds from start to end.
    pub time: f64,
    /// Metres driven (from odometry).
    pub path_length: f64,
    /// Positions `[x, y]` in the odom frame, start first (when the spec asks for them).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub path: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<[f64; 2]>,
}

fn observe(
    sensed: &Sensed,
    goal: Point,
    config: &ObservationConfig,
) -> Result<Observation, TransportError> {
    Observation::new(&sensed.scan, &sensed.odom, goal, config)
        .map_err(|e| TransportError::Silent(e.to_string()))
}

/// Why an episode stopped short.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The driver's learning step failed.
    #[error("learning step: {0}")]
    Learn(#[from] OptimError),
}

/// Picks actions and sees what they did: a learning agent, or a frozen policy.
pub trait Driver {
    fn act(&mut self, features: &[f32]) -> i64;
    /// # Errors
    /// A learning driver's gradient step failed.
    fn observe(&mut self, transition: Transition) -> Result<(), OptimError>;
}

/// Runs one episode with `driver` choosing actions and seeing each transition. It starts
/// with a reset to the episode of `episode_seed`, or from `start` (an episode another node
/// began, which the learner follows).
///
/// # Errors
/// The transport failed mid-episode, or the driver's learning step did.
pub fn run_episode(
    transport: &mut dyn Transport,
    spec: &EpisodeSpec,
    episode_seed: u64,
    start: Option<(Sensed, Point)>,
    driver: &mut dyn Driver,
) -> Result<EpisodeResult, RolloutError> {
    let (sensed, goal) = match start {
        Some(start) => start,
        None => transport.reset(episode_seed)?,
    };
    let mut observation = observe(&sensed, goal, spec.observation)?;
    let mut position = sensed.odom.pose.pose.position;
    let started = sensed.odom.header.stamp.to_nanos();
    let mut result = EpisodeResult {
        goal: Some([goal.x, goal.y]),
        ..EpisodeResult::default()
    };
    if spec.record_path {
        result.path.push([position.x, position.y]);
    }
    loop {
        let action = driver.act(&observation.features);
        let sensed = transport.step(&spec.actions.twist(action))?;
        let next = observe(&sensed, goal, spec.observation)?;
        result.steps += 1;
        let (reward, outcome) = spec.judge.judge(&observation, &next, result.steps);
        result.episode_return += reward;
        let p = sensed.odom.pose.pose.position;
        result.path_length += (p.x - position.x).hypot(p.y - position.y);
        position = p;
        if spec.record_path {
            result.path.push([p.x, p.y]);
        }
        driver.observe(Transition {
            observation: std::mem::take(&mut observation.features),
            action,
            reward: reward as f32,
            next_observation: next.features.clone(),
            terminal: outcome.is_terminal(),
        })?;
        observation = next;
        if outcome.is_done() {
            result.outcome = Some(outcome);
            // Sim time from the stamps: in realtime a step is not exactly one period.
            result.time = (sensed.odom.header.stamp.to_nanos() - started) as f64 * 1e-9;
            return Ok(result);
        }
    }
}
