//! Movers seen by the lidar alone, as a practitioner's dynamic planner tracks them: the
//! scan's returns that the static map does not explain are cut into clusters where
//! neighbouring returns lie apart (range segmentation, as leg and people detectors on 2-D
//! lidars do), each cluster becomes one measurement at the centre of the disc its arc
//! suggests, and a constant-velocity Kalman filter per track follows them, associated
//! greedily by nearest predicted position within a gate. Nothing here reads the simulator:
//! the classical planner that predicts (`A* + DWA, tracked`) gets only what a robot has.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

/// How clusters are cut and tracks kept (`tracker.*`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Neighbouring returns further apart than this start a new cluster, metres.
    pub cluster_gap: f64,
    /// A cluster wider than this is a wall the map does not have, not a mover, metres.
    pub max_width: f64,
    /// A return within this of the map's obstacles is the map's, metres ...
    pub map_margin: f64,
    /// ... plus this much per metre of its range: a lidar whose error grows with range (the
    /// LDS-01's ±5 % beyond 0.5 m) scatters a far wall's returns further off the map than a
    /// near one's. 0: a fixed margin.
    pub range_margin: f64,
    /// A measurement further than this from a track's prediction starts a new track, metres.
    pub gate: f64,
    /// White-noise acceleration of the constant-velocity model, m/s².
    pub acceleration_noise: f64,
    /// Standard deviation of a cluster's centre, metres.
    pub measurement_noise: f64,
    /// Hits before a track counts; misses in a row before it is dropped.
    pub confirm: u32,
    pub drop_after: u32,
}

impl TrackerConfig {
    /// # Errors
    /// The first field out of range, named.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("cluster_gap", self.cluster_gap, false),
            ("max_width", self.max_width, false),
            ("map_margin", self.map_margin, true),
            ("range_margin", self.range_margin, true),
            ("gate", self.gate, false),
            ("acceleration_noise", self.acceleration_noise, false),
            ("measurement_noise", self.measurement_noise, false),
        ];
        for (name, v, zero_ok) in fields {
            let ok = v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) && v <= 10.0;
            if !ok {
                let range = if zero_ok { "[0, 10]" } else { "(0, 10]" };
                return Err(format!("`tracker.{name}` must be in {range}, got {v}"));
            }
        }
        if self.confirm == 0 || self.drop_after == 0 {
            return Err("`tracker.confirm` and `tracker.drop_after` must be at least 1".into());
        }
        Ok(())
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            cluster_gap: 0.12,
            max_width: 0.8,
            map_margin: 0.08,
            range_margin: 0.0,
            gate: 0.5,
            acceleration_noise: 1.0,
            measurement_noise: 0.03,
            confirm: 2,
            drop_after: 3,
        }
    }
}

/// One followed mover: position and velocity in the odom frame with their covariance.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    pub id: u32,
    /// `[x, y, vx, vy]`.
    pub state: Vector4<f64>,
    covariance: Matrix4<f64>,
    /// Its apparent radius (half its widest cluster), metres.
    pub radius: f64,
    pub hits: u32,
    misses: u32,
}

impl Track {
    pub fn position(&self) -> [f64; 2] {
        [self.state[0], self.state[1]]
    }

    pub fn velocity(&self) -> [f64; 2] {
        [self.state[2], self.state[3]]
    }

    /// Where it will be `dt` seconds on at constant velocity.
    pub fn predict(&self, dt: f64) -> [f64; 2] {
        [
            self.state[0] + dt * self.state[2],
            self.state[1] + dt * self.state[3],
        ]
    }
}

impl Track {
    /// As seen from a robot at `at` (odom frame): in its base frame, x ahead.
    pub fn relative_to(&self, at: sim_stub::kinematics::Pose2) -> RelativeTrack {
        let (s, c) = (-at.yaw).sin_cos();
        let rotate = |[x, y]: [f64; 2]| [c * x - s * y, s * x + c * y];
        RelativeTrack {
            position: rotate([self.state[0] - at.x, self.state[1] - at.y]),
            velocity: rotate(self.velocity()),
            radius: self.radius,
        }
    }
}

