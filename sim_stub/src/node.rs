//! The ROS 2 shell: topics, services and the stepping loop.

use std::time::Duration;

use anyhow::{Context as _, Result};
use futures::{FutureExt, StreamExt, pin_mut};
use pernav_msgs::{
    RosMessage, RosService,
    geometry_msgs::PoseStamped,
    geometry_msgs::{Pose, Twist},
    nav_msgs::{OccupancyGrid, Odometry},
    pernav_msgs::{ResetEpisode, ResetEpisodeRequest, ResetEpisodeResponse},
    rosgraph_msgs::Clock,
    sensor_msgs::LaserScan,
    std_srvs::{Empty, EmptyRequest, EmptyResponse},
    tf2_msgs::TFMessage,
    visualization_msgs::MarkerArray,
};
use pernav_node::middleware::{self, Node, Publisher, Server, Subscription};
use pernav_node::{
    NameResolver, NodeSetup, Tap,
    names::to_ros2_name,
    ros::{self, CLOCK, COMMAND, LATCHED, MAP, SENSOR_PUBLISHER, SERVICE, TF},
};
use ros2_client::{QosProfile, RmwRequestId, dds::ServiceMapping};
use sim_stub::{
    Pose2, Simulator, Velocity,
    messages::{self, Frames},
    world::{OccupancyMap, WorldSource},
};
use tracing::{debug, info, warn};

use sim_stub::config::{Mode, SimConfig};

/// Per-stage time of lockstep steps (sim vs DDS publishing), reported at exit.
#[derive(Default)]
struct StageCounters {
    steps: u64,
    sim: Duration,
    publish: Duration,
}

impl StageCounters {
    fn record(&mut self, sim: Duration, publish: Duration) {
        self.steps += 1;
        self.sim += sim;
        self.publish += publish;
    }

    fn report(&self) {
        if self.steps > 0 {
            let per = |d: Duration| d.as_secs_f64() * 1e6 / self.steps as f64;
            info!(
                steps = self.steps,
                sim_us = format!("{:.1}", per(self.sim)),
                publish_us = format!("{:.1}", per(self.publish)),
                "lockstep stages per step"
            );
        }
    }
}

struct Outputs {
    scan: Publisher<LaserScan>,
    odom: Publisher<Odometry>,
    /// Only with one robot: robots in lockstep each keep a sim time of their own.
    clock: Option<Publisher<Clock>>,
    goal: Publisher<PoseStamped>,
    map: Publisher<OccupancyGrid>,
    tf: Publisher<TFMessage>,
    tf_static: Publisher<TFMessage>,
    /// Only in a world with movers.
    movers: Option<Publisher<MarkerArray>>,
    frames: Frames,
    /// LaserScan's `scan_time`: one control period in lockstep (which a reset request may
    /// change), else the scan rate's period.
    scan_time: std::cell::Cell<f32>,
    /// `--record` / `--foxglove`: every message published, and every command obeyed.
    tap: Tap,
    /// This robot's resolved topic names, as the tap names its channels.
    topics: Topics,
}

/// Resolved names of one robot's topics (under `/robot_i` with several).
struct Topics {
    scan: String,
    odom: String,
    cmd_vel: String,
    goal: String,
    map: String,
    tf: String,
    tf_static: String,
    movers: String,
    obstacles: String,
}

impl Topics {
    fn resolve(names: &NameResolver) -> Result<Self> {
        let r = |name: &str| names.resolve(name).map_err(anyhow::Error::from);
        Ok(Self {
            scan: r("scan")?,
            odom: r("odom")?,
            cmd_vel: r("cmd_vel")?,
            goal: r("goal_pose")?,
            map: r("map")?,
            tf: r("tf")?,
            tf_static: r("tf_static")?,
            movers: r("movers")?,
            obstacles: r("obstacles")?,
        })
    }
}

/// Publishes `message` and hands it to the tap.
fn send<M: RosMessage>(
    publisher: &Publisher<M>,
    tap: &Tap,
    topic: &str,
    qos: &QosProfile,
    sim: &Simulator,
    message: M,
) {
    tap.log(topic, qos, sim.time_ns(), &message);
    if let Err(e) = publisher.publish(message) {
        warn!("publishing {topic}: {e:?}");
    }
}

