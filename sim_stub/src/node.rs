//! The ROS 2 shell: topics, services and the stepping loop.

use std::time::Duration;

use anyhow::{Context as _, Result};
use futures::{FutureExt, StreamExt, pin_mut};
use pernav_msgs::{
    RosService,
    geometry_msgs::PoseStamped,
    geometry_msgs::{Pose, Twist},
    nav_msgs::Odometry,
    pernav_msgs::{ResetEpisode, ResetEpisodeRequest, ResetEpisodeResponse},
    rosgraph_msgs::Clock,
    sensor_msgs::LaserScan,
    std_srvs::{Empty, EmptyResponse},
};
use pernav_node::{
    NodeSetup,
    names::to_ros2_name,
    ros::{self, CLOCK, COMMAND, LATCHED, SENSOR_PUBLISHER, SERVICE},
};
use ros2_client::{Node, Publisher};
use sim_stub::{
    Pose2, Simulator, Velocity, World,
    messages::{self, Frames},
};
use tracing::{info, warn};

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
    clock: Publisher<Clock>,
    goal: Publisher<PoseStamped>,
    frames: Frames,
    scan_time: f32,
}

impl Outputs {
    fn clock(&self, sim: &Simulator) {
        if let Err(e) = self.clock.publish(Clock {
            clock: messages::stamp(sim),
        }) {
            warn!("publishing /clock: {e:?}");
        }
    }
    fn odom(&self, sim: &Simulator) {
        if let Err(e) = self.odom.publish(messages::odometry(sim, &self.frames)) {
            warn!("publishing odometry: {e:?}");
        }
    }
    fn scan(&self, sim: &mut Simulator) {
        if let Err(e) = self
            .scan
            .publish(messages::scan(sim, &self.frames, self.scan_time))
        {
            warn!("publishing scan: {e:?}");
        }
    }
    fn goal(&self, sim: &Simulator) {
        if let Err(e) = self.goal.publish(messages::goal(sim, &self.frames)) {
            warn!("publishing goal: {e:?}");
        }
    }
    /// Everything, stamped with the current sim time (after a step or a reset).
    /// Odometry before the scan: a lockstep client waits for the scan and then finds the
    /// odometry of the same stamp already there.
    fn all(&self, sim: &mut Simulator) {
        self.odom(sim);
        self.scan(sim);
        self.clock(sim);
    }
}

fn server<S: RosService>(
    node: &mut Node,
    setup: &NodeSetup,
    mapping: ros2_client::ServiceMapping,
    name: &str,
) -> Result<ros2_client::Server<S::Request, S::Response>> {
    let resolved = setup.names.resolve(name)?;
    node.create_server::<S::Request, S::Response>(
        mapping,
        &to_ros2_name(&resolved)?,
        &S::type_name(),
        SERVICE,
        SERVICE,
    )
    .map_err(|e| anyhow::anyhow!("creating service {resolved}: {e:?}"))
}

fn pose2(pose: &Pose) -> Pose2 {
    Pose2 {
        x: pose.position.x,
        y: pose.position.y,
        yaw: pose.orientation.yaw(),
    }
}

/// Handles `~/reset_episode`; on refusal the world is untouched.
fn reset_episode(sim: &mut Simulator, request: &ResetEpisodeRequest) -> ResetEpisodeResponse {
    let result = if request.random {
        sim.reset_episode_random(request.use_seed.then_some(request.seed))
    } else {
        let q = request.start.orientation;
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
            return ResetEpisodeResponse {
                success: false,
                message: format!("start.orientation is not a unit quaternion (norm {norm})"),
                episode: sim.episode().index,
                ..Default::default()
            };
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
    };
    match result {
        Ok(_) => current(true, String::new()),
        Err(e) => current(false, e.to_string()),
    }
}

