//! `--record` / `--foxglove` for `learner train`, `eval` and `actor`: a transport that
//! hands everything passing through it to a [`Tap`] — the scans and odometry received, the
//! commands sent, goals, the TF of each pose, and where the simulator is in-process (or
//! the `/map` came over ROS 2) the map, the world's obstacles and its movers. Each episode
//! ends with an `episode` metadata record saying how it ended.

use std::collections::BTreeMap;

use pernav_msgs::{
    geometry_msgs::{Point, Pose, PoseStamped, Twist},
    nav_msgs::Path,
    rosgraph_msgs::Clock,
    std_msgs::Header,
    tf2_msgs::TFMessage,
};
use pernav_node::{
    Tap,
    ros::{CLOCK, COMMAND, LATCHED, MAP, SENSOR_PUBLISHER, TF},
};
use sim_stub::{
    Pose2,
    messages::{self, Frames},
};

use super::{Located, Sensed, Transport, TransportError};

/// A transport whose traffic goes to a tap as well, under `prefix` (`/robot_i` when a run
/// has several environments, else none).
pub struct Recording<T> {
    inner: T,
    tap: Tap,
    robot: usize,
    prefix: String,
    frames: Frames,
    /// Sim time of the newest state, for the commands that carry no stamp.
    time_ns: i64,
    map_version: Option<u64>,
    world: String,
    episode: Option<Started>,
    episodes: u64,
    /// Log times start here: one past where the last episode ended, so a new episode that
    /// starts at the instant the last one ended (a reset takes no sim time) never shares a
    /// log time with it.
    floor_ns: i64,
    /// The episode's path so far (`trajectory`, nav_msgs/Path in odom): live every step,
    /// recorded once at the episode's end.
    trail: Vec<PoseStamped>,
    /// Each topic's full name under `prefix`, made once.
    topics: Vec<(&'static str, String)>,
}

const TOPICS: [&str; 10] = [
    "trajectory",
    "odom",
    "tf",
    "scan",
    "movers",
    "obstacles",
    "tf_static",
    "map",
    "goal_pose",
    "cmd_vel",
];

struct Started {
    seed: u64,
    start_ns: i64,
    start: [f64; 3],
    goal: [f64; 2],
}

impl<T: Transport> Recording<T> {
    pub fn new(inner: T, tap: Tap, robot: usize, robots: usize) -> Self {
        let prefix = if robots > 1 {
            format!("/robot_{robot}")
        } else {
            String::new()
        };
        Self {
            inner,
            tap,
            robot,
            topics: TOPICS.map(|n| (n, format!("{prefix}/{n}"))).to_vec(),
            prefix,
            frames: Frames::default(),
            time_ns: 0,
            map_version: None,
            world: String::new(),
            episode: None,
            episodes: 0,
            floor_ns: 0,
            trail: Vec::new(),
        }
    }

    fn topic(&self, name: &'static str) -> &str {
        self.topics
            .iter()
            .find(|(n, _)| *n == name)
            .map_or("", |(_, t)| t.as_str())
    }

    /// A state as sim_stub would have published it: odometry, its TF, the scan, the clock
    /// and (in-process) the movers.
    fn sensed(&mut self, sensed: &Sensed) {
        let stamp = &sensed.odom.header.stamp;
        let t =
            (i64::from(stamp.sec) * 1_000_000_000 + i64::from(stamp.nanosec)).max(self.floor_ns);
        self.time_ns = t;
        let tap = &self.tap;
        tap.log(self.topic("odom"), &SENSOR_PUBLISHER, t, &sensed.odom);
        let p = &sensed.odom.pose.pose;
        let pose = Pose2 {
            x: p.position.x,
            y: p.position.y,
            yaw: p.orientation.yaw(),
        };
        let tf = TFMessage {
            transforms: vec![
                messages::transform(*stamp, &self.frames.odom, &self.frames.base, pose),
                messages::transform(
                    *stamp,
                    &self.frames.base,
                    &sensed.scan.header.frame_id,
                    Pose2::default(),
                ),
            ],
        };
        tap.log(self.topic("tf"), &TF, t, &tf);
        tap.log(self.topic("scan"), &SENSOR_PUBLISHER, t, &sensed.scan);
        self.trail.push(PoseStamped {
            header: Header::new(*stamp, self.frames.odom.clone()),
            pose: sensed.odom.pose.pose,
        });
        if tap.is_live() {
            tap.log_live(self.topic("trajectory"), &LATCHED, t, &self.trajectory());
        }
        if self.prefix.is_empty() {
            tap.log("/clock", &CLOCK, t, &Clock { clock: *stamp });
        }
        if let Some(sim) = self.inner.simulator()
            && !sim.movers().is_empty()
        {
            let movers = messages::movers(sim, &self.frames);
            tap.log(self.topic("movers"), &SENSOR_PUBLISHER, t, &movers);
        }
    }

