//! `learner replay FILE.mcap`: one recorded episode drawn as a PNG strip and an animated
//! GIF — map, movers, trajectory, scan rays and goal — from what the recording holds
//! (`sim_stub --record` or `learner … --record`).

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use pernav_msgs::{
    nav_msgs::{OccupancyGrid, Odometry},
    sensor_msgs::LaserScan,
    visualization_msgs::{Marker, MarkerArray},
};
use pernav_node::playback::{Bag, Message};
use plotters::prelude::*;

use super::figures::{draw_err, font};

/// Which episode to draw, and where.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// The episode's position among those selected (0: the first).
    pub index: usize,
    /// Only episodes that ended so (`goal`, `collision`, `timeout`).
    pub outcome: Option<String>,
    /// Only this robot's episodes (its number; several robots record under `/robot_i`).
    pub robot: Option<usize>,
    pub output: PathBuf,
    /// Snapshots in the PNG strip.
    pub strip: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Read(#[from] pernav_node::playback::ReadError),
    #[error("{0}")]
    Select(String),
    #[error("{path}: {reason}")]
    Write { path: PathBuf, reason: String },
}

/// What was drawn.
#[derive(Debug)]
pub struct Replayed {
    pub png: PathBuf,
    pub gif: PathBuf,
    /// The episode's record: robot, index, outcome, times.
    pub episode: BTreeMap<String, String>,
    pub frames: usize,
    /// Where the file stopped being readable, if it did (what came before was used).
    pub damage: Option<String>,
}

/// One moment of the episode.
struct Frame {
    time: f64,
    pose: [f64; 3],
    scan: Option<LaserScan>,
    movers: Vec<([f64; 2], [f64; 2])>,
}

/// The static scene: the map and where the episode goes.
struct Scene {
    map: Option<OccupancyGrid>,
    goal: Option<[f64; 2]>,
    /// World bounds drawn: [x0, y0, x1, y1].
    bounds: [f64; 4],
}

/// Draws the chosen episode of `path`.
///
/// # Errors
/// The file is unreadable from the start, no episode matches, or an image cannot be written.
pub fn replay(path: &Path, options: &ReplayOptions) -> Result<Replayed, ReplayError> {
    let bag = Bag::open(path)?;
    let damage = bag.damage.as_ref().map(ToString::to_string);
    let episodes = episodes(&bag);
    let chosen: Vec<&BTreeMap<String, String>> = episodes
        .iter()
        .filter(|e| {
            options
                .outcome
                .as_ref()
                .is_none_or(|o| e.get("outcome") == Some(o))
        })
        .filter(|e| {
            options
                .robot
                .is_none_or(|r| e.get("robot").map(String::as_str) == Some(r.to_string().as_str()))
        })
        .collect();
    let Some(episode) = chosen.get(options.index).copied() else {
        let mut outcomes: BTreeMap<&str, usize> = BTreeMap::new();
        for e in &episodes {
            *outcomes
                .entry(e.get("outcome").map_or("unrecorded", String::as_str))
                .or_default() += 1;
        }
        let tail = damage
            .as_ref()
            .map(|d| format!("; the file is damaged {d}, only what comes before was read"))
            .unwrap_or_default();
        return Err(ReplayError::Select(format!(
            "{}: no episode {} {}{}(the file has {} episodes; outcomes: {outcomes:?}){tail}",
            path.display(),
            options.index,
            options
                .outcome
                .as_ref()
                .map(|o| format!("with outcome `{o}` "))
                .unwrap_or_default(),
            options
                .robot
                .map(|r| format!("of robot {r} "))
                .unwrap_or_default(),
            episodes.len(),
        )));
    };
    let (scene, frames) = gather(&bag, episode);
    if frames.is_empty() {
        return Err(ReplayError::Select(format!(
            "{}: episode {:?} has no odometry in the file",
            path.display(),
            episode.get("index")
        )));
    }
    std::fs::create_dir_all(&options.output).map_err(|e| ReplayError::Write {
        path: options.output.clone(),
        reason: e.to_string(),
    })?;
    let robot = episode
        .get("prefix")
        .filter(|p| !p.is_empty())
        .map(|_| {
            format!(
                "robot_{}_",
                episode.get("robot").map_or("0", String::as_str)
            )
        })
        .unwrap_or_default();
    let stem = format!(
        "{robot}episode_{}_{}",
        episode.get("index").map_or("0", String::as_str),
        episode.get("outcome").map_or("recorded", String::as_str)
    );
    let title = format!(
        "episode {} · {}",
        episode.get("index").map_or("?", String::as_str),
        episode
            .get("outcome")
            .map_or("outcome not recorded", String::as_str)
    );
    let png = options.output.join(format!("{stem}.png"));
    let gif = options.output.join(format!("{stem}.gif"));
    strip(&png, &scene, &frames, options.strip.max(1), &title)?;
    animation(&gif, &scene, &frames, &title)?;
    Ok(Replayed {
        png,
        gif,
        episode: episode.clone(),
        frames: frames.len(),
        damage,
    })
}

