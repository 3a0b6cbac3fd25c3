//! Episodes: observe, act, step, judge, until goal, collision or timeout — on one
//! environment or on N at once ([`Rollout`]), emitting one- or n-step transitions.

use std::collections::VecDeque;

use pernav_msgs::geometry_msgs::Point;

use crate::{
    env::{
        ActionTable, History, Observation, ObservationConfig, Outcome, ScanMemory, StepJudge,
        Trail, shield::Surroundings, tracker::Watch,
    },
    optim::OptimError,
    replay::{Sequence, Transition},
    transport::{Sensed, Transport, TransportError},
};

/// Everything an episode needs besides the policy.
#[derive(Clone, Copy)]
pub struct EpisodeSpec<'a> {
    pub observation: &'a ObservationConfig,
    pub actions: &'a ActionTable,
    pub judge: &'a StepJudge,
    /// Keep the robot's positions and the goal in the result (for drawing trajectories).
    pub record_path: bool,
    /// n of n-step returns (1: one-step transitions) and the γ that discounts them.
    pub n_step: u32,
    pub gamma: f64,
    /// Plans the route of geodesic progress and the waypoint feature (on the world file,
    /// `/map` or `/plan`; none when neither is used).
    pub planner: &'a super::planner::RoutePlanner,
    /// Width of the state a recurrent policy carries through an episode (0: none).
    pub memory: usize,
    /// A recurrent learner's sequences: cut the episode into them instead of emitting
    /// transitions.
    pub sequences: Option<SequenceShape>,
    /// Track movers on every scan with these settings (`shield.movers`,
    /// `observation.tracks`; `None`: nothing tracks them).
    pub tracker: Option<&'a crate::env::tracker::TrackerConfig>,
    /// The static map the tracker tells movers from walls by, where the transport runs no
    /// simulator of its own (the world file); in-process, the simulator's world serves.
    pub static_world: Option<&'a sim_stub::World>,
}

impl<'a> EpisodeSpec<'a> {
    /// Episodes with one-step transitions and no recurrent state, judged as the policies'
    /// are: what a planner (A* + DWA, the oracle) or a Gym agent drives, over `actions`.
    pub fn one_step(
        config: &'a crate::config::TrainConfig,
        actions: &'a ActionTable,
        judge: &'a StepJudge,
        planner: &'a super::planner::RoutePlanner,
        record_path: bool,
    ) -> Self {
        Self {
            observation: &config.observation,
            actions,
            judge,
            record_path,
            n_step: 1,
            gamma: config.agent.gamma,
            planner,
            memory: 0,
            sequences: None,
            tracker: None,
            static_world: None,
        }
    }
}

/// Updates `watch` with a new scan, on the simulator's world in-process or else `spec`'s.
fn watch_movers(
    watch: &mut Watch,
    transport: &dyn Transport,
    spec: &EpisodeSpec,
    sensed: &Sensed,
) -> Result<(), TransportError> {
    let world = transport
        .simulator()
        .map(sim_stub::Simulator::world)
        .or(spec.static_world)
        .ok_or_else(|| {
            TransportError::Route(
                "`shield.movers` and `observation.tracks` tell movers from walls by the \
                 world's static map, and neither the transport nor the world file gives one"
                    .into(),
            )
        })?;
    watch.see(&sensed.scan, &sensed.odom, world);
    Ok(())
}

/// How a recurrent learner cuts an episode (R2D2): sequences start every `unroll` steps;
/// each has up to `burn_in` steps before its start, `unroll` trained steps, and n more
/// for the targets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SequenceShape {
    pub burn_in: usize,
    pub unroll: usize,
}

