//! The simulator's state as ROS 2 messages. Shared by the node and by the learner's
//! in-process transport, so both see byte-identical scans and odometry.

use pernav_msgs::{
    builtin_interfaces::Time,
    geometry_msgs::{
        Point, Pose, PoseStamped, PoseWithCovariance, Quaternion, Transform, TransformStamped,
        Twist, TwistWithCovariance, Vector3,
    },
    nav_msgs::Odometry,
    sensor_msgs::LaserScan,
    std_msgs::{ColorRGBA, Header},
    tf2_msgs::TFMessage,
    visualization_msgs::{Marker, MarkerArray},
};

use crate::{
    Simulator, World,
    kinematics::Pose2,
    world::spec::{Obstacle, Wall},
};

/// Frame ids of the published messages (REP 105: map → odom → base_footprint → base_scan).
#[derive(Clone, Debug)]
pub struct Frames {
    pub map: String,
    pub odom: String,
    pub base: String,
    pub scan: String,
}

impl Default for Frames {
    fn default() -> Self {
        Self {
            map: "map".into(),
            odom: "odom".into(),
            base: "base_footprint".into(),
            scan: "base_scan".into(),
        }
    }
}

pub fn stamp(sim: &Simulator) -> Time {
    Time::from_nanos(sim.time_ns())
}

/// A LaserScan of the current pose; `ranges` is scratch reused between calls.
pub fn scan(sim: &mut Simulator, frames: &Frames, scan_time: f32) -> LaserScan {
    let spec = sim.lidar().spec.clone();
    let mut ranges = Vec::with_capacity(spec.beams as usize);
    sim.scan_into(&mut ranges);
    LaserScan {
        header: Header::new(stamp(sim), frames.scan.clone()),
        angle_min: spec.angle_min as f32,
        angle_max: spec.angle_max() as f32,
        angle_increment: spec.angle_increment() as f32,
        time_increment: 0.0,
        scan_time,
        range_min: spec.range_min as f32,
        range_max: spec.range_max as f32,
        ranges,
        intensities: Vec::new(),
    }
}

/// The movers where they are now, in the map frame: a DELETEALL first (a new world may
/// have fewer), then a cylinder or box per mover, 0.5 m tall. Ground truth for viewers.
pub fn movers(sim: &Simulator, frames: &Frames) -> MarkerArray {
    let header = Header::new(stamp(sim), frames.map.clone());
    let clear = Marker {
        header: header.clone(),
        ns: "movers".into(),
        action: Marker::DELETEALL,
        pose: pose(Pose2::default()),
        ..Default::default()
    };
    let markers = sim.movers().iter().enumerate().map(|(i, m)| {
        let [hx, hy] = m.spec.half_extents();
        let p = m.position();
        let mut at = pose(Pose2 {
            x: p[0],
            y: p[1],
            yaw: 0.0,
        });
        at.position.z = 0.25;
        Marker {
            header: header.clone(),
            ns: "movers".into(),
            id: i as i32,
            kind: if m.spec.circle.is_some() {
                Marker::CYLINDER
            } else {
                Marker::CUBE
            },
            action: Marker::ADD,
            pose: at,
            scale: Vector3 {
                x: 2.0 * hx,
                y: 2.0 * hy,
                z: 0.5,
            },
            color: ColorRGBA {
                r: 1.0,
                g: 0.5,
                b: 0.0,
                a: 0.8,
            },
            ..Default::default()
        }
    });
    MarkerArray {
        markers: std::iter::once(clear).chain(markers).collect(),
    }
}