impl Outputs {
    fn clock(&self, sim: &Simulator) {
        if let Some(clock) = &self.clock {
            let message = Clock {
                clock: messages::stamp(sim),
            };
            send(clock, &self.tap, "/clock", &CLOCK, sim, message);
        }
    }
    /// Odometry and the TF of the same stamp.
    fn odom(&self, sim: &Simulator) {
        let (tap, t) = (&self.tap, &self.topics);
        let odometry = messages::odometry(sim, &self.frames);
        send(&self.odom, tap, &t.odom, &SENSOR_PUBLISHER, sim, odometry);
        send(
            &self.tf,
            tap,
            &t.tf,
            &TF,
            sim,
            messages::tf(sim, &self.frames),
        );
    }
    /// The world's map and the static frames (transient local: late joiners get both).
    fn map(&self, sim: &Simulator) {
        let (tap, t) = (&self.tap, &self.topics);
        let mut map = OccupancyMap::of_world(sim.world(), sim_stub::world::map::RESOLUTION);
        map.frame_id = self.frames.map.clone();
        let stamp = messages::stamp(sim);
        send(&self.map, tap, &t.map, &MAP, sim, map.to_msg(stamp));
        let frames = messages::tf_static(sim, &self.frames);
        send(&self.tf_static, tap, &t.tf_static, &MAP, sim, frames);
        if tap.is_on() {
            let obstacles = messages::obstacles(sim.world(), &self.frames, stamp);
            tap.log(&t.obstacles, &MAP, sim.time_ns(), &obstacles);
        }
    }
    fn scan(&self, sim: &mut Simulator) {
        let (tap, t) = (&self.tap, &self.topics);
        let scan = messages::scan(sim, &self.frames, self.scan_time.get());
        send(&self.scan, tap, &t.scan, &SENSOR_PUBLISHER, sim, scan);
        if let Some(movers) = &self.movers {
            let markers = messages::movers(sim, &self.frames);
            send(movers, tap, &t.movers, &SENSOR_PUBLISHER, sim, markers);
        }
    }
    fn goal(&self, sim: &Simulator) {
        let goal = messages::goal(sim, &self.frames);
        send(
            &self.goal,
            &self.tap,
            &self.topics.goal,
            &LATCHED,
            sim,
            goal,
        );
    }
    /// A command as it arrived, at the sim time it arrived.
    fn command(&self, sim: &Simulator, twist: &Twist) {
        self.tap
            .log(&self.topics.cmd_vel, &COMMAND, sim.time_ns(), twist);
    }
    /// A new episode: its index, start and goal, as a metadata record of the recording.
    fn episode(&self, sim: &Simulator, robot: usize) {
        if self.tap.is_on() {
            let e = sim.episode();
            self.tap.episode(std::collections::BTreeMap::from([
                ("robot".to_string(), robot.to_string()),
                ("index".to_string(), e.index.to_string()),
                ("start_ns".to_string(), sim.time_ns().to_string()),
                ("world".to_string(), sim.world().spec.name.clone()),
                (
                    "start".to_string(),
                    format!("[{}, {}, {}]", e.start.x, e.start.y, e.start.yaw),
                ),
                (
                    "goal".to_string(),
                    format!("[{}, {}]", e.goal[0], e.goal[1]),
                ),
            ]));
        }
    }
    /// Everything, stamped with the current sim time (after a step or a reset).
    /// The clock first, as the realtime tick publishes it: no sample is stamped ahead of the
    /// `/clock` a reader has (with the clock last, the start state's scan reached a reader
    /// before any clock, one run in about twenty). Odometry before the scan: a lockstep
    /// client waits for the scan and then finds the odometry of the same stamp already there.
    fn all(&self, sim: &mut Simulator) {
        self.clock(sim);
        self.odom(sim);
        self.scan(sim);
    }
}

fn server<S: RosService>(
    node: &mut Node,
    names: &NameResolver,
    mapping: ServiceMapping,
    name: &str,
) -> Result<Server<S::Request, S::Response>> {
    let resolved = names.resolve(name)?;
    node.create_server::<S::Request, S::Response>(
        mapping,
        &to_ros2_name(&resolved)?,
        &S::type_name(),
        SERVICE,
    )
    .map_err(|e| anyhow::anyhow!("creating service {resolved}: {e}"))
}

fn pose2(pose: &Pose) -> Pose2 {
    Pose2 {
        x: pose.position.x,
        y: pose.position.y,
        yaw: pose.orientation.yaw(),
    }
}

/// Handles `~/reset_episode`; on refusal the world is untouched.
/// The lockstep period a reset request asks for (`None`: keep the simulator's).
///
/// # Errors
/// A period that is not finite or not in [0, 60] s, naming the field.
fn requested_period(request: &ResetEpisodeRequest) -> Result<Option<f64>, String> {
    let p = request.control_period;
    if !(p.is_finite() && (0.0..=60.0).contains(&p)) {
        return Err(format!(
            "control_period {p}: expected seconds in [0, 60] (0: the simulator's own)"
        ));
    }
    Ok((p > 0.0).then_some(p))
}