/// Every episode of the file with its `prefix` and `end_ns` filled in: sim_stub marks only
/// where each begins, so one ends where the next of its robot begins.
fn episodes(bag: &Bag) -> Vec<BTreeMap<String, String>> {
    let last = bag.messages.iter().map(|m| m.log_time).max().unwrap_or(0);
    let mut all = bag.episodes.clone();
    for e in &mut all {
        if !e.contains_key("prefix") {
            let robots = bag.messages.iter().any(|m| m.topic.starts_with("/robot_"));
            let robot = e.get("robot").cloned().unwrap_or_default();
            e.insert(
                "prefix".into(),
                if robots {
                    format!("/robot_{robot}")
                } else {
                    String::new()
                },
            );
        }
    }
    for i in 0..all.len() {
        if all[i].contains_key("end_ns") {
            continue;
        }
        let next = all[i + 1..]
            .iter()
            .find(|e| e.get("robot") == all[i].get("robot"))
            .and_then(|e| e.get("start_ns").cloned());
        all[i].insert("end_ns".into(), next.unwrap_or_else(|| last.to_string()));
    }
    all
}

fn decode<M: pernav_msgs::RosMessage>(m: &Message) -> Option<M> {
    pernav_msgs::cdr::decode(&m.data).ok()
}

fn parse_point(text: Option<&String>) -> Option<[f64; 2]> {
    let v: Vec<f64> = serde_yaml_ng::from_str(text?).ok()?;
    (v.len() >= 2).then(|| [v[0], v[1]])
}

fn gather(bag: &Bag, episode: &BTreeMap<String, String>) -> (Scene, Vec<Frame>) {
    let prefix = episode.get("prefix").cloned().unwrap_or_default();
    let time = |k: &str| episode.get(k).and_then(|v| v.parse::<u64>().ok());
    let (start, end) = (
        time("start_ns").unwrap_or(0),
        time("end_ns").unwrap_or(u64::MAX),
    );
    let topic = |name: &str| format!("{prefix}/{name}");
    let (odom, scan, movers, map, goal_topic) = (
        topic("odom"),
        topic("scan"),
        topic("movers"),
        topic("map"),
        topic("goal_pose"),
    );
    let mut scene = Scene {
        map: None,
        goal: parse_point(episode.get("goal")),
        bounds: [f64::MAX, f64::MAX, f64::MIN, f64::MIN],
    };
    let mut frames: Vec<Frame> = Vec::new();
    let mut latest_scan: Option<LaserScan> = None;
    let mut latest_movers = Vec::new();
    for m in &bag.messages {
        let t = m.log_time;
        // The newest map by the episode's end, else the first after it (over ROS 2 a
        // transient-local map can come in after the first episode began).
        if *m.topic == *map && (t <= end || scene.map.is_none()) {
            scene.map = decode::<OccupancyGrid>(m).or(scene.map.take());
        }
        if t < start || t > end {
            continue;
        }
        if *m.topic == *goal_topic && scene.goal.is_none() {
            scene.goal = decode::<pernav_msgs::geometry_msgs::PoseStamped>(m)
                .map(|g| [g.pose.position.x, g.pose.position.y]);
        } else if *m.topic == *scan {
            latest_scan = decode::<LaserScan>(m);
            if let Some(f) = frames.last_mut()
                && f.scan.is_none()
            {
                f.scan.clone_from(&latest_scan);
            }
        } else if *m.topic == *movers {
            if let Some(markers) = decode::<MarkerArray>(m) {
                latest_movers = markers
                    .markers
                    .iter()
                    .filter(|k| k.action == Marker::ADD)
                    .map(|k| {
                        (
                            [k.pose.position.x, k.pose.position.y],
                            [k.scale.x, k.scale.y],
                        )
                    })
                    .collect();
                // Movers follow the odometry and scan of the same stamp.
                if let Some(f) = frames.last_mut() {
                    f.movers.clone_from(&latest_movers);
                }
            }
        } else if *m.topic == *odom
            && let Some(o) = decode::<Odometry>(m)
        {
            let p = &o.pose.pose;
            // Odometry comes before the scan of the same stamp; the scan joins it.
            frames.push(Frame {
                time: t as f64 * 1e-9,
                pose: [p.position.x, p.position.y, p.orientation.yaw()],
                scan: None,
                movers: latest_movers.clone(),
            });
        }
    }
    let _ = latest_scan;
    let b = &mut scene.bounds;
    if let Some(map) = &scene.map {
        let (r, o) = (f64::from(map.info.resolution), &map.info.origin.position);
        *b = [
            o.x,
            o.y,
            o.x + r * f64::from(map.info.width),
            o.y + r * f64::from(map.info.height),
        ];
    } else {
        for f in &frames {
            *b = [
                b[0].min(f.pose[0] - 1.0),
                b[1].min(f.pose[1] - 1.0),
                b[2].max(f.pose[0] + 1.0),
                b[3].max(f.pose[1] + 1.0),
            ];
        }
        if let Some(g) = scene.goal {
            *b = [
                b[0].min(g[0] - 1.0),
                b[1].min(g[1] - 1.0),
                b[2].max(g[0] + 1.0),
                b[3].max(g[1] + 1.0),
            ];
        }
    }
    (scene, frames)
}