/// One step of an episode as a sequence keeps it.
struct Traced {
    features: Vec<f32>,
    action: i64,
    reward: f32,
    /// The policy's state before it saw `features`.
    state: Vec<f32>,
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
    /// At the end: the robot's forward and angular speed (from odometry) and the smallest
    /// scan range, for failure reports.
    #[serde(default)]
    pub final_speed: [f64; 2],
    #[serde(default)]
    pub final_min_range: f64,
    /// Where the robot ended (odom frame).
    #[serde(default)]
    pub final_position: [f64; 2],
    /// Each mover's position at each recorded position of `path` (worlds with movers, when
    /// the path is kept), for drawing their tracks.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub movers: Vec<Vec<[f64; 2]>>,
    /// Among movers (in-process, from the simulator's truth): the smallest gap between the
    /// robot's disc and any mover after a step, metres, and the share of steps that ended
    /// within [`DISCOMFORT`] of one (CrowdNav's discomfort).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_mover_gap: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discomfort: Option<f64>,
    /// Steps that ended within [`DISCOMFORT`] of a mover so far.
    #[serde(skip)]
    pub close_steps: u32,
}

/// A robot closer than this to a mover (disc to surface) is uncomfortably close, metres:
/// CrowdNav's threshold.
pub const DISCOMFORT: f64 = 0.2;

fn observe(
    sensed: &Sensed,
    goal: Point,
    config: &ObservationConfig,
    route: Option<&super::planner::Planned>,
    trail: Option<&mut Trail>,
    scan_memory: Option<&mut ScanMemory>,
    watch: Option<&Watch>,
) -> Result<Observation, TransportError> {
    let mut observation = Observation::with_map(
        &sensed.scan,
        &sensed.odom,
        goal,
        config,
        route.map(|p| &p.route),
    )
    .map_err(|e| TransportError::Silent(e.to_string()))?;
    if let Some(trail) = trail {
        let features = trail.observe(&sensed.odom, config);
        observation.features.extend(features);
    }
    if let Some(memory) = scan_memory {
        let features = memory.observe(&sensed.scan, &sensed.odom, config);
        observation.features.extend(features);
    }
    if config.tracks > 0 {
        let tracks = watch.map_or(&[][..], Watch::around);
        observation.features.extend(config.track_features(tracks));
    }
    Ok(observation)
}

/// Why an episode stopped short.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The driver's learning step failed.
    #[error("learning step: {0}")]
    Learn(#[from] OptimError),
    /// The map the observation or reward needs cannot be loaded.
    #[error("{0}")]
    Map(String),
}

/// Picks actions and sees what they did: a learning agent, or a frozen policy.
pub trait Driver {
    fn act(&mut self, features: &[f32]) -> i64;
    /// # Errors
    /// A learning driver's gradient step failed.
    fn observe(&mut self, transition: Transition) -> Result<(), OptimError>;
}

/// One episode in flight.
pub struct Running {
    /// Which episode of the run this is (its seed's index).
    pub index: u32,
    pub seed: u64,
    goal: Point,
    /// The route to this goal (geodesic progress, the waypoint).
    route: Option<super::planner::Planned>,
    observation: Observation,
    /// The latest scan and odometry (classical baselines steer on them).
    sensed: Sensed,
    position: Point,
    started: i64,
    result: EpisodeResult,
    /// (s, a, r) not yet long enough for an n-step transition, oldest first.
    pending: VecDeque<(Vec<f32>, i64, f64)>,
    /// The action sent and not yet answered.
    sent: Option<i64>,
    /// The last action sent in this episode.
    last_sent: Option<i64>,
    /// Whether the spec it started with keeps the driven path.
    record_path: bool,
    /// The stacked observations and actions (`observation.history` > 1).
    history: Option<History>,
    /// Where the robot has been this episode (`observation.trail` > 0).
    trail: Option<Trail>,
    /// What its lidar has hit this episode (`observation.scan_memory` > 0).
    scan_memory: Option<ScanMemory>,
    /// The movers tracked on its scans (`shield.movers`, `observation.tracks`).
    watch: Option<Watch>,
    /// A recurrent policy's state before the current observation, and the one before
    /// the observation the last action was chosen on.
    memory: Vec<f32>,
    memory_before: Vec<f32>,
    /// A recurrent learner's steps so far, the next sequence to cut, and the cut ones.
    trace: Vec<Traced>,
    next_sequence: usize,
    ready: Vec<Sequence>,
}