/// A refused reset: the episode as it was, and why.
fn refused(sim: &Simulator, message: String) -> ResetEpisodeResponse {
    ResetEpisodeResponse {
        success: false,
        message,
        episode: sim.episode().index,
        ..Default::default()
    }
}

fn reset_episode(sim: &mut Simulator, request: &ResetEpisodeRequest) -> ResetEpisodeResponse {
    let result = if request.random {
        sim.reset_episode_random(request.use_seed.then_some(request.seed))
    } else {
        let q = request.start.orientation;
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
            return refused(
                sim,
                format!("start.orientation is not a unit quaternion (norm {norm})"),
            );
        }
        sim.reset_episode_given(pose2(&request.start), [request.goal.x, request.goal.y])
    };
    let episode = sim.episode();
    let current = |success, message| ResetEpisodeResponse {
        success,
        message,
        episode: episode.index,
        start: messages::pose(episode.start),
        goal: pernav_msgs::geometry_msgs::Point {
            x: episode.goal[0],
            y: episode.goal[1],
            z: 0.0,
        },
        new_map: false,
        control_period: 0.0,
    };
    match result {
        Ok(_) => current(true, String::new()),
        Err(e) => current(false, e.to_string()),
    }
}

/// One served robot's topics and services (its world is the Simulator of the same index).
struct Robot {
    out: Outputs,
    commands: Subscription<Twist>,
    reset_world: Server<EmptyRequest, EmptyResponse>,
    reset_simulation: Server<EmptyRequest, EmptyResponse>,
    reset_episode: Server<ResetEpisodeRequest, ResetEpisodeResponse>,
}

/// What arrived for robot `.0`.
enum Event {
    /// A command, or `None` for an undecodable sample.
    Command(usize, Option<Twist>),
    ResetWorld(usize, RmwRequestId),
    ResetSimulation(usize, RmwRequestId),
    ResetEpisode(usize, RmwRequestId, ResetEpisodeRequest),
}

impl Robot {
    fn new(
        node: &mut Node,
        names: &NameResolver,
        config: &SimConfig,
        mapping: ServiceMapping,
        with_clock: bool,
        with_movers: bool,
        tap: &Tap,
    ) -> Result<Self> {
        let out = Outputs {
            tap: tap.clone(),
            topics: Topics::resolve(names)?,
            scan: ros::publisher(node, names, "scan", SENSOR_PUBLISHER)?,
            odom: ros::publisher(node, names, "odom", SENSOR_PUBLISHER)?,
            clock: if with_clock {
                Some(ros::publisher(node, names, "/clock", CLOCK)?)
            } else {
                None
            },
            goal: ros::publisher(node, names, "goal_pose", LATCHED)?,
            map: ros::publisher(node, names, "map", MAP)?,
            tf: ros::publisher(node, names, "tf", TF)?,
            tf_static: ros::publisher(node, names, "tf_static", MAP)?,
            movers: if with_movers {
                Some(ros::publisher(node, names, "movers", SENSOR_PUBLISHER)?)
            } else {
                None
            },
            frames: Frames {
                map: config.map_frame.clone(),
                odom: config.odom_frame.clone(),
                base: config.base_frame.clone(),
                scan: config.scan_frame.clone(),
            },
            scan_time: std::cell::Cell::new(match config.mode {
                Mode::Realtime => (1.0 / config.effective_scan_rate()) as f32,
                Mode::Lockstep => config.control_period as f32,
            }),
        };
        Ok(Self {
            out,
            commands: ros::subscription::<Twist>(node, names, "cmd_vel", COMMAND)?,
            reset_world: server::<Empty>(node, names, mapping, "reset_world")?,
            reset_simulation: server::<Empty>(node, names, mapping, "reset_simulation")?,
            reset_episode: server::<ResetEpisode>(node, names, mapping, "~/reset_episode")?,
        })
    }

    /// Everything that arrives for robot `i`, as one stream.
    fn events(&self, i: usize) -> impl futures::Stream<Item = Event> + '_ {
        let commands = self
            .commands
            .async_stream()
            .map(move |c| Event::Command(i, c.ok().map(|(twist, _)| twist)));
        let world = self
            .reset_world
            .receive_request_stream()
            .filter_map(move |r| async move { r.ok().map(|(id, _)| Event::ResetWorld(i, id)) });
        let simulation =
            self.reset_simulation
                .receive_request_stream()
                .filter_map(
                    move |r| async move { r.ok().map(|(id, _)| Event::ResetSimulation(i, id)) },
                );
        let episode = self
            .reset_episode
            .receive_request_stream()
            .filter_map(move |r| async move {
                r.ok()
                    .map(|(id, request)| Event::ResetEpisode(i, id, request))
            });
        futures::stream::select(
            futures::stream::select(commands, world),
            futures::stream::select(simulation, episode),
        )
    }
}

