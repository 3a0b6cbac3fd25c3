//! Deployment: the greedy policy at a fixed control rate, goals from `/goal_pose` (what
//! RViz's "2D Goal Pose" publishes). A zero Twist goes out on exit, on reaching the goal,
//! and whenever scan or odometry have been silent for longer than `silence`. Managed
//! (`managed`), it is a lifecycle node ([`super::lifecycle`]): it loads the checkpoint on
//! configure and commands the robot only while active.

use std::time::{Duration, Instant};

use futures::{StreamExt, pin_mut};
use pernav_msgs::{
    geometry_msgs::{Point, PoseStamped, Twist},
    nav_msgs::Odometry,
    nav2_msgs::{FollowPath, FollowPathResult, NavigateToPose, NavigateToPoseResult, SpeedLimit},
    rosgraph_msgs::Clock,
    sensor_msgs::LaserScan,
    visualization_msgs::{Marker, MarkerArray},
};
use pernav_node::{
    NameResolver,
    middleware::GoalStatusEnum,
    ros::{
        self, CLOCK, COMMAND, LATCHED, RELIABLE_SUBSCRIBER, SENSOR_PUBLISHER, SENSOR_SUBSCRIBER,
    },
};

use crate::{
    Policy,
    config::TrainConfig,
    env::{
        History, Observation, RouteSource, ScanMemory, Trail,
        shield::Surroundings,
        tracker::{Track, Watch},
    },
    run::actions::{Asked, Goals},
    run::goals::{
        ACTIONS_EVERY, CONTROLLER_ID, FEEDBACK_EVERY, Failure, HOLD_LIMIT, Owner, Servers,
    },
    run::lifecycle::{Change, Managed, Primary, Step},
    run::live_params,
    run::planner::{Planned, RoutePlanner, grid_from_odom},
    run::speed_limit::SpeedCap,
    transport::{
        TransportError,
        route_topics::{NO_TRANSFORM, RouteTopics},
        sim_tick::SimTicker,
    },
};

/// How the drive loop is set up.
#[derive(Clone, Debug)]
pub struct DriveOptions {
    /// Time between commands (`None`: the control period the policy was trained with).
    pub period: Option<Duration>,
    /// Stop when scan or odometry are older than this.
    pub silence: Duration,
    /// A fixed goal instead of `/goal_pose`.
    pub goal: Option<Point>,
    /// Exit after reaching this many goals (0: run until SIGINT/SIGTERM).
    pub max_goals: u32,
    /// `--record` / `--foxglove`: what arrived and what was sent.
    pub tap: pernav_node::Tap,
    /// Track movers on the live scan (returns the world file's map does not explain) and
    /// publish the tracks on `tracks`.
    pub track_movers: bool,
    /// A lifecycle node: unconfigured until `configure` loads the policy, commanding the
    /// robot only while active.
    pub managed: bool,
    /// `speed_scale`: the fraction of each command sent (a live parameter).
    pub speed_scale: f64,
}

/// Loads the policy and the configuration it drives under: at the start, or at each
/// `configure` of a managed node.
pub type Load<'a> = dyn FnMut() -> Result<(Box<dyn Policy>, TrainConfig), String> + 'a;

/// How one configured stretch of driving ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum End {
    /// `cleanup`: back to unconfigured, the policy dropped.
    Cleanup,
    /// A signal, `shutdown`, or the last goal of `max_goals`.
    Exit,
}

type Shutdown = std::pin::Pin<Box<dyn std::future::Future<Output = ()> + Send>>;

/// The next lifecycle change asked for; never, for a node that is not managed.
async fn next_change(managed: &mut Option<&mut Managed>) -> Option<Change> {
    match managed {
        Some(m) => m.next().await,
        None => std::future::pending().await,
    }
}

/// The tracker on the live scan (for `--track-movers`, the shield's `movers` or the
/// observation's `tracks`), and where its tracks go.
struct LiveTracker {
    watch: Watch,
    world: sim_stub::World,
    /// `--track-movers`: `/tracks`.
    publisher: Option<pernav_node::middleware::Publisher<MarkerArray>>,
}

