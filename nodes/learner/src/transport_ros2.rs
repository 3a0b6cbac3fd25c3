//! The ROS 2 transport: `/cmd_vel` out, `/scan` + `/odom` in, episodes started through
//! `/sim_stub/reset_episode`. In lockstep it waits for the scan stamped after its command
//! (reliable QoS: one lost scan would stall the loop) and re-sends on timeout rather than
//! hang; a silent or restarted simulator makes it wait and warn, never learn from stale data.

use std::time::{Duration, Instant};

use pernav_msgs::{
    RosService,
    builtin_interfaces::Time,
    geometry_msgs::{Point, PoseStamped, Twist},
    nav_msgs::Odometry,
    pernav_msgs::{ResetEpisode, ResetEpisodeRequest, ResetEpisodeResponse},
    sensor_msgs::LaserScan,
};
use pernav_node::{
    NameResolver,
    names::to_ros2_name,
    ros::{self, COMMAND, LATCHED, RELIABLE_SUBSCRIBER, SERVICE},
};
use ros2_client::{Client, Publisher, Subscription};
use serde::{Deserialize, Serialize};

use crate::transport::{Sensed, Transport, TransportError};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// Episode reset service (pernav_msgs/srv/ResetEpisode).
    pub reset_service: String,
    /// `enhanced` (rmw_fastrtps) or `cyclone` (rmw_cyclonedds).
    pub service_mapping: String,
    /// Seconds to wait for the observation after a command before re-sending it.
    pub step_timeout: f64,
    /// Seconds to wait for the simulator (discovery, service replies) before warning again.
    pub wait_warn_every: f64,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            reset_service: "/sim_stub/reset_episode".into(),
            service_mapping: "enhanced".into(),
            step_timeout: 1.0,
            wait_warn_every: 5.0,
        }
    }
}

pub struct Ros2 {
    // Drop order (fields drop top to bottom): entities, the node (which tells its spinner
    // to stop), the runtime (ending the spinner and its readers), then the context.
    cmd: Publisher<Twist>,
    scans: Subscription<LaserScan>,
    odoms: Subscription<Odometry>,
    goals: Subscription<PoseStamped>,
    reset: Client<ResetEpisodeRequest, ResetEpisodeResponse>,
    node: ros2_client::Node,
    runtime: tokio::runtime::Runtime,
    _context: ros2_client::Context,
    config: Ros2Config,
    /// Stamp of the last observation handed out (nanoseconds of sim time).
    last_stamp: i64,
    /// Sim time per command, to tell a re-sent command's extra step from a stale scan.
    control_period: f64,
    /// Command-to-observation latency of every step, reported when the transport closes.
    latencies: Vec<Duration>,
    /// The current episode's goal; a different one on `goal_pose`, stamped after our
    /// reset, means another node started an episode.
    goal: Point,
    /// Sim time of our latest reset; goals stamped at or before it are stale (the
    /// transient-local sample of an earlier episode, or our own reset's).
    reset_stamp: i64,
}

impl Drop for Ros2 {
    fn drop(&mut self) {
        if self.latencies.is_empty() {
            return;
        }
        self.latencies.sort();
        let pct = |p: f64| self.latencies[((self.latencies.len() - 1) as f64 * p) as usize];
        tracing::info!(steps = self.latencies.len(), p50 = ?pct(0.5), p99 = ?pct(0.99), "command-to-scan latency over ROS 2");
    }
}

fn create<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> TransportError + '_ {
    move |e| TransportError::Reset(format!("creating {what}: {e:?}"))
}

impl Ros2 {
    /// Connects on `domain` with the learner's names (remaps and namespace applied).
    ///
    /// # Errors
    /// DDS entities cannot be created or a name is invalid.
    pub fn new(
        domain: u16,
        names: &NameResolver,
        config: Ros2Config,
        control_period: f64,
    ) -> Result<Self, TransportError> {
        // One worker keeps ros2-client's spinner (graph, discovery info) running while the
        // learner computes between calls.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .map_err(create("runtime"))?;
        let context = ros::context(domain).map_err(create("context"))?;
        let mut node = ros::node(&context, names).map_err(create("node"))?;
        let spinner = node.spinner().map_err(create("spinner"))?;
        runtime.spawn(spinner.spin());
        let scans = ros::subscription(&mut node, names, "scan", RELIABLE_SUBSCRIBER)
            .map_err(create("scan"))?;
        let odoms = ros::subscription(&mut node, names, "odom", RELIABLE_SUBSCRIBER)
            .map_err(create("odom"))?;
        let goals = ros::subscription(&mut node, names, "goal_pose", LATCHED)
            .map_err(create("goal_pose"))?;
        let cmd =
            ros::publisher(&mut node, names, "cmd_vel", COMMAND).map_err(create("cmd_vel"))?;
        let mapping =
            ros::service_mapping(&config.service_mapping).map_err(create("service mapping"))?;
        let reset = node
            .create_client::<ResetEpisodeRequest, ResetEpisodeResponse>(
                mapping,
                &to_ros2_name(
                    &names
                        .resolve(&config.reset_service)
                        .map_err(create("reset service name"))?,
                )
                .map_err(create("reset service name"))?,
                &ResetEpisode::type_name(),
                SERVICE,
                SERVICE,
            )
            .map_err(create("reset client"))?;
        Ok(Self {
            cmd,
            scans,
            odoms,
            goals,
            reset,
            node,
            _context: context,
            config,
            last_stamp: i64::MIN,
            control_period,
            runtime,
            latencies: Vec::new(),
            goal: Point::default(),
            reset_stamp: i64::MIN,
        })
    }