    fn trajectory(&self) -> Path {
        Path {
            header: self
                .trail
                .last()
                .map(|p| p.header.clone())
                .unwrap_or_default(),
            poses: self.trail.clone(),
        }
    }

    /// The map and the world's obstacles, when they are new.
    fn world(&mut self) {
        let t = self.time_ns;
        let stamp = pernav_msgs::builtin_interfaces::Time::from_nanos(t);
        if let Some(sim) = self.inner.simulator()
            && sim.world().spec.name != self.world
        {
            self.world.clone_from(&sim.world().spec.name);
            let obstacles = messages::obstacles(sim.world(), &self.frames, stamp);
            self.tap.log(self.topic("obstacles"), &MAP, t, &obstacles);
            let frames = messages::tf_static(sim, &self.frames);
            self.tap.log(self.topic("tf_static"), &MAP, t, &frames);
        }
        if let Ok(Some(Located { version, value, .. })) = self.inner.map()
            && self.map_version != Some(version)
        {
            self.map_version = Some(version);
            let mut map = (*value).clone();
            if map.frame_id.is_empty() {
                map.frame_id.clone_from(&self.frames.map);
            }
            self.tap.log(self.topic("map"), &MAP, t, &map.to_msg(stamp));
        }
    }
}

impl<T: Transport> Transport for Recording<T> {
    fn reset(&mut self, episode_seed: u64) -> Result<(Sensed, Point), TransportError> {
        let (sensed, goal) = self.inner.reset(episode_seed)?;
        self.trail.clear();
        self.sensed(&sensed);
        self.world();
        let p = &sensed.odom.pose.pose;
        self.episode = Some(Started {
            seed: episode_seed,
            start_ns: self.time_ns,
            start: [p.position.x, p.position.y, p.orientation.yaw()],
            goal: [goal.x, goal.y],
        });
        let message = PoseStamped {
            header: Header::new(sensed.odom.header.stamp, self.frames.odom.clone()),
            pose: Pose {
                position: goal,
                ..Pose::default()
            },
        };
        self.tap
            .log(self.topic("goal_pose"), &LATCHED, self.time_ns, &message);
        Ok((sensed, goal))
    }

    fn send(&mut self, command: &Twist) -> Result<(), TransportError> {
        self.inner.send(command)?;
        self.tap
            .log(self.topic("cmd_vel"), &COMMAND, self.time_ns, command);
        Ok(())
    }

    fn receive(&mut self) -> Result<Sensed, TransportError> {
        let sensed = self.inner.receive()?;
        self.sensed(&sensed);
        Ok(sensed)
    }

    fn movers(&self) -> Vec<[f64; 2]> {
        self.inner.movers()
    }

    fn map(&mut self) -> Result<Option<Located<sim_stub::world::OccupancyMap>>, TransportError> {
        self.inner.map()
    }

    fn plan(&mut self) -> Result<Option<Located<crate::env::PlannedPath>>, TransportError> {
        self.inner.plan()
    }

    fn simulator(&self) -> Option<&sim_stub::Simulator> {
        self.inner.simulator()
    }

    fn ended(&mut self, outcome: &str) {
        let Some(e) = self.episode.take() else { return };
        let path = self.trajectory();
        self.tap
            .log(self.topic("trajectory"), &LATCHED, self.time_ns, &path);
        let fields = [
            ("robot", self.robot.to_string()),
            ("index", self.episodes.to_string()),
            ("seed", e.seed.to_string()),
            ("outcome", outcome.to_string()),
            ("start_ns", e.start_ns.to_string()),
            ("end_ns", self.time_ns.to_string()),
            ("world", self.world.clone()),
            (
                "start",
                format!("[{}, {}, {}]", e.start[0], e.start[1], e.start[2]),
            ),
            ("goal", format!("[{}, {}]", e.goal[0], e.goal[1])),
            ("prefix", self.prefix.clone()),
        ];
        self.episodes += 1;
        self.floor_ns = self.time_ns + 1;
        self.tap.episode(
            fields
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect::<BTreeMap<_, _>>(),
        );
    }
}