/// World ↔ pixel for one panel of `size` pixels showing `bounds`.
struct View {
    bounds: [f64; 4],
    size: (u32, u32),
    /// Pixels per metre.
    scale: f64,
    top: i32,
}

impl View {
    fn new(bounds: [f64; 4], width: u32, top: i32) -> Self {
        let w = (bounds[2] - bounds[0]).max(1e-6);
        let h = (bounds[3] - bounds[1]).max(1e-6);
        let scale = f64::from(width) / w;
        Self {
            bounds,
            size: (width, (h * scale).round().max(1.0) as u32),
            scale,
            top,
        }
    }
    fn px(&self, p: [f64; 2]) -> (i32, i32) {
        (
            ((p[0] - self.bounds[0]) * self.scale).round() as i32,
            self.top + ((self.bounds[3] - p[1]) * self.scale).round() as i32,
        )
    }
}

const PANEL: u32 = 360;
const TITLE: i32 = 24;

fn panel_size(scene: &Scene) -> (u32, u32) {
    let v = View::new(scene.bounds, PANEL, TITLE);
    (v.size.0, v.size.1 + TITLE as u32)
}

/// Draws frame `k` (trajectory up to it) on `area`.
fn draw_frame<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scene: &Scene,
    frames: &[Frame],
    k: usize,
    title: &str,
) -> Result<(), String> {
    let view = View::new(scene.bounds, PANEL, TITLE);
    let frame = &frames[k];
    let t0 = frames[0].time;
    area.draw(&Text::new(
        format!("{title} · t = {:.1} s", frame.time - t0),
        (6, 4),
        ("sans-serif", 15).into_font(),
    ))
    .map_err(draw_err)?;
    if let Some(map) = &scene.map {
        let (w, h) = (map.info.width as usize, map.info.height as usize);
        let r = f64::from(map.info.resolution);
        let o = &map.info.origin.position;
        for py in 0..view.size.1 {
            for px in 0..view.size.0 {
                let x = view.bounds[0] + (f64::from(px) + 0.5) / view.scale;
                let y = view.bounds[3] - (f64::from(py) + 0.5) / view.scale;
                let (cx, cy) = (((x - o.x) / r).floor(), ((y - o.y) / r).floor());
                if cx < 0.0 || cy < 0.0 || cx as usize >= w || cy as usize >= h {
                    continue;
                }
                let v = map.data[cy as usize * w + cx as usize];
                let colour = match v {
                    v if v >= 65 => RGBColor(60, 60, 70),
                    v if v < 0 => RGBColor(200, 200, 200),
                    _ => continue,
                };
                area.draw_pixel((px as i32, view.top + py as i32), &colour)
                    .map_err(draw_err)?;
            }
        }
    }
    let px_of = |m: f64| ((m * view.scale).round() as i32).max(1);
    if let Some(g) = scene.goal {
        area.draw(&Circle::new(
            view.px(g),
            px_of(0.15),
            GREEN.mix(0.6).filled(),
        ))
        .map_err(draw_err)?;
    }
    for (c, size) in &frame.movers {
        area.draw(&Circle::new(
            view.px(*c),
            px_of(0.5 * size[0].max(size[1])),
            RGBColor(255, 128, 0).mix(0.8).filled(),
        ))
        .map_err(draw_err)?;
    }
    let [x, y, yaw] = frame.pose;
    if let Some(scan) = &frame.scan {
        for (i, r) in scan.ranges.iter().enumerate() {
            let r = f64::from(*r);
            if !(r.is_finite() && r < f64::from(scan.range_max)) {
                continue;
            }
            let a = yaw + f64::from(scan.angle_min) + i as f64 * f64::from(scan.angle_increment);
            let hit = [x + r * a.cos(), y + r * a.sin()];
            area.draw(&PathElement::new(
                vec![view.px([x, y]), view.px(hit)],
                RED.mix(0.1),
            ))
            .map_err(draw_err)?;
            area.draw(&Circle::new(view.px(hit), 1, RED.filled()))
                .map_err(draw_err)?;
        }
    }
    let path: Vec<(i32, i32)> = frames[..=k]
        .iter()
        .map(|f| view.px([f.pose[0], f.pose[1]]))
        .collect();
    area.draw(&PathElement::new(path, BLUE.stroke_width(2)))
        .map_err(draw_err)?;
    area.draw(&Circle::new(view.px([x, y]), px_of(0.105), BLUE.filled()))
        .map_err(draw_err)?;
    area.draw(&PathElement::new(
        vec![
            view.px([x, y]),
            view.px([x + 0.25 * yaw.cos(), y + 0.25 * yaw.sin()]),
        ],
        BLACK.stroke_width(2),
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// Draws into a temporary file beside `path` and renames it into place, so that a reader
/// never sees half a picture; a drawing that fails leaves nothing behind.
fn write_atomically(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), ReplayError> {
    let name = path
        .file_name()
        .map_or_else(|| "replay".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".partial-{}-{name}", std::process::id()));
    draw(&tmp)
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| e.to_string()))
        .map_err(|reason| {
            let _ = std::fs::remove_file(&tmp);
            ReplayError::Write {
                path: path.to_path_buf(),
                reason,
            }
        })
}