    /// The newest scan and odometry of one stamp, the odometry satisfying `fresh`, within
    /// `timeout`. Waits on the scan stream (event-driven; the simulator publishes odometry
    /// first, so it is there when its scan arrives).
    fn sense(&self, timeout: Duration, fresh: impl Fn(&Odometry) -> bool) -> Option<Sensed> {
        let deadline = Instant::now() + timeout;
        let mut odom: Option<Odometry> = None;
        let mut scan: Option<LaserScan> = None;
        loop {
            while let Ok(Some((o, _))) = self.odoms.take() {
                if fresh(&o) {
                    odom = Some(o);
                }
            }
            while let Ok(Some((s, _))) = self.scans.take() {
                scan = Some(s);
            }
            if let (Some(o), Some(s)) = (&odom, &scan)
                && s.header.stamp == o.header.stamp
            {
                return Some(Sensed {
                    scan: s.clone(),
                    odom: o.clone(),
                });
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            // Whichever arrives first; both streams are drained on the next pass.
            let arrived = self.runtime.block_on(async {
                tokio::time::timeout(left.min(Duration::from_millis(20)), async {
                    tokio::select! {
                        s = self.scans.async_take() => s.ok().map(|(s, _)| (Some(s), None)),
                        o = self.odoms.async_take() => o.ok().map(|(o, _)| (None, Some(o))),
                    }
                })
                .await
            });
            if let Ok(Some((s, o))) = arrived {
                if let Some(s) = s {
                    scan = Some(s);
                }
                if let Some(o) = o.filter(|o| fresh(o)) {
                    odom = Some(o);
                }
            }
        }
    }
}

fn nanos(t: Time) -> i64 {
    t.to_nanos()
}

impl Transport for Ros2 {
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError> {
        let request = ResetEpisodeRequest {
            random: true,
            use_seed: true,
            seed: episode_seed,
            ..Default::default()
        };
        let warn_every = Duration::from_secs_f64(self.config.wait_warn_every);
        loop {
            let reply = self.runtime.block_on(async {
                tokio::time::timeout(warn_every, async {
                    self.reset.wait_for_service(&self.node).await;
                    self.reset.async_call_service(request.clone()).await
                })
                .await
            });
            let response = match reply {
                Ok(Ok(r)) => r,
                Ok(Err(e)) => {
                    tracing::warn!("reset_episode call failed ({e:?}); retrying");
                    continue;
                }
                Err(_) => {
                    tracing::warn!(service = %self.config.reset_service, "simulator not answering; waiting");
                    continue;
                }
            };
            if !response.success {
                return Err(TransportError::Reset(response.message));
            }
            // Goals published before this reply belong to earlier episodes.
            while let Ok(Some(_)) = self.goals.take() {}
            self.goal = response.goal;
            let start = response.start.position;
            // The sim publishes the new start state before it replies; older samples are stale.
            let at_start = |o: &Odometry| {
                (o.pose.pose.position.x - start.x).abs() < 1e-9
                    && (o.pose.pose.position.y - start.y).abs() < 1e-9
            };
            // In lockstep nothing more is published until a command: a zero command gives
            // the start state again if the first samples were missed.
            let mut sensed =
                self.sense(Duration::from_secs_f64(self.config.step_timeout), at_start);
            if sensed.is_none() {
                let _ = self.cmd.publish(Twist::default());
                sensed = self.sense(Duration::from_secs_f64(self.config.step_timeout), at_start);
            }
            match sensed {
                Some(s) => {
                    self.last_stamp = nanos(s.odom.header.stamp);
                    self.reset_stamp = self.last_stamp;
                    return Ok((s, response.goal));
                }
                None => {
                    tracing::warn!("no observation of the new episode's start; resetting again")
                }
            }
        }
    }

    fn step(&mut self, command: &Twist) -> Result<Sensed, TransportError> {
        let timeout = Duration::from_secs_f64(self.config.step_timeout);
        let last = self.last_stamp;
        let period = (self.control_period * 1e9) as i64;
        let sent = Instant::now();
        for attempt in 0.. {
            if let Err(e) = self.cmd.publish(*command) {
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
                if stamp > last + period + period / 2 && attempt == 0 {
                    tracing::warn!(
                        "observation is {} ms after the last; the simulator stepped more than once",
                        (stamp - last) / 1_000_000
                    );
                }
                self.last_stamp = stamp;
                self.latencies.push(sent.elapsed());
                let mut changed = None;
                while let Ok(Some((g, _))) = self.goals.take() {
                    let p = g.pose.position;
                    if nanos(g.header.stamp) > self.reset_stamp
                        && p.x.is_finite()
                        && p.y.is_finite()
                        && ((p.x - self.goal.x).abs() > 1e-6 || (p.y - self.goal.y).abs() > 1e-6)
                    {
                        changed = Some(p);
                    }
                }
                if let Some(goal) = changed {
                    self.goal = goal;
                    return Err(TransportError::EpisodeChanged(Box::new((s, goal))));
                }
                return Ok(s);
            }
            if attempt % 5 == 0 {
                tracing::warn!(
                    attempt,
                    "no observation within {:.1} s of a command; re-sending",
                    timeout.as_secs_f64()
                );
            }
        }
        unreachable!("the loop above only exits by returning")
    }
}