/// Robot `i`'s names: the node's own for a single robot, else under `/robot_i`.
fn robot_names(names: &NameResolver, robots: u32, i: usize) -> Result<NameResolver> {
    if robots == 1 {
        Ok(names.clone())
    } else {
        Ok(names.under(&format!("/robot_{i}"))?)
    }
}

pub async fn run(setup: NodeSetup, config: SimConfig, world: WorldSource, tap: Tap) -> Result<()> {
    // Robot i's episode stream and lidar noise are seeded `seed + i`.
    let mut sims = (0..u64::from(config.robots))
        .map(|i| {
            let mut sim = Simulator::from_source(
                world.clone(),
                config.seed.wrapping_add(i),
                config.physics_rate,
            )?;
            if let Some(s) = config.lidar_noise_stddev {
                sim.set_lidar_noise(s);
            }
            if !config.imperfect.is_perfect() {
                sim.set_imperfections(config.imperfect.clone(), config.control_period);
            }
            if let Some(mount) = config.lidar.mount {
                sim.set_lidar_mount(mount);
            }
            Ok(sim)
        })
        .collect::<Result<Vec<_>, sim_stub::EpisodeError>>()
        .context("world has no valid episode")?;
    let mapping = ros::service_mapping(&config.service_mapping)?;
    let with_movers = match &world {
        WorldSource::Fixed(w) => !w.spec.movers.is_empty(),
        WorldSource::PerEpisode(recipe) => recipe.moves(),
    };

    let context = middleware::Context::new(setup.domain_id)?;
    let mut node = ros::node(&context, &setup.names)?;
    let spinner = tokio::spawn(node.spinner().map_err(anyhow::Error::msg)?);

    let robots = (0..sims.len())
        .map(|i| {
            let names = robot_names(&setup.names, config.robots, i)?;
            Robot::new(
                &mut node,
                &names,
                &config,
                mapping,
                config.robots == 1,
                with_movers,
                &tap,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    for (i, (robot, sim)) in robots.iter().zip(sims.iter_mut()).enumerate() {
        robot.out.episode(sim, i);
        robot.out.map(sim);
        robot.out.goal(sim);
        robot.out.all(sim);
    }
    info!(
        episode = sims[0].episode().index,
        robots = robots.len(),
        "ready"
    );

    let mut stages = StageCounters::default();
    let mut drops = pernav_node::Drops::new("sim_stub input");
    // The streams borrow the subscriptions and servers: keep them in this block so all
    // can be dropped in order afterwards.
    {
        let events = futures::stream::select_all(
            robots
                .iter()
                .enumerate()
                .map(|(i, r)| Box::pin(r.events(i))),
        );
        pin_mut!(events);
        let shutdown = ros::shutdown_signal().fuse();
        pin_mut!(shutdown);

        // Each tick steps one physics period of sim time; ticks come faster than that in
        // wall time at a real-time factor above 1.
        let physics_period = Duration::from_secs_f64(1.0 / config.physics_rate);
        let mut physics = tokio::time::interval(physics_period.div_f64(config.real_time_factor));
        physics.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let realtime = config.mode == Mode::Realtime;
        // Each robot's lockstep period: the parameter's, until a reset request sets another.
        let mut periods = vec![config.control_period; sims.len()];
        // When each robot's next scan and odometry are due (realtime). Every publish of
        // everything (at start, after a reset) restarts both periods from that stamp: left
        // at the old schedule, the next physics tick published a second scan 0.02 s of sim
        // time after the reset's, off the 10 Hz a subscriber was promised.
        let due = |sim: &Simulator| {
            (
                sim.time() + 1.0 / config.effective_scan_rate(),
                sim.time() + 1.0 / config.odom_rate,
            )
        };
        let (mut next_scan, mut next_odom): (Vec<f64>, Vec<f64>) = sims.iter().map(due).unzip();

        loop {
            tokio::select! {
                _ = &mut shutdown => break,
                event = events.next() => match event {
                    Some(Event::Command(i, Some(twist))) => {
                        let (sim, out) = (&mut sims[i], &robots[i].out);
                        out.command(sim, &twist);
                        let velocity = Velocity { linear: twist.linear.x, angular: twist.angular.z };
                        // A non-finite command stops the robot (counted, logged at a bounded
                        // rate); a huge finite one is clamped to the drive limits.
                        if sim.set_command(velocity).is_err() {
                            drops.note("cmd_vel: non-finite (robot stopped)");
                        }
                        if !realtime {
                            let t = std::time::Instant::now();
                            sim.step(periods[i]);
                            let stepped = t.elapsed();
                            out.all(sim);
                            stages.record(stepped, t.elapsed() - stepped);
                        }
                    }
                    Some(Event::Command(_, None)) => drops.note("cmd_vel: undecodable sample"),
                    Some(Event::ResetWorld(i, id)) => {
                        sims[i].reset_world();
                        robots[i].out.all(&mut sims[i]);
                        (next_scan[i], next_odom[i]) = due(&sims[i]);
                        if let Err(e) = robots[i].reset_world.async_send_response(id, EmptyResponse::default()).await {
                            warn!("reset_world reply: {e:?}");
                        }
                    }
                    Some(Event::ResetSimulation(i, id)) => {
                        sims[i].reset_simulation();
                        robots[i].out.all(&mut sims[i]);
                        (next_scan[i], next_odom[i]) = due(&sims[i]);
                        if let Err(e) = robots[i].reset_simulation.async_send_response(id, EmptyResponse::default()).await {
                            warn!("reset_simulation reply: {e:?}");
                        }
                    }
                    Some(Event::ResetEpisode(i, id, request)) => {
                        let (sim, robot) = (&mut sims[i], &robots[i]);
                        let before = sim.world().spec.name.clone();
                        let (mut response, period) = match requested_period(&request) {
                            Ok(period) => (reset_episode(sim, &request), period),
                            Err(message) => (refused(sim, message), None),
                        };
                        if response.success {
                            // The client's period from this episode on (lockstep): the
                            // learner says its own, so nobody matches the two by hand.
                            if let Some(period) = period
                                && !realtime
                                && period != periods[i]
                            {
                                info!(robot = i, control_period = period, "lockstep period from the reset request");
                                periods[i] = period;
                                robot.out.scan_time.set(period as f32);
                                if !config.imperfect.is_perfect() {
                                    sim.set_imperfections(config.imperfect.clone(), period);
                                }
                            }
                            // A new world (gen:<family>): its map first, stamped with the
                            // episode's start, so a planner can tell it from the last one's;
                            // the reply says one comes.
                            robot.out.episode(sim, i);
                            if sim.world().spec.name != before {
                                robot.out.map(sim);
                                response.new_map = true;
                            }
                            robot.out.goal(sim);
                            robot.out.all(sim);
                            (next_scan[i], next_odom[i]) = due(sim);
                            debug!(robot = i, episode = response.episode, "new episode");
                        } else {
                            warn!(robot = i, "reset_episode refused: {}", response.message);
                        }
                        response.control_period = if realtime { 0.0 } else { periods[i] };
                        if let Err(e) = robot.reset_episode.async_send_response(id, response).await {
                            warn!("reset_episode reply: {e:?}");
                        }
                    }
                    None => break,
                },
                _ = physics.tick(), if realtime => {
                    for (i, (sim, robot)) in sims.iter_mut().zip(&robots).enumerate() {
                        let out = &robot.out;
                        sim.step(physics_period.as_secs_f64());
                        out.clock(sim);
                        let (scan_due, odom_due) = due(sim);
                        if sim.time() + 1e-9 >= next_odom[i] {
                            out.odom(sim);
                            next_odom[i] = odom_due;
                        }
                        if sim.time() + 1e-9 >= next_scan[i] {
                            out.scan(sim);
                            next_scan[i] = scan_due;
                        }
                    }
                }
            }
        }
    }
    drops.flush();
    info!("shutting down");
    stages.report();
    // Stop the robots in the worlds we leave, then dispose every DDS entity so peers see the
    // participant go rather than waiting for its lease to expire.
    for sim in &mut sims {
        let _ = sim.set_command(Velocity::default());
    }
    drop(robots);
    // Dropping the node tells the spinner to stop; its readers must go before the context.
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(1), spinner).await;
    drop(context);
    tokio::time::sleep(Duration::from_millis(50)).await;
    finish_recording(tap)
}

/// Closes the recording and says what it holds; a failed write is the node's error.
pub fn finish_recording(tap: Tap) -> Result<()> {
    if let Some((path, r)) = tap.finish()? {
        info!(
            messages = r.messages,
            episodes = r.episodes,
            dropped = r.dropped,
            bytes = r.bytes,
            "recorded {}",
            path.display()
        );
    }
    Ok(())
}
