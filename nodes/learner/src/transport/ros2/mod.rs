//! The ROS 2 transport: `/cmd_vel` out, `/scan` + `/odom` in, episodes started through
//! `/sim_stub/reset_episode` or, against Gazebo, a std_srvs/Empty reset with the goal from
//! a parameter or `/goal_pose`.
//!
//! - `lockstep`: waits for the scan stamped after its command (reliable QoS: one lost scan
//!   would stall the loop) and re-sends on timeout rather than hang.
//! - `realtime`: holds each command for one control period of wall time, then takes the
//!   newest scan and odometry, which must be newer than the last step's and stamped close
//!   together; stale data is never used: the learner stops the robot, waits and warns, and
//!   the interrupted episode runs again.
//!
//! A silent or restarted simulator makes it wait and warn, never learn from stale data.

mod endpoints;
mod sensing;
mod stepping;

use std::time::{Duration, Instant};

use pernav_msgs::{
    geometry_msgs::{Point, PoseStamped, Twist},
    nav_msgs::Odometry,
    pernav_msgs::ResetEpisodeRequest,
    sensor_msgs::LaserScan,
    std_srvs::EmptyRequest,
};
use pernav_node::NameResolver;

pub use crate::config::ros2::{ResetKind, Ros2Config, StepMode};
use crate::transport::{Sensed, Transport, TransportError, create, sim_tick::SimTicker};
pub(super) use endpoints::Participant;
use endpoints::{Endpoints, Resetter};
use stepping::nanos;

/// What a pernav reset reply says of the new episode.
pub(super) struct Reply {
    start: Point,
    goal: Point,
    /// Its map comes after the reply (a new world).
    new_map: bool,
    /// The sim time one command advances (0: the simulator did not say, or runs free).
    control_period: f64,
}

/// Which odometry shows the new episode's start.
type StartTest = Box<dyn Fn(&Odometry) -> bool>;

/// One robot over ROS 2.
pub struct Ros2 {
    // Drop order: this robot's entities, then (with the last robot) the shared participant.
    io: Endpoints,
    shared: std::rc::Rc<Participant>,
    config: Ros2Config,
    /// The command sent and not yet answered, with when it went (lockstep re-sends it).
    pending: Option<(Twist, Instant)>,
    /// Stamp of the last observation handed out (nanoseconds of sim time).
    last_stamp: i64,
    /// Whether a lockstep answer came sooner in sim time than one control period (the
    /// simulator's own period shorter than ours) has been said.
    warned_short_step: bool,
    /// Realtime: stamp of the last scan handed out.
    last_scan_stamp: i64,
    /// Sim time per command, to tell a re-sent command's extra step from a stale scan.
    control_period: f64,
    /// Realtime: when the current command's period ends.
    next_tick: Instant,
    /// Realtime: the newest samples seen (kept across steps; the readers only hold new ones).
    newest_scan: Option<LaserScan>,
    newest_odom: Option<Odometry>,
    /// Command-to-observation latency, microseconds, reported when the transport closes (a
    /// fixed-size histogram: a long run must not grow a list of every step).
    latencies: hdrhistogram::Histogram<u64>,
    /// What arrives on `/scan` and `/odom` passes this first (drops counted and logged).
    guard: std::cell::RefCell<super::guard::InputGuard>,
    /// The current episode's goal; a different one on `goal_pose`, stamped after our
    /// reset, means another node started an episode.
    goal: Point,
    /// Sim time of our latest reset; goals stamped at or before it are stale (the
    /// transient-local sample of an earlier episode, or our own reset's).
    reset_stamp: i64,
    /// `std_srvs` resets: the newest goal on `goal_pose`, and episodes started so far.
    latest_goal: Option<Point>,
    episodes: usize,
    /// The odometry's frame (what the route's map or plan is placed relative to).
    odom_frame: String,
    /// The simulator said this episode is in a new world (pernav's reset reply): only a
    /// map stamped at or after the episode's start is its map.
    map_each_episode: bool,
    /// Whether TF placed the scan's frame in the base frame (`None`: not looked up yet),
    /// said once when it changes.
    mount_seen: Option<bool>,
    /// Whether the missing transform to `global_frame` has been said.
    warned_no_global: bool,
    /// `use_sim_time`: the newest `/clock`, nanoseconds, and the control rate in it.
    sim_now: Option<i64>,
    sim_tick: SimTicker,
}

