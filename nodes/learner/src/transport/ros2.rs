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

use std::time::{Duration, Instant};

use pernav_msgs::{
    RosService,
    builtin_interfaces::Time,
    geometry_msgs::{Point, PoseStamped, Twist},
    nav_msgs::Odometry,
    pernav_msgs::{ResetEpisode, ResetEpisodeRequest, ResetEpisodeResponse},
    rosgraph_msgs::Clock,
    sensor_msgs::LaserScan,
    std_srvs::{Empty, EmptyRequest, EmptyResponse},
};
use pernav_node::middleware::{self, Client, Publisher, Subscription};
use pernav_node::{
    NameResolver,
    names::to_ros2_name,
    ros::{self, CLOCK, COMMAND, LATCHED, RELIABLE_SUBSCRIBER, SENSOR_SUBSCRIBER, SERVICE},
};
use serde::{Deserialize, Serialize};

use crate::transport::{Sensed, Transport, TransportError, sim_tick::SimTicker};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepMode {
    /// One command, one simulator step: as fast as the simulator answers.
    Lockstep,
    /// A fixed control rate against a free-running simulator or a robot.
    Realtime,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResetKind {
    /// pernav_msgs/srv/ResetEpisode: seeded random start and goal (sim_stub).
    ResetEpisode,
    /// std_srvs/srv/Empty (Gazebo's `/reset_world`, `/reset_simulation`): the robot goes
    /// back to its start; the goal comes from `goals` or `/goal_pose`.
    StdSrvs,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// `lockstep` (sim_stub's lockstep mode) or `realtime` (Gazebo, a robot).
    pub mode: StepMode,
    /// How episodes start: `reset_episode` or `std_srvs`.
    pub reset: ResetKind,
    /// The reset service: pernav_msgs/srv/ResetEpisode, or std_srvs/srv/Empty with `std_srvs`.
    pub reset_service: String,
    /// `std_srvs` resets: goals `[x, y]` in the odom frame, one per episode in turn
    /// (empty: the newest `/goal_pose`).
    pub goals: Vec<[f64; 2]>,
    /// Realtime: the most scan and odometry stamps may differ to count as one state, seconds.
    pub max_skew: f64,
    /// Realtime, `std_srvs` resets: seconds to let the simulator settle after a reset.
    pub reset_settle: f64,
    /// `enhanced` (rmw_fastrtps) or `cyclone` (rmw_cyclonedds).
    pub service_mapping: String,
    /// Seconds to wait for the observation after a command before re-sending it.
    pub step_timeout: f64,
    /// Seconds to wait for the simulator (discovery, service replies) before warning again.
    pub wait_warn_every: f64,
    /// Robots driven at once (1: the unprefixed names; N: robot i's names under `/robot_i`,
    /// as `sim_stub --robots N` serves them), stepped together like in-process `envs`.
    pub robots: u32,
    /// The first robot's index when this learner or actor drives only some of the robots
    /// a simulator serves: robots `/robot_<first_robot>` … (unset: `/robot_0` …, or the
    /// unprefixed names for one robot).
    pub first_robot: Option<u32>,
    /// Seconds the first episode waits for TF to place the scan's frame in the base frame
    /// (a `/tf_static` that arrives just after the first scan); none came by then: the scan
    /// is taken as centred.
    pub tf_wait: f64,
    /// The frame the robot's pose is taken in: empty, the odometry's own; `map`, the
    /// odometry placed by TF's map → odom as a localiser (AMCL, a SLAM node) corrects it,
    /// so a robot whose wheel odometry drifts still reaches goals given in the world.
    pub global_frame: String,
    /// Realtime counts control periods in `/clock` time (the learner's `use_sim_time`
    /// parameter, set by the run; not a `ros2.*` parameter of its own).
    #[serde(skip)]
    pub use_sim_time: bool,
    /// The learner's `scan_filter`, applied to each scan before TF places it.
    #[serde(skip)]
    pub scan_filter: crate::env::ScanFilter,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            mode: StepMode::Lockstep,
            reset: ResetKind::ResetEpisode,
            reset_service: "/sim_stub/reset_episode".into(),
            goals: vec![],
            max_skew: 0.15,
            reset_settle: 0.3,
            service_mapping: "enhanced".into(),
            step_timeout: 1.0,
            wait_warn_every: 5.0,
            robots: 1,
            first_robot: None,
            tf_wait: 1.0,
            global_frame: String::new(),
            use_sim_time: false,
            scan_filter: crate::env::ScanFilter::default(),
        }
    }
}