/// The world's walls and obstacles in the map frame, for viewers (`/map` is what planners
/// read): walls as one line list, boxes and discs as solids 0.5 m tall, polygons as
/// closed outlines.
pub fn obstacles(world: &World, frames: &Frames, stamp: Time) -> MarkerArray {
    let header = Header::new(stamp, frames.map.clone());
    let grey = ColorRGBA {
        r: 0.4,
        g: 0.4,
        b: 0.45,
        a: 1.0,
    };
    let point = |p: [f64; 2]| Point {
        x: p[0],
        y: p[1],
        z: 0.0,
    };
    let marker = |id: usize, kind: i32, at: Pose, scale: Vector3, points: Vec<Point>| Marker {
        header: header.clone(),
        ns: "obstacles".into(),
        id: id as i32,
        kind,
        action: Marker::ADD,
        pose: at,
        scale,
        color: grey,
        points,
        ..Default::default()
    };
    let line = Vector3 {
        x: 0.03,
        y: 0.0,
        z: 0.0,
    };
    let mut walls = Vec::new();
    for wall in &world.spec.walls {
        let corners: &[[f64; 2]] = match wall {
            Wall::Segment(s) => s,
            Wall::Polyline(p) => p,
        };
        for pair in corners.windows(2) {
            walls.extend([point(pair[0]), point(pair[1])]);
        }
    }
    let mut markers = vec![Marker {
        header: header.clone(),
        ns: "obstacles".into(),
        action: Marker::DELETEALL,
        pose: pose(Pose2::default()),
        ..Default::default()
    }];
    markers.push(marker(
        0,
        Marker::LINE_LIST,
        pose(Pose2::default()),
        line,
        walls,
    ));
    for (i, obstacle) in world.spec.obstacles.iter().enumerate() {
        let id = i + 1;
        let solid = |centre: [f64; 2], yaw: f64| {
            let mut at = pose(Pose2 {
                x: centre[0],
                y: centre[1],
                yaw,
            });
            at.position.z = 0.25;
            at
        };
        markers.push(match obstacle {
            Obstacle::Box { center, size, yaw } => marker(
                id,
                Marker::CUBE,
                solid(*center, *yaw),
                Vector3 {
                    x: size[0],
                    y: size[1],
                    z: 0.5,
                },
                vec![],
            ),
            Obstacle::Circle { center, radius } => marker(
                id,
                Marker::CYLINDER,
                solid(*center, 0.0),
                Vector3 {
                    x: 2.0 * radius,
                    y: 2.0 * radius,
                    z: 0.5,
                },
                vec![],
            ),
            Obstacle::Polygon { points } => marker(
                id,
                Marker::LINE_STRIP,
                pose(Pose2::default()),
                line,
                points
                    .iter()
                    .chain(points.first())
                    .map(|p| point(*p))
                    .collect(),
            ),
        });
    }
    MarkerArray { markers }
}

pub fn pose(p: Pose2) -> Pose {
    Pose::planar(p.x, p.y, p.yaw)
}

/// Odometry: pose in `odom`, twist in `base_footprint` (ground truth, zero covariance).
pub fn odometry(sim: &Simulator, frames: &Frames) -> Odometry {
    let v = sim.velocity();
    Odometry {
        header: Header::new(stamp(sim), frames.odom.clone()),
        child_frame_id: frames.base.clone(),
        pose: PoseWithCovariance {
            pose: pose(sim.odom_pose()),
            covariance: [0.0; 36],
        },
        twist: TwistWithCovariance {
            twist: Twist::planar(v.linear, v.angular),
            covariance: [0.0; 36],
        },
    }
}

/// The current episode's goal, as RViz's "2D Goal Pose" would publish it.
pub fn goal(sim: &Simulator, frames: &Frames) -> PoseStamped {
    let g = sim.episode().goal;
    PoseStamped {
        header: Header::new(stamp(sim), frames.odom.clone()),
        pose: Pose {
            position: Point {
                x: g[0],
                y: g[1],
                z: 0.0,
            },
            ..Pose::default()
        },
    }
}

/// `parent` → `child` as a planar transform.
pub fn transform(stamp: Time, parent: &str, child: &str, p: Pose2) -> TransformStamped {
    let (s, c) = (0.5 * p.yaw).sin_cos();
    TransformStamped {
        header: Header::new(stamp, parent),
        child_frame_id: child.into(),
        transform: Transform {
            translation: Vector3 {
                x: p.x,
                y: p.y,
                z: 0.0,
            },
            rotation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            },
        },
    }
}

/// What `/tf_static` carries: map → odom, the identity (the simulator's odometry is
/// ground truth, so no localisation corrects it), and base_footprint → base_scan, where
/// the lidar is mounted (as robot_state_publisher publishes a URDF's fixed joints).
pub fn tf_static(sim: &Simulator, frames: &Frames) -> TFMessage {
    let [x, y, z, yaw] = sim.lidar().spec.mount;
    let mut mount = transform(
        Time::default(),
        &frames.base,
        &frames.scan,
        Pose2 { x, y, yaw },
    );
    mount.transform.translation.z = z;
    TFMessage {
        transforms: vec![
            transform(Time::default(), &frames.map, &frames.odom, Pose2::default()),
            mount,
        ],
    }
}

/// What `/tf` carries at each step: odom → base_footprint (the robot's pose).
pub fn tf(sim: &Simulator, frames: &Frames) -> TFMessage {
    TFMessage {
        transforms: vec![transform(
            stamp(sim),
            &frames.odom,
            &frames.base,
            sim.odom_pose(),
        )],
    }
}