/// `n` snapshots evenly spread from the first frame to the last, side by side.
fn strip(
    path: &Path,
    scene: &Scene,
    frames: &[Frame],
    n: usize,
    title: &str,
) -> Result<(), ReplayError> {
    font();
    let (w, h) = panel_size(scene);
    let n = n.min(frames.len());
    write_atomically(path, |tmp| {
        let root = BitMapBackend::new(tmp, (w * n as u32, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        for (i, panel) in root.split_evenly((1, n)).iter().enumerate() {
            let k = if n == 1 {
                frames.len() - 1
            } else {
                i * (frames.len() - 1) / (n - 1)
            };
            draw_frame(panel, scene, frames, k, title)?;
        }
        root.present().map_err(draw_err)
    })
}

/// One picture of a simulator now, as RGB bytes (width × height × 3) with its size: the
/// map, movers, `trail` (the path so far), the scan and the goal, drawn as `replay` draws a
/// frame. For `pernav_gym`'s `render()`.
///
/// # Errors
/// Drawing failed.
pub fn render_rgb(
    sim: &sim_stub::Simulator,
    scan: Option<&LaserScan>,
    trail: &[[f64; 3]],
    title: &str,
) -> Result<(Vec<u8>, u32, u32), String> {
    font();
    let grid =
        sim_stub::world::OccupancyMap::of_world(sim.world(), sim_stub::world::map::RESOLUTION)
            .to_msg(Default::default());
    let (r, o) = (f64::from(grid.info.resolution), grid.info.origin.position);
    let scene = Scene {
        bounds: [
            o.x,
            o.y,
            o.x + r * f64::from(grid.info.width),
            o.y + r * f64::from(grid.info.height),
        ],
        goal: Some(sim.episode().goal),
        map: Some(grid),
    };
    let p = sim.pose();
    let mut frames: Vec<Frame> = trail
        .iter()
        .map(|t| Frame {
            time: 0.0,
            pose: *t,
            scan: None,
            movers: Vec::new(),
        })
        .collect();
    frames.push(Frame {
        time: sim.time(),
        pose: [p.x, p.y, p.yaw],
        scan: scan.cloned(),
        movers: sim
            .movers()
            .iter()
            .map(|m| {
                let [hx, hy] = m.spec.half_extents();
                (m.position(), [2.0 * hx, 2.0 * hy])
            })
            .collect(),
    });
    let (w, h) = panel_size(&scene);
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        draw_frame(&root, &scene, &frames, frames.len() - 1, title)?;
        root.present().map_err(draw_err)?;
    }
    Ok((buffer, w, h))
}

/// Every frame (every few, past 200), at the pace they were recorded.
fn animation(path: &Path, scene: &Scene, frames: &[Frame], title: &str) -> Result<(), ReplayError> {
    font();
    let stride = frames.len().div_ceil(200).max(1);
    let dt = if frames.len() > 1 {
        (frames[frames.len() - 1].time - frames[0].time) / (frames.len() - 1) as f64
    } else {
        0.1
    };
    let delay = ((dt * stride as f64 * 1000.0).round() as u32).clamp(20, 1000);
    write_atomically(path, |tmp| {
        let root = BitMapBackend::gif(tmp, panel_size(scene), delay)
            .map_err(draw_err)?
            .into_drawing_area();
        let mut ks: Vec<usize> = (0..frames.len()).step_by(stride).collect();
        if ks.last() != Some(&(frames.len() - 1)) {
            ks.push(frames.len() - 1);
        }
        for k in ks {
            root.fill(&WHITE).map_err(draw_err)?;
            draw_frame(&root, scene, frames, k, title)?;
            root.present().map_err(draw_err)?;
        }
        Ok(())
    })
}