impl LiveTracker {
    /// One scan (placed in the base frame) with the odometry of the same moment: the
    /// tracks updated and published in the odometry's frame, stamped with the scan's time.
    fn on_scan(&mut self, scan: &LaserScan, odom: &Odometry) {
        if !self.watch.see(scan, odom, &self.world) {
            return;
        }
        let header = pernav_msgs::std_msgs::Header {
            stamp: scan.header.stamp,
            frame_id: odom.header.frame_id.clone(),
        };
        if let Some(publisher) = &self.publisher {
            let _ = publisher.publish(tracks_markers(&header, self.watch.tracker.tracks()));
        }
    }
}

/// A DELETEALL, then per track a cylinder at its position (id: the track's) and an arrow of
/// its velocity over one second (namespace `velocities`).
fn tracks_markers<'a>(
    header: &pernav_msgs::std_msgs::Header,
    tracks: impl Iterator<Item = &'a Track>,
) -> MarkerArray {
    use pernav_msgs::{
        geometry_msgs::{Pose, Quaternion, Vector3},
        std_msgs::ColorRGBA,
    };
    let colour = ColorRGBA {
        r: 0.1,
        g: 0.6,
        b: 1.0,
        a: 0.8,
    };
    let mut markers = vec![Marker {
        header: header.clone(),
        ns: "tracks".into(),
        action: Marker::DELETEALL,
        pose: Pose {
            orientation: Quaternion::from_yaw(0.0),
            ..Default::default()
        },
        ..Default::default()
    }];
    for t in tracks {
        let [x, y] = t.position();
        let [vx, vy] = t.velocity();
        let at = Pose {
            position: Point { x, y, z: 0.25 },
            orientation: Quaternion::from_yaw(0.0),
        };
        markers.push(Marker {
            header: header.clone(),
            ns: "tracks".into(),
            id: t.id as i32,
            kind: Marker::CYLINDER,
            action: Marker::ADD,
            pose: at,
            scale: Vector3 {
                x: 2.0 * t.radius,
                y: 2.0 * t.radius,
                z: 0.5,
            },
            color: colour,
            ..Default::default()
        });
        markers.push(Marker {
            header: header.clone(),
            ns: "velocities".into(),
            id: t.id as i32,
            kind: Marker::ARROW,
            action: Marker::ADD,
            pose: Pose {
                orientation: Quaternion::from_yaw(0.0),
                ..Default::default()
            },
            points: vec![
                Point { x, y, z: 0.5 },
                Point {
                    x: x + vx,
                    y: y + vy,
                    z: 0.5,
                },
            ],
            scale: Vector3 {
                x: 0.03,
                y: 0.06,
                z: 0.0,
            },
            color: colour,
            ..Default::default()
        });
    }
    MarkerArray { markers }
}