pub use crate::env::history::scaled_action;

impl Running {
    /// Starts from a reset to the episode of `seed`, or from `start` (an episode another
    /// node began, which the learner follows).
    ///
    /// # Errors
    /// The transport failed, or its first observation is unusable.
    pub fn start(
        transport: &mut dyn Transport,
        spec: &EpisodeSpec,
        index: u32,
        seed: u64,
        start: Option<(Sensed, Point)>,
    ) -> Result<Self, TransportError> {
        let (sensed, goal) = match start {
            Some(start) => start,
            None => transport.reset(seed)?,
        };
        let position = sensed.odom.pose.pose.position;
        let route = spec.planner.plan(transport, position, goal)?;
        // The reward's revisit term counts on the trail even where the policy does not see it.
        let keeps_trail = spec.observation.trail > 0 || spec.judge.config.revisit != 0.0;
        let mut trail = keeps_trail.then(Trail::default);
        let mut scan_memory = (spec.observation.scan_memory > 0).then(ScanMemory::default);
        let mut watch = spec.tracker.map(|c| Watch::new(c.clone()));
        if let Some(watch) = &mut watch {
            watch_movers(watch, transport, spec, &sensed)?;
        }
        let mut observation = observe(
            &sensed,
            goal,
            spec.observation,
            route.as_ref(),
            trail.as_mut(),
            scan_memory.as_mut(),
            watch.as_ref(),
        )?;
        let history = (spec.observation.history > 1).then(|| {
            let h = History::start(spec.observation.history, &observation.features);
            observation.features = h.features();
            h
        });
        let mut result = EpisodeResult {
            goal: Some([goal.x, goal.y]),
            ..EpisodeResult::default()
        };
        if spec.record_path {
            result.path.push([position.x, position.y]);
            let movers = transport.movers();
            if !movers.is_empty() {
                result.movers.push(movers);
            }
        }
        Ok(Self {
            index,
            seed,
            goal,
            route,
            observation,
            position,
            started: sensed.odom.header.stamp.to_nanos(),
            sensed,
            result,
            pending: VecDeque::new(),
            sent: None,
            last_sent: None,
            record_path: spec.record_path,
            history,
            trail,
            scan_memory,
            watch,
            memory: vec![0.0; spec.memory],
            memory_before: vec![0.0; spec.memory],
            trace: Vec::new(),
            next_sequence: 0,
            ready: Vec::new(),
        })
    }

    /// A recurrent policy's state before the current observation (empty: none).
    pub fn memory(&self) -> &[f32] {
        &self.memory
    }

    /// The state after the current observation: the policy moved on.
    pub fn set_memory(&mut self, next: &[f32]) {
        if next.len() == self.memory.len() {
            std::mem::swap(&mut self.memory_before, &mut self.memory);
            self.memory.copy_from_slice(next);
        }
    }

    /// The sequences cut since the last call (a recurrent learner's experience).
    pub fn take_sequences(&mut self) -> Vec<Sequence> {
        std::mem::take(&mut self.ready)
    }

    /// Cuts every sequence whose steps are all in (or, at the end, every one left).
    fn cut(&mut self, shape: SequenceShape, n_step: usize, ended: Option<bool>) {
        let taken = self.trace.len();
        let unroll = shape.unroll.max(1);
        loop {
            let start = self.next_sequence * unroll;
            let full = start + unroll + n_step;
            if start >= taken || (ended.is_none() && taken < full) {
                return;
            }
            let end = full.min(taken);
            let first = start - shape.burn_in.min(start);
            let steps = &self.trace[first..end];
            let mut observations: Vec<f32> = steps
                .iter()
                .flat_map(|s| s.features.iter().copied())
                .collect();
            match self.trace.get(end) {
                Some(next) => observations.extend_from_slice(&next.features),
                None => observations.extend_from_slice(&self.observation.features),
            }
            self.ready.push(Sequence {
                observations,
                actions: steps.iter().map(|s| s.action).collect(),
                rewards: steps.iter().map(|s| s.reward).collect(),
                start_state: steps[0].state.clone(),
                burn_in: (start - first) as u32,
                trained: unroll.min(taken - start) as u32,
                terminal: ended == Some(true) && end == taken,
            });
            self.next_sequence += 1;
        }
    }