/// Which odometry shows the new episode's start.
type StartTest = Box<dyn Fn(&Odometry) -> bool>;

/// The reset client of either kind.
enum Resetter {
    Episode(Client<ResetEpisodeRequest, ResetEpisodeResponse>),
    Empty(Client<EmptyRequest, EmptyResponse>),
}

/// One robot's topics and reset client.
struct Endpoints {
    cmd: Publisher<Twist>,
    scans: Subscription<LaserScan>,
    odoms: Subscription<Odometry>,
    goals: Subscription<PoseStamped>,
    reset: Resetter,
    reset_service: String,
    /// `/map`, `/plan` and TF, for the route and the lidar's mount.
    route: super::route_topics::RouteTopics,
    /// `/clock`, with `use_sim_time`.
    clock: Option<Subscription<Clock>>,
}

impl Endpoints {
    fn new(
        node: &mut middleware::Node,
        names: &NameResolver,
        config: &Ros2Config,
        route: crate::env::RouteSource,
    ) -> Result<Self, TransportError> {
        // Realtime readers take the sensor-data profile a robot's drivers publish with.
        let sensor_qos = match config.mode {
            StepMode::Lockstep => RELIABLE_SUBSCRIBER,
            StepMode::Realtime => SENSOR_SUBSCRIBER,
        };
        let scans = ros::subscription(node, names, "scan", sensor_qos).map_err(create("scan"))?;
        let odoms =
            ros::subscription(node, names, "odom", RELIABLE_SUBSCRIBER).map_err(create("odom"))?;
        let goals =
            ros::subscription(node, names, "goal_pose", LATCHED).map_err(create("goal_pose"))?;
        let cmd = ros::publisher(node, names, "cmd_vel", COMMAND).map_err(create("cmd_vel"))?;
        let mapping =
            ros::service_mapping(&config.service_mapping).map_err(create("service mapping"))?;
        let reset_service = names
            .resolve(&config.reset_service)
            .map_err(create("reset service name"))?;
        let service = to_ros2_name(&reset_service).map_err(create("reset service name"))?;
        fn client<S: RosService>(
            node: &mut middleware::Node,
            mapping: ros2_client::dds::ServiceMapping,
            service: &ros2_client::Name,
        ) -> Result<Client<S::Request, S::Response>, TransportError> {
            node.create_client::<S::Request, S::Response>(
                mapping,
                service,
                &S::type_name(),
                SERVICE,
            )
            .map_err(create("reset client"))
        }
        let reset = match config.reset {
            ResetKind::ResetEpisode => {
                Resetter::Episode(client::<ResetEpisode>(node, mapping, &service)?)
            }
            ResetKind::StdSrvs => Resetter::Empty(client::<Empty>(node, mapping, &service)?),
        };
        let route = super::route_topics::RouteTopics::new(node, names, route)?;
        let clock = config
            .use_sim_time
            .then(|| ros::subscription(node, names, "clock", CLOCK).map_err(create("clock")))
            .transpose()?;
        Ok(Self {
            cmd,
            scans,
            odoms,
            goals,
            reset,
            reset_service,
            route,
            clock,
        })
    }
}

/// A DDS participant with its node and the runtime that spins it: shared by every robot
/// one learner drives, and owned by each Ape-X link.
pub(super) struct Participant {
    // Drop order (fields drop top to bottom): the node (which tells its spinner to stop),
    // the runtime (ending the spinner and its readers), then the context.
    pub(super) node: middleware::Node,
    pub(super) runtime: tokio::runtime::Runtime,
    _context: middleware::Context,
}

impl Participant {
    pub(super) fn new(domain: u16, names: &NameResolver) -> Result<Self, TransportError> {
        // One worker keeps ros2-client's spinner (graph, discovery info) running while the
        // learner computes between calls.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .map_err(create("runtime"))?;
        let context = middleware::Context::new(domain).map_err(create("context"))?;
        let mut node = ros::node(&context, names).map_err(create("node"))?;
        runtime.spawn(node.spinner().map_err(create("spinner"))?);
        Ok(Self {
            node,
            runtime,
            _context: context,
        })
    }
}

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