fn stamp_ns(t: &pernav_msgs::builtin_interfaces::Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

#[derive(Debug, thiserror::Error)]
#[error("drive: {0}")]
pub struct DriveError(String);

fn err(e: impl std::fmt::Debug) -> DriveError {
    DriveError(format!("{e:?}"))
}

/// Runs the policy until a signal (or `max_goals` goals, or a managed node's shutdown).
///
/// # Errors
/// DDS entities cannot be created, or (not managed) the policy cannot be loaded.
pub async fn drive(
    load: &mut Load<'_>,
    domain: u16,
    names: &NameResolver,
    options: DriveOptions,
) -> Result<u32, DriveError> {
    let context = pernav_node::middleware::Context::new(domain).map_err(err)?;
    // The parameters `ros2 param` sees: a managed node lists its defaults until configure
    // loads the checkpoint's; one that is not loads it first.
    let mut first = None;
    let declared = if options.managed {
        live_params::values(
            &TrainConfig::profile(crate::config::Profile::Paper),
            options.speed_scale,
        )
    } else {
        let (policy, config) = load().map_err(DriveError)?;
        let declared = live_params::values(&config, options.speed_scale);
        first = Some((policy, config));
        declared
    };
    let staged = live_params::Staged::default();
    let mut node =
        ros::node_with(&context, names, live_params::options(declared, &staged)).map_err(err)?;
    staged.clear();
    let spinner = tokio::spawn(node.spinner().map_err(err)?);
    let mut managed = if options.managed {
        // rmw_fastrtps' service mapping, as rclpy and nav2_lifecycle_manager on it expect.
        Some(
            Managed::serve(&mut node, names, ros2_client::dds::ServiceMapping::Enhanced)
                .map_err(DriveError)?,
        )
    } else {
        None
    };
    let mut shutdown: Shutdown = Box::pin(ros::shutdown_signal());
    let mut reached = 0u32;
    match (managed.as_mut(), first) {
        (None, Some((policy, config))) => {
            run(
                &*policy,
                &config,
                &mut node,
                names,
                &options,
                None,
                &mut shutdown,
                &mut reached,
            )
            .await?;
        }
        (None, None) => unreachable!("an unmanaged drive loads before the node exists"),
        // Unconfigured: only configure or shutdown lead on.
        (Some(m), _) => loop {
            let change = tokio::select! {
                _ = &mut shutdown => break,
                change = m.next() => change,
            };
            let Some(change) = change else { break };
            let Some((step, reply)) = m.begin(change) else {
                continue;
            };
            match step {
                Step::Configure => match load().and_then(|(policy, config)| {
                    staged
                        .set_all(&node, live_params::values(&config, options.speed_scale))
                        .map(|()| (policy, config))
                }) {
                    Ok((policy, config)) => {
                        m.finish(step, true);
                        let _ = reply.send(true);
                        let end = run(
                            &*policy,
                            &config,
                            &mut node,
                            names,
                            &options,
                            Some(&mut *m),
                            &mut shutdown,
                            &mut reached,
                        )
                        .await?;
                        if end == End::Exit {
                            break;
                        }
                    }
                    Err(why) => {
                        tracing::warn!("lifecycle: configure failed, staying unconfigured: {why}");
                        m.finish(step, false);
                        let _ = reply.send(false);
                    }
                },
                // Only configure and shutdown leave unconfigured.
                _ => {
                    m.finish(step, true);
                    let _ = reply.send(true);
                    break;
                }
            }
        },
    }
    if let Some(m) = managed {
        m.close().await;
    }
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(1), spinner).await;
    drop(context);
    Ok(reached)
}