    /// The network input of the current state.
    pub fn features(&self) -> &[f32] {
        &self.observation.features
    }

    /// The current scan and odometry.
    pub fn sensed(&self) -> &Sensed {
        &self.sensed
    }

    /// What the shield judges the next action against: the scan, the last command sent
    /// and the movers tracked (if any).
    pub fn surroundings(&self) -> Surroundings<'_> {
        Surroundings {
            scan: &self.sensed.scan,
            last: self.last_sent,
            tracks: self.watch.as_ref().map_or(&[], Watch::around),
        }
    }

    pub fn goal(&self) -> Point {
        self.goal
    }

    /// Applies `action`, judges the step and hands finished transitions to `emit`; returns
    /// the result when the episode ended.
    ///
    /// # Errors
    /// The transport failed or gave an unusable observation, or `emit` failed.
    pub fn step(
        &mut self,
        transport: &mut dyn Transport,
        spec: &EpisodeSpec,
        action: i64,
        emit: &mut dyn FnMut(Transition) -> Result<(), OptimError>,
    ) -> Result<Option<EpisodeResult>, RolloutError> {
        self.send(transport, spec, action)?;
        self.finish(transport, spec, emit)
    }

    /// Sends `action`; [`Running::finish`] completes the step. N environments send first
    /// and finish after, so their round trips overlap.
    ///
    /// # Errors
    /// The transport could not send.
    pub fn send(
        &mut self,
        transport: &mut dyn Transport,
        spec: &EpisodeSpec,
        action: i64,
    ) -> Result<(), RolloutError> {
        transport.send(&spec.actions.twist(action))?;
        self.sent = Some(action);
        self.last_sent = Some(action);
        Ok(())
    }

    /// The last action sent in this episode (`None` before the first).
    pub fn last_sent(&self) -> Option<i64> {
        self.last_sent
    }

    /// Receives what the sent action did, judges the step and hands finished transitions
    /// to `emit`; returns the result when the episode ended.
    ///
    /// # Errors
    /// Nothing was sent, the transport failed or gave an unusable observation, or `emit`
    /// failed.
    pub fn finish(
        &mut self,
        transport: &mut dyn Transport,
        spec: &EpisodeSpec,
        emit: &mut dyn FnMut(Transition) -> Result<(), OptimError>,
    ) -> Result<Option<EpisodeResult>, RolloutError> {
        let action = self
            .sent
            .take()
            .ok_or_else(|| TransportError::Silent("finish without an action sent".into()))?;
        let sensed = transport.receive()?;
        if let Some(watch) = &mut self.watch {
            watch_movers(watch, transport, spec, &sensed)?;
        }
        if let Some(planned) = &mut self.route {
            let p = sensed.odom.pose.pose.position;
            spec.planner.refresh(transport, planned, p, self.goal)?;
        }
        let mut next = observe(
            &sensed,
            self.goal,
            spec.observation,
            self.route.as_ref(),
            self.trail.as_mut(),
            self.scan_memory.as_mut(),
            self.watch.as_ref(),
        )?;
        if let Some(h) = &mut self.history {
            h.push(
                scaled_action(spec.actions, spec.observation, action),
                &next.features,
            );
            next.features = h.features();
        }
        let result = &mut self.result;
        result.steps += 1;
        let (mut reward, outcome) = spec.judge.judge(&self.observation, &next, result.steps);
        let turn = spec.judge.config.turn;
        if turn != 0.0 && !outcome.is_terminal() {
            let sharpest = spec.actions.max_angular();
            if sharpest > 0.0 {
                reward += turn * (spec.actions.twist(action).angular.z / sharpest).powi(2);
            }
        }
        if let (Some(trail), Outcome::Running | Outcome::Timeout) = (&self.trail, outcome) {
            let revisit = spec.judge.config.revisit;
            if revisit != 0.0 {
                reward += revisit * trail.revisited(spec.observation.trail_radius);
            }
        }
        result.episode_return += reward;
        let p = sensed.odom.pose.pose.position;
        result.path_length += (p.x - self.position.x).hypot(p.y - self.position.y);
        self.position = p;
        if let Some(sim) = transport.simulator()
            && !sim.movers().is_empty()
        {
            let at = sim.pose();
            let gap = sim.movers().distance_to([at.x, at.y]) - sim.world().spec.robot.radius;
            result.min_mover_gap = Some(result.min_mover_gap.map_or(gap, |g| g.min(gap)));
            result.close_steps += u32::from(gap < DISCOMFORT);
            result.discomfort = Some(f64::from(result.close_steps) / f64::from(result.steps));
        }
        if self.record_path {
            result.path.push([p.x, p.y]);
            let movers = transport.movers();
            if !movers.is_empty() {
                result.movers.push(movers);
            }
        }
        let observation = std::mem::replace(&mut self.observation, next);
        let n = spec.n_step.max(1) as usize;
        if let Some(shape) = spec.sequences {
            self.trace.push(Traced {
                features: observation.features,
                action,
                reward: reward as f32,
                state: self.memory_before.clone(),
            });
            let ended = outcome.is_done().then(|| outcome.is_terminal());
            self.cut(shape, n, ended);
        } else {
            self.pending
                .push_back((observation.features, action, reward));
        }
        if outcome.is_done() {
            // Every pending state gets the rest of the episode as its return; only a real
            // end (goal, collision) stops the bootstrap, a timeout still bootstraps from s_T.
            while !self.pending.is_empty() {
                emit(self.n_step_transition(spec.gamma, outcome.is_terminal()))?;
            }
            let twist = &sensed.odom.twist.twist;
            let result = &mut self.result;
            result.final_speed = [twist.linear.x, twist.angular.z];
            result.final_min_range = self.observation.min_range;
            result.final_position = [p.x, p.y];
            result.outcome = Some(outcome);
            // Sim time from the stamps: in realtime a step is not exactly one period.
            result.time = (sensed.odom.header.stamp.to_nanos() - self.started) as f64 * 1e-9;
            self.sensed = sensed;
            return Ok(Some(std::mem::take(&mut self.result)));
        }
        self.sensed = sensed;
        if self.pending.len() == n {
            emit(self.n_step_transition(spec.gamma, false))?;
        }
        Ok(None)
    }

    /// Pops the oldest pending (s, a): R = Σ_k γᵏ r_k over what is pending, next state the
    /// current one, k steps for the bootstrap's γᵏ.
    fn n_step_transition(&mut self, gamma: f64, terminal: bool) -> Transition {
        let steps = self.pending.len() as u32;
        let reward = self
            .pending
            .iter()
            .rev()
            .fold(0.0, |acc, (_, _, r)| r + gamma * acc);
        let (observation, action, _) = self.pending.pop_front().unwrap_or_default();
        Transition {
            observation,
            action,
            reward: reward as f32,
            next_observation: self.observation.features.clone(),
            terminal,
            steps,
            demonstration: false,
        }
    }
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
    let mut running = Running::start(transport, spec, 0, episode_seed, start)?;
    loop {
        let action = driver.act(running.features());
        let mut emit = |t: Transition| driver.observe(t);
        if let Some(result) = running.step(transport, spec, action, &mut emit)? {
            return Ok(result);
        }
    }
}