/// A confirmed track in the robot's base frame at the moment of the scan (x ahead): what
/// the shield and the observation, which reason in that frame, take of the tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelativeTrack {
    pub position: [f64; 2],
    /// The mover's own velocity (not relative to the robot's), turned into the base frame.
    pub velocity: [f64; 2],
    pub radius: f64,
}

impl RelativeTrack {
    /// Where it will be `dt` seconds on at constant velocity.
    pub fn predict(&self, dt: f64) -> [f64; 2] {
        [
            self.position[0] + dt * self.velocity[0],
            self.position[1] + dt * self.velocity[1],
        ]
    }
}

/// The tracker over one robot's scans, timed by their stamps (sim time or wall time
/// alike), with the confirmed tracks as the robot saw them at the last scan.
#[derive(Clone, Debug, Default)]
pub struct Watch {
    pub tracker: Tracker,
    last_ns: Option<i64>,
    around: Vec<RelativeTrack>,
}

impl Watch {
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            tracker: Tracker::new(config),
            ..Self::default()
        }
    }

    /// One scan (placed in the base frame) with the odometry of the same moment, the static
    /// `world` telling movers from walls. Returns whether it was new (a scan not later than
    /// the last changes nothing).
    pub fn see(
        &mut self,
        scan: &pernav_msgs::sensor_msgs::LaserScan,
        odom: &pernav_msgs::nav_msgs::Odometry,
        world: &sim_stub::World,
    ) -> bool {
        let now = scan.header.stamp.to_nanos();
        let dt = match self.last_ns {
            Some(last) if now > last => (now - last) as f64 * 1e-9,
            Some(_) => return false,
            // The first scan only starts tracks: there is nothing to predict yet.
            None => 0.0,
        };
        self.last_ns = Some(now);
        let p = &odom.pose.pose;
        let at = sim_stub::kinematics::Pose2 {
            x: p.position.x,
            y: p.position.y,
            yaw: p.orientation.yaw(),
        };
        self.tracker.observe(scan, at, world, dt);
        self.around = self.tracker.tracks().map(|t| t.relative_to(at)).collect();
        true
    }

    /// The confirmed tracks at the last scan, in the robot's base frame then.
    pub fn around(&self) -> &[RelativeTrack] {
        &self.around
    }
}

/// A cluster of returns: the centre of the disc its arc suggests, and that disc's radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cluster {
    pub centre: [f64; 2],
    pub radius: f64,
}

/// Cuts `points` (returns in beam order, seen from `sensor`) into clusters, keeping those no
/// wider than `max_width`. The arc a lidar sees of a disc is its near half, whose points
/// average 2r/π short of the centre: the centre is that far beyond their mean.
pub fn clusters(points: &[[f64; 2]], sensor: [f64; 2], config: &TrackerConfig) -> Vec<Cluster> {
    let mut out = vec![];
    let mut start = 0;
    for end in 1..=points.len() {
        let split = end == points.len() || {
            let (a, b) = (points[end - 1], points[end]);
            (a[0] - b[0]).hypot(a[1] - b[1]) > config.cluster_gap
        };
        if !split {
            continue;
        }
        let run = &points[start..end];
        start = end;
        let width = run
            .first()
            .zip(run.last())
            .map_or(0.0, |(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]));
        if width > config.max_width {
            continue;
        }
        let n = run.len() as f64;
        let mean = [
            run.iter().map(|p| p[0]).sum::<f64>() / n,
            run.iter().map(|p| p[1]).sum::<f64>() / n,
        ];
        let radius = 0.5 * width;
        let (dx, dy) = (mean[0] - sensor[0], mean[1] - sensor[1]);
        let d = dx.hypot(dy).max(1e-9);
        let push = 2.0 * radius / std::f64::consts::PI;
        out.push(Cluster {
            centre: [mean[0] + push * dx / d, mean[1] + push * dy / d],
            radius,
        });
    }
    // A full scan's first and last runs are one cluster where they meet behind the robot;
    // kept apart, it is two nearby measurements, which the gate then treats as one.
    out
}