/// Drives with one loaded policy until the stretch ends (see [`End`]); a managed node
/// comes in inactive and commands the robot only while active.
#[allow(clippy::too_many_arguments)]
async fn run(
    agent: &dyn Policy,
    trained: &TrainConfig,
    node: &mut pernav_node::middleware::Node,
    names: &NameResolver,
    options: &DriveOptions,
    mut managed: Option<&mut Managed>,
    shutdown: &mut Shutdown,
    reached: &mut u32,
) -> Result<End, DriveError> {
    let node = &mut *node;
    // What live parameters change while driving (`ros2 param set`), over the checkpoint's.
    let mut config = trained.clone();
    let mut cap = SpeedCap {
        scale: options.speed_scale,
        ..SpeedCap::default()
    };
    let period = options
        .period
        .unwrap_or_else(|| Duration::from_secs_f64(config.control_period));
    // Waypoint observations need a route to each new goal: on the world file, `/map` or
    // `/plan` (route.source).
    let planner = RoutePlanner::new(&config).map_err(err)?;
    let mut planned: Option<(Point, Planned)> = None;
    let scans =
        ros::subscription::<LaserScan>(node, names, "scan", SENSOR_SUBSCRIBER).map_err(err)?;
    let odoms =
        ros::subscription::<Odometry>(node, names, "odom", RELIABLE_SUBSCRIBER).map_err(err)?;
    let goals = ros::subscription::<PoseStamped>(node, names, "goal_pose", LATCHED).map_err(err)?;
    // With `use_sim_time` a control period is one of `/clock`.
    let clock = config
        .use_sim_time
        .then(|| ros::subscription::<Clock>(node, names, "clock", CLOCK).map_err(err))
        .transpose()?;
    let cmd = ros::publisher::<Twist>(node, names, "cmd_vel", COMMAND).map_err(err)?;
    // Goals as Nav2's servers take them: rmw_fastrtps' service mapping, as rclpy and
    // nav2_simple_commander on it expect.
    let mapping = ros2_client::dds::ServiceMapping::Enhanced;
    let mut navigate = Goals::<NavigateToPose>::serve(node, names, "navigate_to_pose", mapping)
        .map_err(DriveError)?;
    let mut follow =
        Goals::<FollowPath>::serve(node, names, "follow_path", mapping).map_err(DriveError)?;
    let limits = ros::subscription::<SpeedLimit>(node, names, "speed_limit", RELIABLE_SUBSCRIBER)
        .map_err(err)?;
    let mut tracking = if options.track_movers || config.tracks_movers() {
        let world = sim_stub::World::load(&config.world).map_err(|e| {
            let by = if options.track_movers {
                "--track-movers"
            } else if config.shield.movers {
                "shield.movers"
            } else {
                "observation.tracks"
            };
            DriveError(format!(
                "{by} tells movers from walls by the world file: {e}"
            ))
        })?;
        let publisher = options
            .track_movers
            .then(|| ros::publisher::<MarkerArray>(node, names, "tracks", SENSOR_PUBLISHER))
            .transpose()
            .map_err(err)?;
        Some(LiveTracker {
            watch: Watch::new(config.tracker.clone()),
            world,
            publisher,
        })
    } else {
        None
    };
    let mut topics = RouteTopics::new(node, names, config.route.source).map_err(err)?;
    let tap = &options.tap;
    let name = |n: &str| names.resolve(n).map_err(err);
    let (scan_topic, odom_topic, goal_topic, cmd_topic) = (
        name("scan")?,
        name("odom")?,
        name("goal_pose")?,
        name("cmd_vel")?,
    );
    // Sim (or robot) time of the newest odometry: commands carry no stamp of their own.
    let now_ns = std::cell::Cell::new(0i64);
    let send = |twist: Twist| {
        tap.log(&cmd_topic, &COMMAND, now_ns.get(), &twist);
        let _ = cmd.publish(twist);
    };
    // Where the drive to the current goal began: (goal number, start time, goal).
    let mut toward: Option<(u32, i64, Point)> = None;

    let end = {
        let (scan_stream, odom_stream, goal_stream) = (
            scans.async_stream(),
            odoms.async_stream(),
            goals.async_stream(),
        );
        pin_mut!(scan_stream, odom_stream, goal_stream);
        // In sim time the loop looks at `/clock` often and acts once a period of it passed.
        let mut tick = tokio::time::interval(if clock.is_some() {
            period.min(Duration::from_millis(5))
        } else {
            period
        });
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut sim_tick = SimTicker::new(period);
        let mut sim_now = None::<i64>;
        let mut scan: Option<(LaserScan, Instant)> = None;
        let mut odom: Option<(Odometry, Instant)> = None;
        let mut goal = options.goal;
        // The goal's frame (RViz sends `map`; empty: odom), placed by TF at each tick.
        let mut goal_frame = String::new();
        // Who gave the goal (an action goal hears how it ends), since when, how long it has
        // been held, and how far it is (along the route when there is one).
        let mut owner = if goal.is_some() {
            Owner::Fixed
        } else {
            Owner::None
        };
        let mut accepted_at = Instant::now();
        let mut held_since: Option<Instant> = None;
        let mut progress: Option<f64> = None;
        let mut last_feedback = Instant::now();
        let mut servers = Servers {
            navigate: &mut navigate,
            follow: &mut follow,
        };
        // The action servers and `speed_limit` are looked at this often; a cancel stops the
        // robot within it.
        let mut actions_tick = tokio::time::interval(ACTIONS_EVERY);
        actions_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        // The same input rules as training (transport::guard).
        let mut guard = crate::transport::guard::InputGuard::new(config.observation.sectors);
        let mut stopped = true;
        // A managed node commands the robot only while active.
        let mut active = managed.as_ref().is_none_or(|m| m.at == Primary::Active);
        let mut end = End::Exit;
        // The stacked observations toward the current goal, and the last command sent.
        let mut history: Option<(Point, History)> = None;
        let mut trail: Option<(Point, Trail)> = None;
        let mut scan_memory: Option<(Point, ScanMemory)> = None;
        let mut last_command: Option<i64> = None;
        // A recurrent policy's state, and the goal it has run toward (restarted as the stack is).
        let mut memory = vec![0.0f32; agent.memory_width()];
        let mut memory_goal: Option<Point> = None;
        // Why the robot is held (said once each time it changes).
        let mut holding: Option<String> = None;
        let stop = |stopped: &mut bool| {
            if !*stopped {
                send(Twist::default());
                *stopped = true;
            }
        };
        loop {
            tokio::select! {
                _ = &mut *shutdown => break,
                Some(change) = next_change(&mut managed) => {
                    let Some(m) = managed.as_deref_mut() else { continue };
                    let Some((step, reply)) = m.begin(change) else { continue };
                    // Deactivating, cleaning up or shutting down leaves the robot at rest, and
                    // ends the action goal it drove to.
                    if step != Step::Activate {
                        stop(&mut stopped);
                        if owner.is_action() {
                            servers.end(owner, GoalStatusEnum::Aborted, Some(Failure::Other), "the node was deactivated");
                            let _ = topics.follow(None);
                            goal = None;
                            owner = Owner::None;
                        }
                    }
                    active = step == Step::Activate;
                    m.finish(step, true);
                    let _ = reply.send(true);
                    match step {
                        Step::Cleanup => { end = End::Cleanup; break }
                        Step::Shutdown => break,
                        _ => {}
                    }
                }
                Some(Ok((s, _))) = scan_stream.next() => {
                    tap.log(&scan_topic, &SENSOR_SUBSCRIBER, stamp_ns(&s.header.stamp), &s);
                    if let Some(s) = guard.scan(s) {
                        if let (Some(t), Some((o, _))) = (&mut tracking, &odom) {
                            let mut placed = s.clone();
                            config.scan_filter.apply(&mut placed);
                            topics.place_scan(&mut placed, &o.child_frame_id);
                            t.on_scan(&placed, o);
                        }
                        scan = Some((s, Instant::now()));
                    }
                }
                Some(Ok((o, _))) = odom_stream.next() => {
                    now_ns.set(stamp_ns(&o.header.stamp));
                    tap.log(&odom_topic, &RELIABLE_SUBSCRIBER, now_ns.get(), &o);
                    if let Some(o) = guard.odom(o) {
                        odom = Some((o, Instant::now()));
                    }
                }
                Some(Ok((g, _))) = goal_stream.next() => {
                    if options.goal.is_none() && g.pose.position.x.is_finite() && g.pose.position.y.is_finite() {
                        tracing::info!(x = g.pose.position.x, y = g.pose.position.y, frame = g.header.frame_id, "new goal");
                        tap.log(&goal_topic, &LATCHED, now_ns.get(), &g);
                        // As bt_navigator takes /goal_pose: a new goal, preempting an action's.
                        servers.end(owner, GoalStatusEnum::Aborted, Some(Failure::Preempted), "preempted by a goal on goal_pose");
                        let _ = topics.follow(None);
                        goal = Some(g.pose.position);
                        goal_frame = g.header.frame_id;
                        owner = Owner::Topic;
                        (held_since, progress) = (None, None);
                    }
                }
                _ = actions_tick.tick() => {
                    for asked in servers.navigate.poll(active) {
                        match asked {
                            Asked::Goal(id, g) => {
                                let p = g.pose.pose.position;
                                if !(p.x.is_finite() && p.y.is_finite()) {
                                    let why = "goal field `pose.pose.position`: not finite";
                                    tracing::warn!("navigate_to_pose: {why}");
                                    servers.end(Owner::Navigate(id), GoalStatusEnum::Aborted, Some(Failure::Other), why);
                                    continue;
                                }
                                tracing::info!(x = p.x, y = p.y, frame = g.pose.header.frame_id, "navigate_to_pose: new goal");
                                servers.end(owner, GoalStatusEnum::Aborted, Some(Failure::Preempted), "preempted by a newer goal");
                                let _ = topics.follow(None);
                                goal = Some(p);
                                goal_frame = g.pose.header.frame_id;
                                owner = Owner::Navigate(id);
                                (accepted_at, held_since, progress) = (Instant::now(), None, None);
                            }
                            Asked::Cancel(ids) => {
                                for id in ids {
                                    if owner == Owner::Navigate(id) {
                                        stop(&mut stopped);
                                        (goal, owner) = (None, Owner::None);
                                        tracing::info!("navigate_to_pose: canceled, robot stopped");
                                    }
                                    servers.end(Owner::Navigate(id), GoalStatusEnum::Canceled, None, "");
                                }
                            }
                        }
                    }
                    for asked in servers.follow.poll(active) {
                        match asked {
                            Asked::Goal(id, g) => {
                                let refused = if !g.controller_id.is_empty() && g.controller_id != CONTROLLER_ID {
                                    Some((Failure::Controller, format!("goal field `controller_id`: {:?} is not a controller here (\"\" or {CONTROLLER_ID:?})", g.controller_id)))
                                } else {
                                    topics.follow(Some(&g.path)).err().map(|e| (Failure::Path, format!("goal field `path`: {e}")))
                                };
                                if let Some((failure, why)) = refused {
                                    tracing::warn!("follow_path: {why}");
                                    servers.end(Owner::Follow(id), GoalStatusEnum::Aborted, Some(failure), &why);
                                    continue;
                                }
                                let end = g.path.poses.last().map(|p| p.pose.position);
                                tracing::info!(poses = g.path.poses.len(), frame = g.path.header.frame_id, "follow_path: new path");
                                // A new path replaces the one followed (Nav2's replanning),
                                // the robot driving on.
                                let why = if matches!(owner, Owner::Follow(_)) { "replaced by a newer path" } else { "preempted by a newer goal" };
                                servers.end(owner, GoalStatusEnum::Aborted, Some(Failure::Preempted), why);
                                goal = end;
                                goal_frame = g.path.header.frame_id;
                                if !matches!(owner, Owner::Follow(_)) {
                                    accepted_at = Instant::now();
                                }
                                owner = Owner::Follow(id);
                                (held_since, progress) = (None, None);
                            }
                            Asked::Cancel(ids) => {
                                for id in ids {
                                    if owner == Owner::Follow(id) {
                                        stop(&mut stopped);
                                        let _ = topics.follow(None);
                                        (goal, owner) = (None, Owner::None);
                                        tracing::info!("follow_path: canceled, robot stopped");
                                    }
                                    servers.end(Owner::Follow(id), GoalStatusEnum::Canceled, None, "");
                                }
                            }
                        }
                    }
                    while let Ok(Some((limit, _))) = limits.take() {
                        match cap.set_limit(&limit, config.actions.top_speed()) {
                            Ok(()) => tracing::info!(ratio = cap.ratio(), "speed limit"),
                            Err(why) => tracing::warn!("{why}"),
                        }
                    }
                    if last_feedback.elapsed() >= FEEDBACK_EVERY {
                        last_feedback = Instant::now();
                        if let (Some((o, _)), Some(given)) = (&odom, goal) {
                            let p = o.pose.pose.position;
                            let distance = progress.unwrap_or_else(|| (given.x - p.x).hypot(given.y - p.y));
                            let speed = o.twist.twist.linear.x.hypot(o.twist.twist.linear.y);
                            servers.feedback(owner, o, distance, speed, accepted_at.elapsed());
                        }
                    }
                }
                _ = tick.tick() => {
                    if let Some(clock) = &clock {
                        while let Ok(Some((c, _))) = clock.take() {
                            sim_now = Some(stamp_ns(&c.clock));
                        }
                        let Some(now) = sim_now else { continue };
                        if !sim_tick.due(now) {
                            continue;
                        }
                        sim_tick.advance(now);
                    }
                    if !active {
                        continue;
                    }
                    live_params::read(node, &mut config, &mut cap.scale);
                    let Some(given) = goal else { stop(&mut stopped); continue };
                    let fresh = |t: Instant| t.elapsed() <= options.silence;
                    let (Some((s, ts)), Some((o, to))) = (&scan, &odom) else { stop(&mut stopped); continue };
                    if !fresh(*ts) || !fresh(*to) {
                        if !stopped {
                            tracing::warn!("scan or odometry silent for more than {:?}: stopping", options.silence);
                        }
                        stop(&mut stopped);
                        continue;
                    }
                    let position = o.pose.pose.position;
                    let odom_frame = o.header.frame_id.clone();
                    let mut placed = s.clone();
                    config.scan_filter.apply(&mut placed);
                    topics.place_scan(&mut placed, &o.child_frame_id);
                    let s = &placed;
                    // The goal in odom, and a route to it when the policy follows one.
                    let ready = topics
                        .to_odom(&goal_frame, given, &odom_frame)
                        .map_err(|e| format!("goal: {e}"))
                        .and_then(|target| {
                            // Only the waypoint feature needs a route here: the reward's
                            // geodesic progress is training's, and a lidar-only policy
                            // drives with no map at all.
                            if config.observation.waypoint {
                                // A path to follow is the route, whatever route.source says.
                                let source = if matches!(owner, Owner::Follow(_)) { RouteSource::Plan } else { planner.source() };
                                route_to(&planner, source, &mut topics, &mut planned, (given, target), position, &odom_frame)?;
                            }
                            Ok(target)
                        })
                        .and_then(|target| {
                            let map = planned.as_ref().map(|(_, p)| &p.route);
                            Observation::with_map(s, o, target, &config.observation, map)
                                .map(|observation| (target, observation))
                                .map_err(|e| format!("unusable observation: {e}"))
                        });
                    let (target, mut observation) = match ready {
                        Ok(ready) => ready,
                        Err(why) => {
                            stop(&mut stopped);
                            // An action goal held too long ends, with the reason.
                            if owner.is_action() && held_since.get_or_insert_with(Instant::now).elapsed() >= HOLD_LIMIT {
                                tracing::warn!("{}: aborted after {HOLD_LIMIT:?} held: {why}", owner.action());
                                let failure = if why.contains(NO_TRANSFORM) { Failure::Tf } else if why.contains("plan field") { Failure::Path } else { Failure::Other };
                                servers.end(owner, GoalStatusEnum::Aborted, Some(failure), &why);
                                let _ = topics.follow(None);
                                (goal, owner, held_since, holding) = (None, Owner::None, None, None);
                                continue;
                            }
                            if holding.as_deref() != Some(why.as_str()) {
                                tracing::warn!("holding the robot: {why}");
                                holding = Some(why);
                            }
                            continue;
                        }
                    };
                    held_since = None;
                    if holding.take().is_some() {
                        tracing::info!("route planned: driving");
                    }
                    progress = Some(match &planned {
                        Some((g, p)) if *g == given && config.observation.waypoint => p.route.at([position.x, position.y]),
                        _ => (target.x - position.x).hypot(target.y - position.y),
                    });
                    // The trail is the way driven toward this goal, one position a period
                    // as in training; a new goal starts a new one.
                    if config.observation.trail > 0 {
                        if !matches!(&trail, Some((g, _)) if *g == given) {
                            trail = Some((given, Trail::default()));
                        }
                        if let Some((_, t)) = &mut trail {
                            observation.features.extend(t.observe(o, &config.observation));
                        }
                    }
                    // So is what the lidar has hit toward it.
                    if config.observation.scan_memory > 0 {
                        if !matches!(&scan_memory, Some((g, _)) if *g == given) {
                            scan_memory = Some((given, ScanMemory::default()));
                        }
                        if let Some((_, m)) = &mut scan_memory {
                            observation.features.extend(m.observe(s, o, &config.observation));
                        }
                    }
                    // And the movers tracked on the live scan (the tracker runs on every scan).
                    if config.observation.tracks > 0 {
                        let tracks = tracking.as_ref().map_or(&[][..], |t| t.watch.around());
                        observation.features.extend(config.observation.track_features(tracks));
                    }
                    // The stack runs on while the robot drives to one goal; a stop or a new
                    // goal starts it afresh, as an episode's start does.
                    if config.observation.history > 1 {
                        match (&mut history, last_command) {
                            (Some((g, h)), Some(a)) if *g == given && !stopped => h.push(
                                crate::env::history::scaled_action(&config.actions, &config.observation, a),
                                &observation.features,
                            ),
                            _ => history = Some((given, History::start(config.observation.history, &observation.features))),
                        }
                        if let Some((_, h)) = &history {
                            observation.features = h.features();
                        }
                    }
                    if toward.is_none_or(|(_, _, g)| g != given) {
                        toward = Some((*reached, now_ns.get(), given));
                    }
                    if observation.goal_distance < config.reward.goal_distance {
                        stop(&mut stopped);
                        if let Some((index, start_ns, g)) = toward.take() {
                            tap.episode(std::collections::BTreeMap::from([
                                ("robot".to_string(), "0".to_string()),
                                ("index".to_string(), index.to_string()),
                                ("outcome".to_string(), "goal".to_string()),
                                ("start_ns".to_string(), start_ns.to_string()),
                                ("end_ns".to_string(), now_ns.get().to_string()),
                                ("goal".to_string(), format!("[{}, {}]", g.x, g.y)),
                            ]));
                        }
                        *reached += 1;
                        tracing::info!(reached = *reached, "goal reached");
                        servers.end(owner, GoalStatusEnum::Succeeded, None, "");
                        let _ = topics.follow(None);
                        (goal, owner, progress) = (None, Owner::None, None);
                        if options.max_goals > 0 && *reached >= options.max_goals {
                            break;
                        }
                        continue;
                    }
                    // A stop left the robot at rest; else it may still run the last command.
                    let last = if stopped { None } else { last_command };
                    let tracks = tracking.as_ref().map_or(&[][..], |t| t.watch.around());
                    let around = Surroundings { scan: s, last, tracks };
                    let allowed = config.shield_masks(false, [around]);
                    if memory_goal != Some(given) || stopped {
                        memory.fill(0.0);
                        memory_goal = Some(given);
                    }
                    let action = agent.greedy_batch_within(&observation.features, &mut memory, allowed.as_deref())[0];
                    last_command = Some(action);
                    send(cap.apply(config.actions.twist(action)));
                    stopped = false;
                }
            }
        }
        // Always leave the robot at rest (a managed node that was never active sent
        // nothing, and sends nothing now).
        if active || !stopped {
            send(Twist::default());
        }
        // Goals still open end with the node's driving.
        servers.end(
            owner,
            GoalStatusEnum::Aborted,
            Some(Failure::Other),
            "drive stopped",
        );
        servers
            .navigate
            .end_all(GoalStatusEnum::Aborted, NavigateToPoseResult::default);
        servers
            .follow
            .end_all(GoalStatusEnum::Aborted, FollowPathResult::default);
        guard.drops.flush();
        tokio::time::sleep(Duration::from_millis(50)).await;
        end
    };
    drop((cmd, scans, odoms, goals, topics, clock, tracking, limits));
    drop((navigate, follow));
    Ok(end)
}