pub async fn run(setup: NodeSetup, config: SimConfig, mut world: World) -> Result<()> {
    if let Some(s) = config.lidar_noise_stddev {
        world.spec.lidar.noise_stddev = s;
    }
    let mut sim = Simulator::new(world, config.seed, config.physics_rate)
        .context("world has no valid episode")?;
    let mapping = ros::service_mapping(&config.service_mapping)?;

    let context = ros::context(setup.domain_id)?;
    let mut node = ros::node(&context, &setup.names)?;
    let spinner = tokio::spawn(node.spinner().map_err(|e| anyhow::anyhow!("{e:?}"))?.spin());

    let names = &setup.names;
    let out = Outputs {
        scan: ros::publisher(&mut node, names, "scan", SENSOR_PUBLISHER)?,
        odom: ros::publisher(&mut node, names, "odom", SENSOR_PUBLISHER)?,
        clock: ros::publisher(&mut node, names, "/clock", CLOCK)?,
        goal: ros::publisher(&mut node, names, "goal_pose", LATCHED)?,
        frames: Frames {
            odom: config.odom_frame.clone(),
            base: config.base_frame.clone(),
            scan: config.scan_frame.clone(),
        },
        scan_time: match config.mode {
            Mode::Realtime => (1.0 / config.scan_rate) as f32,
            Mode::Lockstep => config.control_period as f32,
        },
    };
    let cmd_sub = ros::subscription::<Twist>(&mut node, names, "cmd_vel", COMMAND)?;
    let reset_world_srv = server::<Empty>(&mut node, &setup, mapping, "reset_world")?;
    let reset_sim_srv = server::<Empty>(&mut node, &setup, mapping, "reset_simulation")?;
    let reset_episode_srv = server::<ResetEpisode>(&mut node, &setup, mapping, "~/reset_episode")?;

    out.goal(&sim);
    out.all(&mut sim);
    info!(episode = sim.episode().index, "ready");

    let mut stages = StageCounters::default();
    let mut drops = pernav_node::Drops::new("sim_stub input");
    // The streams borrow the subscription and servers: keep them in this block so all
    // can be dropped in order afterwards.
    {
        let commands = cmd_sub.async_stream();
        let world_requests = reset_world_srv.receive_request_stream();
        let sim_requests = reset_sim_srv.receive_request_stream();
        let episode_requests = reset_episode_srv.receive_request_stream();
        pin_mut!(commands, world_requests, sim_requests, episode_requests);
        let shutdown = ros::shutdown_signal().fuse();
        pin_mut!(shutdown);

        let physics_period = Duration::from_secs_f64(1.0 / config.physics_rate);
        let mut physics = tokio::time::interval(physics_period);
        physics.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let realtime = config.mode == Mode::Realtime;
        let (mut next_scan, mut next_odom) = (0.0f64, 0.0f64);

        loop {
            tokio::select! {
                _ = &mut shutdown => break,
                command = commands.next() => match command {
                    Some(Ok((twist, _))) => {
                        let velocity = Velocity { linear: twist.linear.x, angular: twist.angular.z };
                        // A non-finite command stops the robot (counted, logged at a bounded
                        // rate); a huge finite one is clamped to the drive limits.
                        if sim.set_command(velocity).is_err() {
                            drops.note("cmd_vel: non-finite (robot stopped)");
                        }
                        if !realtime {
                            let t = std::time::Instant::now();
                            sim.step(config.control_period);
                            let stepped = t.elapsed();
                            out.all(&mut sim);
                            stages.record(stepped, t.elapsed() - stepped);
                        }
                    }
                    Some(Err(_)) => drops.note("cmd_vel: undecodable sample"),
                    None => break,
                },
                _ = physics.tick(), if realtime => {
                    sim.step(physics_period.as_secs_f64());
                    out.clock(&sim);
                    if sim.time() + 1e-9 >= next_odom {
                        out.odom(&sim);
                        next_odom = sim.time() + 1.0 / config.odom_rate;
                    }
                    if sim.time() + 1e-9 >= next_scan {
                        out.scan(&mut sim);
                        next_scan = sim.time() + 1.0 / config.scan_rate;
                    }
                }
                request = world_requests.next() => if let Some(Ok((id, _))) = request {
                    sim.reset_world();
                    out.all(&mut sim);
                    if let Err(e) = reset_world_srv.async_send_response(id, EmptyResponse::default()).await {
                        warn!("reset_world reply: {e:?}");
                    }
                },
                request = sim_requests.next() => if let Some(Ok((id, _))) = request {
                    sim.reset_simulation();
                    (next_scan, next_odom) = (0.0, 0.0);
                    out.all(&mut sim);
                    if let Err(e) = reset_sim_srv.async_send_response(id, EmptyResponse::default()).await {
                        warn!("reset_simulation reply: {e:?}");
                    }
                },
                request = episode_requests.next() => if let Some(Ok((id, request))) = request {
                    let response = reset_episode(&mut sim, &request);
                    if response.success {
                        out.goal(&sim);
                        out.all(&mut sim);
                        info!(episode = response.episode, "new episode");
                    } else {
                        warn!("reset_episode refused: {}", response.message);
                    }
                    if let Err(e) = reset_episode_srv.async_send_response(id, response).await {
                        warn!("reset_episode reply: {e:?}");
                    }
                },
            }
        }
    }
    drops.flush();
    info!("shutting down");
    stages.report();
    // Stop the robot in the world we leave, then dispose every DDS entity so peers see the
    // participant go rather than waiting for its lease to expire.
    let _ = sim.set_command(Velocity::default());
    drop((
        out,
        cmd_sub,
        reset_world_srv,
        reset_sim_srv,
        reset_episode_srv,
    ));
    // Dropping the node tells the spinner to stop; its readers must go before the context.
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(1), spinner).await;
    drop(context);
    tokio::time::sleep(Duration::from_millis(50)).await;
    Ok(())
}