impl Drop for Ros2 {
    fn drop(&mut self) {
        // Never leave a robot driving on the last command. (In lockstep a command is a
        // step request, and the simulator holds still between them anyway.)
        if self.config.mode == StepMode::Realtime {
            let _ = self.io.cmd.publish(Twist::default());
        }
        self.guard.get_mut().drops.flush();
        let h = &self.latencies;
        if h.is_empty() {
            return;
        }
        let pct = |q: f64| Duration::from_micros(h.value_at_quantile(q));
        tracing::info!(steps = h.len(), p50 = ?pct(0.5), p99 = ?pct(0.99), "command-to-scan latency over ROS 2");
    }
}

impl Ros2 {
    /// Connects on `domain` with the learner's names (remaps and namespace applied): one
    /// robot, whatever `config.robots` says.
    ///
    /// `min_beams`: the fewest beams a usable scan has (the observation's sectors).
    ///
    /// # Errors
    /// DDS entities cannot be created or a name is invalid.
    pub fn new(
        domain: u16,
        names: &NameResolver,
        config: Ros2Config,
        control_period: f64,
        min_beams: usize,
        route: crate::env::RouteSource,
    ) -> Result<Self, TransportError> {
        let config = Ros2Config {
            robots: 1,
            ..config
        };
        let mut fleet = Self::fleet(domain, names, config, control_period, min_beams, route)?;
        Ok(fleet.remove(0))
    }

    /// `config.robots` robots on one participant: robot i's names under `/robot_i` when
    /// there are several. Step them with [`Transport::send`] to all, then
    /// [`Transport::receive`] from all, so their round trips overlap.
    ///
    /// # Errors
    /// DDS entities cannot be created or a name is invalid.
    pub fn fleet(
        domain: u16,
        names: &NameResolver,
        config: Ros2Config,
        control_period: f64,
        min_beams: usize,
        route: crate::env::RouteSource,
    ) -> Result<Vec<Self>, TransportError> {
        let mut participant = Participant::new(domain, names)?;
        let mut robots = vec![];
        for i in 0..config.robots.max(1) {
            let names = match config.first_robot {
                None if config.robots <= 1 => names.clone(),
                first => names
                    .under(&format!("/robot_{}", first.unwrap_or(0) + i))
                    .map_err(create("robot prefix"))?,
            };
            robots.push(Endpoints::new(
                &mut participant.node,
                &names,
                &config,
                route,
            )?);
        }
        let shared = std::rc::Rc::new(participant);
        Ok(robots
            .into_iter()
            .map(|io| Self {
                io,
                shared: shared.clone(),
                config: config.clone(),
                pending: None,
                last_stamp: i64::MIN,
                warned_short_step: false,
                last_scan_stamp: i64::MIN,
                control_period,
                next_tick: Instant::now(),
                newest_scan: None,
                newest_odom: None,
                // 1 µs to 1 h at 3 significant digits: a few tens of kB, whatever the run length.
                latencies: hdrhistogram::Histogram::new_with_bounds(1, 3_600_000_000, 3)
                    .expect("valid histogram bounds"),
                guard: std::cell::RefCell::new(super::guard::InputGuard::new(min_beams)),
                goal: Point::default(),
                reset_stamp: i64::MIN,
                latest_goal: None,
                episodes: 0,
                odom_frame: "odom".into(),
                map_each_episode: false,
                mount_seen: None,
                warned_no_global: false,
                sim_now: None,
                sim_tick: SimTicker::new(Duration::from_secs_f64(control_period)),
            })
            .collect())
    }