/// Tracks over successive scans.
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    pub config: TrackerConfig,
    tracks: Vec<Track>,
    next_id: u32,
}

impl Tracker {
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            config,
            tracks: vec![],
            next_id: 0,
        }
    }

    /// Forgets every track (a new episode).
    pub fn clear(&mut self) {
        self.tracks.clear();
    }

    /// The confirmed tracks.
    pub fn tracks(&self) -> impl Iterator<Item = &Track> {
        let confirm = self.config.confirm;
        self.tracks.iter().filter(move |t| t.hits >= confirm)
    }

    /// One scan from a robot at `at` (odom frame), `dt` seconds after the last: its returns
    /// that `world`'s obstacles do not explain (within `map_margin`), clustered in beam
    /// order, then [`Self::update`].
    pub fn observe(
        &mut self,
        scan: &pernav_msgs::sensor_msgs::LaserScan,
        at: sim_stub::kinematics::Pose2,
        world: &sim_stub::World,
        dt: f64,
    ) {
        let (margin, per_metre) = (self.config.map_margin, self.config.range_margin);
        let unexplained: Vec<[f64; 2]> = super::scan_memory::returns(scan, at.x, at.y, at.yaw)
            .filter(|&p| {
                let range = (p[0] - at.x).hypot(p[1] - at.y);
                world.distance_to_obstacles(p) > margin + per_metre * range
            })
            .collect();
        let seen = clusters(&unexplained, [at.x, at.y], &self.config);
        self.update(&seen, dt);
    }

    /// One scan's clusters, `dt` seconds after the last: predict every track, associate
    /// (nearest pairs first, within the gate), correct, start tracks for what is left and
    /// drop tracks missed too often.
    pub fn update(&mut self, measured: &[Cluster], dt: f64) {
        let c = &self.config;
        // x' = F x, P' = F P Fᵀ + Q (constant velocity, white-noise acceleration).
        let f = Matrix4::new(
            1.0, 0.0, dt, 0.0, //
            0.0, 1.0, 0.0, dt, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0,
        );
        let q = c.acceleration_noise.powi(2);
        let (dt2, dt3, dt4) = (dt * dt, dt.powi(3) / 2.0, dt.powi(4) / 4.0);
        let noise = q * Matrix4::new(
            dt4, 0.0, dt3, 0.0, //
            0.0, dt4, 0.0, dt3, //
            dt3, 0.0, dt2, 0.0, //
            0.0, dt3, 0.0, dt2,
        );
        for t in &mut self.tracks {
            t.state = f * t.state;
            t.covariance = f * t.covariance * f.transpose() + noise;
        }
        let mut pairs: Vec<(f64, usize, usize)> = vec![];
        for (i, t) in self.tracks.iter().enumerate() {
            for (j, m) in measured.iter().enumerate() {
                let d = (t.state[0] - m.centre[0]).hypot(t.state[1] - m.centre[1]);
                if d <= c.gate {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut track_used, mut measure_used) =
            (vec![false; self.tracks.len()], vec![false; measured.len()]);
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let r = Matrix2::identity() * c.measurement_noise.powi(2);
        for (_, i, j) in pairs {
            if track_used[i] || measure_used[j] {
                continue;
            }
            (track_used[i], measure_used[j]) = (true, true);
            let t = &mut self.tracks[i];
            let z = Vector2::new(measured[j].centre[0], measured[j].centre[1]);
            // K = P Hᵀ (H P Hᵀ + R)⁻¹; x += K (z − H x); P = (I − K H) P.
            let s = h * t.covariance * h.transpose() + r;
            let Some(s_inv) = s.try_inverse() else {
                continue;
            };
            let k = t.covariance * h.transpose() * s_inv;
            t.state += k * (z - h * t.state);
            t.covariance = (Matrix4::identity() - k * h) * t.covariance;
            t.radius = t.radius.max(measured[j].radius);
            t.hits += 1;
            t.misses = 0;
        }
        for (t, used) in self.tracks.iter_mut().zip(&track_used) {
            if !used {
                t.misses += 1;
            }
        }
        let drop_after = c.drop_after;
        self.tracks.retain(|t| t.misses < drop_after);
        let p0 = Matrix4::from_diagonal(&Vector4::new(
            c.measurement_noise.powi(2),
            c.measurement_noise.powi(2),
            1.0,
            1.0,
        ));
        for (m, used) in measured.iter().zip(measure_used) {
            if used {
                continue;
            }
            self.tracks.push(Track {
                id: self.next_id,
                state: Vector4::new(m.centre[0], m.centre[1], 0.0, 0.0),
                covariance: p0,
                radius: m.radius,
                hits: 1,
                misses: 0,
            });
            self.next_id += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The near half of a disc of `radius` at `centre`, seen from the origin, 1° apart.
    fn arc(centre: [f64; 2], radius: f64) -> Vec<[f64; 2]> {
        let d = centre[0].hypot(centre[1]);
        let bearing = centre[1].atan2(centre[0]);
        let half = (radius / d).asin();
        let mut out = vec![];
        let mut a = bearing - half;
        while a <= bearing + half {
            // The ray's first hit on the circle.
            let (c, s) = (a.cos(), a.sin());
            let proj = c * centre[0] + s * centre[1];
            let disc = proj * proj - (d * d - radius * radius);
            if disc >= 0.0 {
                let r = proj - disc.sqrt();
                out.push([r * c, r * s]);
            }
            a += 1f64.to_radians();
        }
        out
    }

    #[test]
    fn a_disc_is_one_cluster_centred_where_the_disc_is() {
        let points = arc([1.5, 0.4], 0.15);
        let found = clusters(&points, [0.0, 0.0], &TrackerConfig::default());
        assert_eq!(found.len(), 1);
        let c = found[0];
        assert!((c.centre[0] - 1.5).hypot(c.centre[1] - 0.4) < 0.03, "{c:?}");
        assert!((c.radius - 0.15).abs() < 0.03, "{c:?}");
    }

    #[test]
    fn two_discs_apart_are_two_clusters_and_a_long_wall_none() {
        let mut points = arc([1.0, -0.5], 0.1);
        points.extend(arc([1.0, 0.5], 0.1));
        assert_eq!(
            clusters(&points, [0.0; 2], &TrackerConfig::default()).len(),
            2
        );
        let wall: Vec<[f64; 2]> = (0..100)
            .map(|k| [2.0, -1.0 + 0.02 * f64::from(k)])
            .collect();
        assert!(clusters(&wall, [0.0; 2], &TrackerConfig::default()).is_empty());
    }

    #[test]
    fn a_mover_at_constant_velocity_is_followed_to_its_velocity() {
        let mut tracker = Tracker::new(TrackerConfig::default());
        let (v, dt) = ([0.3, -0.2], 0.2);
        for k in 0..20 {
            let t = f64::from(k) * dt;
            let at = [1.5 + v[0] * t, 0.5 + v[1] * t];
            let seen = clusters(&arc(at, 0.15), [0.0; 2], &tracker.config);
            tracker.update(&seen, dt);
        }
        let tracks: Vec<&Track> = tracker.tracks().collect();
        assert_eq!(tracks.len(), 1);
        let [vx, vy] = tracks[0].velocity();
        assert!((vx - v[0]).hypot(vy - v[1]) < 0.05, "{vx}, {vy}");
        let end = [1.5 + v[0] * 3.8, 0.5 + v[1] * 3.8];
        let [x, y] = tracks[0].position();
        assert!((x - end[0]).hypot(y - end[1]) < 0.05, "{x}, {y}");
    }

    #[test]
    fn a_track_not_seen_is_dropped_and_one_seen_once_not_confirmed() {
        let mut tracker = Tracker::new(TrackerConfig::default());
        let seen = clusters(&arc([1.0, 0.0], 0.1), [0.0; 2], &tracker.config);
        tracker.update(&seen, 0.2);
        assert_eq!(tracker.tracks().count(), 0);
        tracker.update(&seen, 0.2);
        assert_eq!(tracker.tracks().count(), 1);
        for _ in 0..3 {
            tracker.update(&[], 0.2);
        }
        assert_eq!(tracker.tracks().count(), 0);
    }

    #[test]
    fn a_track_seen_from_a_turned_robot_is_in_its_base_frame() {
        let mut tracker = Tracker::new(TrackerConfig::default());
        let seen = [Cluster {
            centre: [2.0, 1.0],
            radius: 0.1,
        }];
        tracker.update(&seen, 0.2);
        tracker.update(&seen, 0.2);
        let track = tracker.tracks().next().expect("confirmed");
        // A robot at (1, 1) facing +y sees (2, 1) on its right.
        let at = sim_stub::kinematics::Pose2 {
            x: 1.0,
            y: 1.0,
            yaw: std::f64::consts::FRAC_PI_2,
        };
        let seen = track.relative_to(at);
        assert!(
            (seen.position[0]).abs() < 1e-9 && (seen.position[1] + 1.0).abs() < 1e-9,
            "{seen:?}"
        );
        let moving = Track {
            state: Vector4::new(2.0, 1.0, 0.3, 0.0),
            ..track.clone()
        };
        let v = moving.relative_to(at).velocity;
        assert!(v[0].abs() < 1e-9 && (v[1] + 0.3).abs() < 1e-9, "{v:?}");
    }

    #[test]
    fn bad_tracker_settings_are_refused_by_name() {
        assert!(TrackerConfig::default().validate().is_ok());
        let bad = TrackerConfig {
            range_margin: -0.1,
            ..TrackerConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("tracker.range_margin"));
        let bad = TrackerConfig {
            gate: f64::NAN,
            ..TrackerConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("tracker.gate"));
        let bad = TrackerConfig {
            confirm: 0,
            ..TrackerConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("tracker.confirm"));
    }

    #[test]
    fn a_range_margin_leaves_a_far_walls_scatter_to_the_map() {
        // A wall along x = 3 seen ahead, a 30 cm stretch of its returns 12 cm behind it, as
        // a noisy lidar's at 3 m: outside the fixed 8 cm margin, inside 8 cm + 5 cm per metre
        // of range.
        let text = "name: w\nbounds: {min: [-4, -4], max: [4, 4]}\n\
                    walls:\n  - polyline: [[-4, -4], [4, -4], [4, 4], [-4, 4], [-4, -4]]\n  \
                    - polyline: [[3, -3], [3, 3]]\n";
        let world =
            sim_stub::World::new(sim_stub::world::WorldSpec::from_yaml(text, "w.yaml").unwrap())
                .unwrap();
        let n = 360;
        let increment = std::f32::consts::TAU / n as f32;
        let scan = pernav_msgs::sensor_msgs::LaserScan {
            angle_min: -std::f32::consts::PI,
            angle_increment: increment,
            range_max: 3.5,
            ranges: (0..n)
                .map(|k| {
                    let a = -std::f32::consts::PI + k as f32 * increment;
                    match a.abs() {
                        x if x < 0.05 => 3.12 / a.cos(),
                        x if x < 0.4 => 3.0 / a.cos(),
                        _ => f32::INFINITY,
                    }
                })
                .collect(),
            ..Default::default()
        };
        let at = sim_stub::kinematics::Pose2::default();
        let mut fixed = Tracker::new(TrackerConfig::default());
        let mut widened = Tracker::new(TrackerConfig {
            range_margin: 0.05,
            ..TrackerConfig::default()
        });
        for _ in 0..3 {
            fixed.observe(&scan, at, &world, 0.2);
            widened.observe(&scan, at, &world, 0.2);
        }
        assert!(
            fixed.tracks().count() > 0,
            "the scatter is tracked with a fixed margin"
        );
        assert_eq!(widened.tracks().count(), 0);
    }
}