pub(super) fn create<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> TransportError + '_ {
    move |e| TransportError::Reset(format!("creating {what}: {e:?}"))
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

    /// Before the first episode: up to `tf_wait` for TF to say where the scan's frame sits
    /// (transient-local `/tf_static` can land just after the first scan; taking that scan
    /// as centred would make the first episode another one than in-process).
    fn wait_for_mount(&mut self, s: &Sensed) {
        let deadline = Instant::now() + Duration::from_secs_f64(self.config.tf_wait.max(0.0));
        let (base, scan) = (&s.odom.child_frame_id, &s.scan.header.frame_id);
        while self.io.route.base_from_scan(base, scan).is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The scan with every beam placed in the base frame, where TF says the lidar sits
    /// (as the odometry's `child_frame_id` → the scan's `frame_id`); as it came when TF
    /// does not say.
    fn placed(&mut self, mut s: Sensed) -> Sensed {
        let (base, lidar) = (
            s.odom.child_frame_id.clone(),
            s.scan.header.frame_id.clone(),
        );
        self.config.scan_filter.apply(&mut s.scan);
        let mount = self.io.route.place_scan(&mut s.scan, &base);
        if self.mount_seen != Some(mount.is_some()) {
            match &mount {
                Some(m) => tracing::info!(
                    x = m.x,
                    y = m.y,
                    yaw = m.yaw,
                    "TF places {lidar} in {base}: beams measured from the base's centre"
                ),
                None => tracing::info!(
                    "no transform {base} → {lidar} on TF: the scan is taken as centred on the robot"
                ),
            }
            self.mount_seen = Some(mount.is_some());
        }
        self.localised(s)
    }

    /// The odometry's pose in `global_frame`, where TF places the odometry's frame (as it is
    /// when TF does not say, warned once). Twists stay in the base frame.
    fn localised(&mut self, mut s: Sensed) -> Sensed {
        let global = self.config.global_frame.trim_start_matches('/');
        let odom = s.odom.header.frame_id.trim_start_matches('/');
        if global.is_empty() || global == odom {
            return s;
        }
        let Some(global_from_odom) = self.io.route.lookup(global, odom) else {
            if !self.warned_no_global {
                tracing::warn!(
                    "ros2.global_frame {global:?}: no transform {global} → {odom} on TF yet; \
                     taking the pose in {odom}"
                );
                self.warned_no_global = true;
            }
            return s;
        };
        let pose = &mut s.odom.pose.pose;
        let [x, y] = global_from_odom.apply([pose.position.x, pose.position.y]);
        let yaw = sim_stub::kinematics::wrap_angle(pose.orientation.yaw() + global_from_odom.yaw);
        pose.position.x = x;
        pose.position.y = y;
        pose.orientation = pernav_msgs::geometry_msgs::Quaternion::from_yaw(yaw);
        s.odom.header.frame_id = global.to_owned();
        s
    }

    /// The newest scan and odometry of one stamp, the odometry satisfying `fresh`, within
    /// `timeout`. Waits on the scan stream (event-driven; the simulator publishes odometry
    /// first, so it is there when its scan arrives).
    fn sense(&self, timeout: Duration, fresh: impl Fn(&Odometry) -> bool) -> Option<Sensed> {
        let deadline = Instant::now() + timeout;
        let mut odom: Option<Odometry> = None;
        let mut scan: Option<LaserScan> = None;
        loop {
            while let Ok(Some((o, _))) = self.io.odoms.take() {
                if let Some(o) = self.guard.borrow_mut().odom(o)
                    && fresh(&o)
                {
                    odom = Some(o);
                }
            }
            while let Ok(Some((s, _))) = self.io.scans.take() {
                if let Some(s) = self.guard.borrow_mut().scan(s) {
                    scan = Some(s);
                }
            }
            if let (Some(o), Some(s)) = (&odom, &scan)
                && (s.header.stamp == o.header.stamp
                    || (self.config.mode == StepMode::Realtime
                        && within(s.header.stamp, o.header.stamp, self.config.max_skew)))
            {
                return Some(Sensed {
                    scan: s.clone(),
                    odom: o.clone(),
                });
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            if let Some((s, o)) = self.wait_for_data(left) {
                if let Some(s) = s.and_then(|s| self.guard.borrow_mut().scan(s)) {
                    scan = Some(s);
                }
                if let Some(o) = o
                    .and_then(|o| self.guard.borrow_mut().odom(o))
                    .filter(|o| fresh(o))
                {
                    odom = Some(o);
                }
            }
        }
    }

    /// Blocks until a scan or an odometry sample arrives (at most `left`, and 20 ms).
    fn wait_for_data(&self, left: Duration) -> Option<(Option<LaserScan>, Option<Odometry>)> {
        self.shared
            .runtime
            .block_on(async {
                tokio::time::timeout(left.min(Duration::from_millis(20)), async {
                    tokio::select! {
                        s = self.io.scans.async_take() => s.ok().map(|(s, _)| (Some(s), None)),
                        o = self.io.odoms.async_take() => o.ok().map(|(o, _)| (None, Some(o))),
                    }
                })
                .await
            })
            .ok()
            .flatten()
    }

    /// Calls the reset service until it answers, warning while the simulator is away.
    /// Returns the episode's start position and goal when the service gives them.
    ///
    /// The reply also says whether the episode is in a new world, whose map comes after it.
    fn call_reset(
        &self,
        episode_seed: u64,
    ) -> Result<Option<(Point, Point, bool)>, TransportError> {
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        loop {
            let reply = self.shared.runtime.block_on(async {
                tokio::time::timeout(warn_every, async {
                    match &self.io.reset {
                        Resetter::Episode(client) => {
                            client.wait_for_service(&self.shared.node).await;
                            let request = ResetEpisodeRequest {
                                random: true,
                                use_seed: true,
                                seed: episode_seed,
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
                    return Ok(Some((
                        response.start.position,
                        response.goal,
                        response.new_map,
                    )));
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
    fn take_goals(&mut self) -> Vec<PoseStamped> {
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
    fn next_goal(&mut self) -> Point {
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
    fn check_goal(&mut self, s: Sensed) -> Result<Sensed, TransportError> {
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

    /// The command `send` left for `receive`.
    fn take_pending(&mut self) -> Result<(Twist, Instant), TransportError> {
        self.pending
            .take()
            .ok_or_else(|| TransportError::Silent("receive without a command sent".into()))
    }

    fn receive_lockstep(&mut self) -> Result<Sensed, TransportError> {
        let (command, sent) = self.take_pending()?;
        let timeout = Duration::from_secs_f64(self.config.step_timeout);
        let last = self.last_stamp;
        let period = (self.control_period * 1e9) as i64;
        for attempt in 0.. {
            if attempt > 0
                && let Err(e) = self.io.cmd.publish(command)
            {
                tracing::warn!("publishing cmd_vel: {e:?}");
            }
            // Fresh: stamped after the last observation. More than one period later means the
            // simulator stepped twice (a re-send after a lost observation) — still fresh.
            // Stamped a second or more *before* it: sim time restarted (a new simulator).
            let restarted = |stamp: i64| stamp < last - 1_000_000_000;
            if let Some(s) = self.sense(timeout, |o| {
                nanos(o.header.stamp) > last || restarted(nanos(o.header.stamp))
            }) {
                let stamp = nanos(s.odom.header.stamp);
                if restarted(stamp) {
                    self.last_stamp = stamp;
                    return Err(TransportError::Restarted);
                }
                if last != i64::MIN
                    && stamp - last < period / 2
                    && attempt == 0
                    && !self.warned_short_step
                {
                    // Rewards per step and the policy's dynamics assume our period.
                    self.warned_short_step = true;
                    tracing::warn!(
                        "the simulator advanced {:.3} s of sim time for one command, but this \
                         learner's control_period is {:.3} s: give the simulator the same \
                         period (sim_stub: -p control_period:={})",
                        (stamp - last) as f64 * 1e-9,
                        self.control_period,
                        self.control_period
                    );
                }
                if stamp > last + period + period / 2 && attempt == 0 {
                    tracing::warn!(
                        "observation is {} ms after the last; the simulator stepped more than once",
                        (stamp - last) / 1_000_000
                    );
                }
                self.last_stamp = stamp;
                self.record_latency(sent);
                return Ok(s);
            }
            if attempt % 5 == 0 {
                tracing::warn!(
                    attempt,
                    service = %self.io.reset_service,
                    "no observation within {:.1} s of a command; re-sending",
                    timeout.as_secs_f64()
                );
            }
        }
        unreachable!("the loop above only exits by returning")
    }

    fn record_latency(&mut self, sent: Instant) {
        let micros = sent.elapsed().as_micros().try_into().unwrap_or(u64::MAX);
        self.latencies.saturating_record(micros);
    }

    /// Keeps the newest scan and odometry the readers hold.
    fn drain_newest(&mut self) {
        let guard = self.guard.get_mut();
        let (last_scan, last_odom) = (self.last_scan_stamp, self.last_stamp);
        // The newest arrival, unless it is older than a fresh sample already held (another
        // publisher's stale data must not push out the simulator's fresh one); a stamp more
        // than JUMP ahead of the last step's is dropped as a jump.
        let keep =
            |held: Option<i64>, new: i64, last: i64| held.is_none_or(|h| new >= h || h <= last);
        let jumped = |new: i64, last: i64| last != i64::MIN && new > last.saturating_add(JUMP);
        while let Ok(Some((s, _))) = self.io.scans.take() {
            let Some(s) = guard.scan(s) else { continue };
            let t = nanos(s.header.stamp);
            if jumped(t, last_scan) {
                guard.drops.note("scan: stamp jumped ahead");
            } else if keep(
                self.newest_scan.as_ref().map(|h| nanos(h.header.stamp)),
                t,
                last_scan,
            ) {
                self.newest_scan = Some(s);
            }
        }
        while let Ok(Some((o, _))) = self.io.odoms.take() {
            let Some(o) = guard.odom(o) else { continue };
            let t = nanos(o.header.stamp);
            if jumped(t, last_odom) {
                guard.drops.note("odom: stamp jumped ahead");
            } else if keep(
                self.newest_odom.as_ref().map(|h| nanos(h.header.stamp)),
                t,
                last_odom,
            ) {
                self.newest_odom = Some(o);
            }
        }
    }

    /// `use_sim_time`: takes every `/clock` sample that arrived; the newest is sim time now
    /// (it may go back: a reset of the simulation).
    fn poll_clock(&mut self) -> Option<i64> {
        if let Some(clock) = &self.io.clock {
            while let Ok(Some((c, _))) = clock.take() {
                self.sim_now = Some(nanos(c.clock));
            }
        }
        self.sim_now
    }

    /// `use_sim_time`: waits until `/clock` reaches the end of the command's period,
    /// warning while the clock stands still (a paused simulator: the robot does not move
    /// either, so nothing is lost by waiting).
    fn wait_for_sim_tick(&mut self) {
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        let mut warned = Instant::now();
        loop {
            if self.poll_clock().is_some_and(|now| self.sim_tick.due(now)) {
                return;
            }
            if warned.elapsed() > warn_every {
                tracing::warn!(
                    now = self.sim_now.map_or(f64::NAN, |t| t as f64 * 1e-9),
                    until = self.sim_tick.next() as f64 * 1e-9,
                    "use_sim_time: /clock has not reached the end of the control period; waiting"
                );
                warned = Instant::now();
            }
            let Some(clock) = &self.io.clock else { return };
            if let Ok(Ok((c, _))) = self.shared.runtime.block_on(async {
                tokio::time::timeout(Duration::from_millis(20), clock.async_take()).await
            }) {
                self.sim_now = Some(nanos(c.clock));
            }
        }
    }

    /// Realtime: the command holds from now until the next tick of the control rate, in
    /// wall time, or with `use_sim_time` in `/clock` time.
    fn send_realtime(&mut self, command: &Twist) {
        let period = Duration::from_secs_f64(self.control_period);
        if let Err(e) = self.io.cmd.publish(*command) {
            tracing::warn!("publishing cmd_vel: {e:?}");
        }
        if self.config.use_sim_time {
            let now = self.poll_clock().unwrap_or(i64::MIN);
            self.sim_tick.advance(now);
        }
        let sent = Instant::now();
        // A fixed rate: this command holds until the tick; a late learner starts afresh.
        self.next_tick += period;
        if self.next_tick < sent {
            self.next_tick = sent + period;
        }
        self.pending = Some((*command, sent));
    }

    fn receive_realtime(&mut self) -> Result<Sensed, TransportError> {
        let (_, sent) = self.take_pending()?;
        let period = Duration::from_secs_f64(self.control_period);
        let timeout = Duration::from_secs_f64(self.config.step_timeout);
        if self.config.use_sim_time {
            self.wait_for_sim_tick();
        } else {
            std::thread::sleep(self.next_tick.saturating_duration_since(Instant::now()));
        }
        let (last_odom, last_scan) = (self.last_stamp, self.last_scan_stamp);
        let skew = self.config.max_skew;
        let restarted = |stamp: i64, last: i64| last != i64::MIN && stamp < last - 1_000_000_000;
        let waiting = Instant::now();
        let mut stopped = false;
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        let mut warned = Instant::now();
        loop {
            self.drain_newest();
            if let (Some(s), Some(o)) = (&self.newest_scan, &self.newest_odom) {
                let (ts, to) = (nanos(s.header.stamp), nanos(o.header.stamp));
                // Both clocks went back: a new simulator. (One topic alone going back is
                // another publisher's stale data, not a restart.)
                if restarted(ts, last_scan) && restarted(to, last_odom) {
                    self.last_stamp = i64::MIN;
                    self.last_scan_stamp = i64::MIN;
                    return Err(TransportError::Restarted);
                }
                if ts > last_scan && to > last_odom && within(s.header.stamp, o.header.stamp, skew)
                {
                    if stopped {
                        // The robot stood still for part of this step: not the command's effect.
                        self.last_stamp = to;
                        self.last_scan_stamp = ts;
                        return Err(TransportError::Interrupted(
                            "scan or odometry went stale mid-episode".into(),
                        ));
                    }
                    let sensed = Sensed {
                        scan: s.clone(),
                        odom: o.clone(),
                    };
                    self.last_stamp = to;
                    self.last_scan_stamp = ts;
                    self.record_latency(sent);
                    if !self.config.use_sim_time && sent.elapsed() > period * 3 / 2 {
                        tracing::warn!(
                            "step took {} ms for a {} ms control period; sensors are slower than the control rate",
                            sent.elapsed().as_millis(),
                            period.as_millis()
                        );
                        self.next_tick = Instant::now();
                    }
                    return Ok(sensed);
                }
            }
            if !stopped && waiting.elapsed() > timeout {
                // Blind: stop the robot rather than let the last command run on.
                let _ = self.io.cmd.publish(Twist::default());
                stopped = true;
                warned = Instant::now();
                let at = |t: Option<Time>| t.map_or(f64::NAN, |t| nanos(t) as f64 * 1e-9);
                tracing::warn!(
                    newest_scan = at(self.newest_scan.as_ref().map(|s| s.header.stamp)),
                    newest_odom = at(self.newest_odom.as_ref().map(|o| o.header.stamp)),
                    last_scan = last_scan as f64 * 1e-9,
                    last_odom = last_odom as f64 * 1e-9,
                    "no fresh scan and odometry (newer than the last step's, stamped within {skew} s of each other) for {:.1} s; robot stopped, waiting",
                    timeout.as_secs_f64()
                );
            } else if stopped && warned.elapsed() > warn_every {
                tracing::warn!("still no fresh scan and odometry; waiting");
                warned = Instant::now();
            }
            if let Some((s, o)) = self.wait_for_data(timeout) {
                if s.is_some() {
                    self.newest_scan = s;
                }
                if o.is_some() {
                    self.newest_odom = o;
                }
            }
        }
    }
}

/// Realtime: a stamp this far past the last step's is a jump, not the next sample, ns.
const JUMP: i64 = 10_000_000_000;

/// Whether two stamps are at most `seconds` apart.
fn within(a: Time, b: Time, seconds: f64) -> bool {
    ((nanos(a) - nanos(b)).abs() as f64) <= seconds * 1e9
}

fn nanos(t: Time) -> i64 {
    t.to_nanos()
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
            self.map_each_episode = matches!(given, Some((_, _, true)));
            let (goal, at_start): (Point, StartTest) = match given {
                Some((start, goal, _)) => {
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