    /// Calls the reset service until it answers, warning while the simulator is away.
    /// Returns the episode's start position and goal when the service gives them.
    ///
    /// The reply also says whether the episode is in a new world, whose map comes after it.
    pub(super) fn call_reset(&self, episode_seed: u64) -> Result<Option<Reply>, TransportError> {
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        loop {
            let reply = self.shared.runtime.block_on(async {
                tokio::time::timeout(warn_every, async {
                    match &self.io.reset {
                        Resetter::Episode(client) => {
                            client.wait_for_service(&self.shared.node).await;
                            // Our period goes with the request: a lockstep simulator
                            // steps that much sim time per command from now on.
                            let request = ResetEpisodeRequest {
                                random: true,
                                use_seed: true,
                                seed: episode_seed,
                                control_period: self.control_period,
                                ..Default::default()
                            };
                            client.async_call_service(request).await.map(Some)
                        }
                        Resetter::Empty(client) => {
                            client.wait_for_service(&self.shared.node).await;
                            client
                                .async_call_service(EmptyRequest::default())
                                .await
                                .map(|_| None)
                        }
                    }
                })
                .await
            });
            match reply {
                Ok(Ok(Some(response))) => {
                    if !response.success {
                        return Err(TransportError::Reset(response.message));
                    }
                    let (p, g) = (response.start.position, response.goal);
                    if ![p.x, p.y, g.x, g.y].iter().all(|v| v.is_finite()) {
                        return Err(TransportError::Reset(format!(
                            "{} answered a non-finite start or goal",
                            self.io.reset_service
                        )));
                    }
                    return Ok(Some(Reply {
                        start: response.start.position,
                        goal: response.goal,
                        new_map: response.new_map,
                        control_period: response.control_period,
                    }));
                }
                Ok(Ok(None)) => return Ok(None),
                Ok(Err(e)) => tracing::warn!("reset call failed ({e:?}); retrying"),
                Err(_) => {
                    tracing::warn!(service = %self.io.reset_service, "simulator not answering; waiting")
                }
            }
        }
    }

    /// The goals that arrived since the last call, non-finite ones dropped; the newest is
    /// kept as `latest_goal`.
    pub(super) fn take_goals(&mut self) -> Vec<PoseStamped> {
        let mut goals = vec![];
        while let Ok(Some((g, _))) = self.io.goals.take() {
            let p = g.pose.position;
            if p.x.is_finite() && p.y.is_finite() {
                self.latest_goal = Some(p);
                goals.push(g);
            }
        }
        goals
    }