/// Keeps `planned` a route to the goal on the newest map or plan: plans again for a new
/// goal or a new map or plan, follows a new map → odom. The goal is `(given, target)`: as
/// given in its own frame (what tells one goal from the next, however a localiser moves
/// map → odom), and where it is in odom now.
///
/// # Errors
/// Why no route can be followed now (no map or plan yet, an invalid one, a frame TF does
/// not reach, a start or goal in a cell that is not free), for the robot to stop on.
fn route_to(
    planner: &RoutePlanner,
    source: RouteSource,
    topics: &mut RouteTopics,
    planned: &mut Option<(Point, Planned)>,
    (given, target): (Point, Point),
    position: Point,
    odom_frame: &str,
) -> Result<(), String> {
    let same_goal = planned.as_ref().is_some_and(|(g, _)| *g == given);
    let text = |e: TransportError| e.to_string();
    match source {
        RouteSource::World => {
            if planner.world_free(target) == Some(false) {
                return Err(format!(
                    "the goal ({:.2}, {:.2}) is not in the world file's free space (in an \
                     obstacle, too near one for the robot, or outside the bounds)",
                    target.x, target.y
                ));
            }
            if !same_goal {
                *planned = planner.on_world(target).map(|p| (given, p));
            }
        }
        RouteSource::Map => {
            let Some(map) = topics.map(odom_frame).map_err(text)? else {
                return Err("no map on /map yet (route.source: map)".into());
            };
            match planned {
                Some((_, p)) if same_goal && p.version == Some(map.version) => {
                    p.route.relocate(grid_from_odom(&map));
                }
                _ => {
                    let p = planner.on_map(&map, position, target).map_err(text)?;
                    *planned = Some((given, p));
                }
            }
        }
        RouteSource::Plan => {
            let Some(plan) = topics.plan(odom_frame).map_err(text)? else {
                return Err("no plan on /plan yet (route.source: plan)".into());
            };
            match planned {
                Some((_, p)) if same_goal && p.version == Some(plan.version) => {
                    p.route.relocate(plan.frame_from_odom);
                }
                _ => match planner.on_plan(&plan, target) {
                    Some(p) => *planned = Some((given, p)),
                    None if same_goal => {}
                    None => {
                        return Err(format!(
                            "the newest /plan does not end at the goal ({:.2}, {:.2})",
                            target.x, target.y
                        ));
                    }
                },
            }
        }
    }
    Ok(())
}