    /// The goal of a `std_srvs` episode: the next of `goals`, else the newest `/goal_pose`
    /// (waiting for one, with a warning now and then).
    pub(super) fn next_goal(&mut self) -> Point {
        if !self.config.goals.is_empty() {
            let [x, y] = self.config.goals[self.episodes % self.config.goals.len()];
            return Point { x, y, z: 0.0 };
        }
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        let mut warned = Instant::now();
        loop {
            self.take_goals();
            if let Some(goal) = self.latest_goal {
                return goal;
            }
            if warned.elapsed() > warn_every {
                tracing::warn!("waiting for a goal on goal_pose (or set ros2.goals)");
                warned = Instant::now();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Another node's new episode: a goal on `goal_pose` stamped after our reset (only with
    /// `reset_episode`; with `std_srvs` the goal is ours to choose).
    pub(super) fn check_goal(&mut self, s: Sensed) -> Result<Sensed, TransportError> {
        let mut changed = None;
        for g in self.take_goals() {
            let p = g.pose.position;
            if self.config.reset == ResetKind::ResetEpisode
                && nanos(g.header.stamp) > self.reset_stamp
                && ((p.x - self.goal.x).abs() > 1e-6 || (p.y - self.goal.y).abs() > 1e-6)
            {
                changed = Some(p);
            }
        }
        if let Some(goal) = changed {
            self.goal = goal;
            return Err(TransportError::EpisodeChanged(Box::new((s, goal))));
        }
        Ok(s)
    }
}

impl Transport for Ros2 {
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError> {
        // Nothing moves the robot while the episode changes.
        if self.config.mode == StepMode::Realtime {
            let _ = self.io.cmd.publish(Twist::default());
        }
        loop {
            // Goals and states published before this reset belong to earlier episodes
            // (and, after a restart, to another simulator: their stamps must not outrank
            // the new one's in `drain_newest`).
            self.take_goals();
            self.newest_scan = None;
            self.newest_odom = None;
            let given = self.call_reset(episode_seed)?;
            // Whether a new map comes is the simulator's word, never the checkpoint's world:
            // map_server, slam_toolbox and sim_stub with a world file publish theirs once.
            self.map_each_episode = given.as_ref().is_some_and(|r| r.new_map);
            if let Some(theirs) = given.as_ref().map(|r| r.control_period)
                && theirs > 0.0
                && (theirs - self.control_period).abs() > 1e-9
                && !self.warned_short_step
            {
                // It kept a period of its own: the steps' rewards and dynamics are not the
                // trained ones.
                self.warned_short_step = true;
                tracing::warn!(
                    "{} steps {theirs} s of sim time per command; this learner's \
                     control_period is {} s",
                    self.io.reset_service,
                    self.control_period
                );
            }
            let (goal, at_start): (Point, StartTest) = match given {
                Some(Reply { start, goal, .. }) => {
                    // The sim publishes the new start state before it replies; older samples
                    // are stale.
                    let at_start = move |o: &Odometry| {
                        (o.pose.pose.position.x - start.x).abs() < 1e-9
                            && (o.pose.pose.position.y - start.y).abs() < 1e-9
                    };
                    (goal, Box::new(at_start))
                }
                None => {
                    // std_srvs: no start is given. Time may have jumped (reset_simulation),
                    // so stamps start over; in realtime, let the reset take effect first.
                    self.last_stamp = i64::MIN;
                    self.last_scan_stamp = i64::MIN;
                    if self.config.mode == StepMode::Realtime {
                        std::thread::sleep(Duration::from_secs_f64(self.config.reset_settle));
                        self.newest_scan = None;
                        self.newest_odom = None;
                        while let Ok(Some(_)) = self.io.scans.take() {}
                        while let Ok(Some(_)) = self.io.odoms.take() {}
                    }
                    (self.next_goal(), Box::new(|_: &Odometry| true))
                }
            };
            self.goal = goal;
            // In lockstep nothing more is published until a command: a zero command gives
            // the start state again if the first samples were missed.
            let timeout = Duration::from_secs_f64(self.config.step_timeout);
            let mut sensed = self.sense(timeout, &*at_start);
            if sensed.is_none() {
                let _ = self.io.cmd.publish(Twist::default());
                sensed = self.sense(timeout, &*at_start);
            }
            match sensed {
                Some(s) => {
                    self.last_stamp = nanos(s.odom.header.stamp);
                    self.last_scan_stamp = nanos(s.scan.header.stamp);
                    self.reset_stamp = self.last_stamp;
                    self.next_tick = Instant::now();
                    self.sim_tick.restart();
                    self.episodes += 1;
                    if self.mount_seen.is_none() {
                        self.wait_for_mount(&s);
                    }
                    let s = self.placed(s);
                    // The frame the pose is in now (odom, or the global frame): what the
                    // route's map or plan is placed relative to.
                    self.odom_frame.clone_from(&s.odom.header.frame_id);
                    return Ok((s, goal));
                }
                None => {
                    tracing::warn!("no observation of the new episode's start; resetting again")
                }
            }
        }
    }

    fn send(&mut self, command: &Twist) -> Result<(), TransportError> {
        match self.config.mode {
            StepMode::Lockstep => {
                if let Err(e) = self.io.cmd.publish(*command) {
                    tracing::warn!("publishing cmd_vel: {e:?}");
                }
                self.pending = Some((*command, Instant::now()));
            }
            StepMode::Realtime => self.send_realtime(command),
        }
        Ok(())
    }

    fn receive(&mut self) -> Result<Sensed, TransportError> {
        let sensed = match self.config.mode {
            StepMode::Lockstep => self.receive_lockstep()?,
            StepMode::Realtime => self.receive_realtime()?,
        };
        let sensed = self.placed(sensed);
        self.check_goal(sensed)
    }

    fn map(
        &mut self,
    ) -> Result<Option<super::Located<sim_stub::world::OccupancyMap>>, TransportError> {
        let not_before = if self.map_each_episode {
            self.reset_stamp
        } else {
            i64::MIN
        };
        self.io.route.map_since(&self.odom_frame, not_before)
    }

    fn plan(&mut self) -> Result<Option<super::Located<crate::env::PlannedPath>>, TransportError> {
        self.io.route.plan(&self.odom_frame)
    }
}
