//! The `drive` command, shared by `learner drive` (libtorch's agent) and `pernav_drive`
//! (the plain-Rust policy, no libtorch): its arguments, checks and run. Included by both
//! binaries as a module of theirs (`#[path]`), so the library keeps its typed errors.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use learner::{Policy, config::TrainConfig};
use pernav_node::{NodeSetup, Parameters};

#[derive(Debug, Args)]
pub struct TapArgs {
    /// Record what the learner receives and sends (and, in-process, the map, obstacles and
    /// movers) to FILE.mcap, in rosbag2's MCAP layout, with an `episode` metadata record
    /// per episode saying how it ended.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve a Foxglove WebSocket live view on HOST:PORT (e.g. 127.0.0.1:8765).
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,
}

impl TapArgs {
    pub fn open(&self) -> Result<pernav_node::Tap> {
        Ok(pernav_node::Tap::new(
            self.record.as_deref(),
            self.foxglove.as_deref(),
        )?)
    }
}

/// Closes a run's recording and says where it is; a failed write fails the command (after
/// everything else was saved).
pub fn finish_tap(tap: pernav_node::Tap) -> Result<()> {
    if let Some((path, r)) = tap.finish()? {
        tracing::info!(
            messages = r.messages,
            episodes = r.episodes,
            dropped = r.dropped,
            bytes = r.bytes,
            "recorded"
        );
        if r.dropped > 0 {
            tracing::warn!(
                dropped = r.dropped,
                "the recording fell behind: {} messages were dropped",
                r.dropped
            );
        }
        println!("recording: {}", path.display());
    }
    Ok(())
}

#[derive(Debug, Args)]
pub struct DriveArgs {
    #[arg(long)]
    pub checkpoint: PathBuf,
    #[command(flatten)]
    pub tap: TapArgs,
    /// Control rate, Hz (default: 1 / the control period the policy was trained with).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Stop when scan or odometry are older than this, seconds.
    #[arg(long, default_value_t = 0.5)]
    pub silence: f64,
    /// A fixed goal `x,y` in the odom frame instead of `/goal_pose`.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub goal: Option<Vec<f64>>,
    /// Exit after this many goals (0: until SIGINT/SIGTERM).
    #[arg(long, default_value_t = 0)]
    pub max_goals: u32,
    /// Track movers on the live scan (its returns the world file `--world` names does not
    /// explain, clustered, constant-velocity Kalman filters) and publish them on `tracks`
    /// (visualization_msgs/MarkerArray in the odometry's frame: a cylinder per track, an arrow
    /// of its velocity over one second).
    #[arg(long)]
    pub track_movers: bool,
}

/// The checkpoint's configuration with `--params` / `-p` laid over it, as `drive` runs it.
pub fn drive_config(trained: &TrainConfig, params: &Parameters) -> Result<TrainConfig> {
    trained
        .for_evaluation(params)
        .map_err(anyhow::Error::msg)
        .context("--params / -p over the checkpoint's configuration")
}

/// `-p managed:=true`: `drive` as a lifecycle node. Read here and taken out of the
/// parameters the checkpoint's configuration sees.
fn managed(params: &mut Parameters) -> Result<bool> {
    match params.remove("managed") {
        None => Ok(false),
        Some(serde_yaml_ng::Value::Bool(b)) => Ok(b),
        Some(other) => bail!("parameter `managed`: expected true or false, got {other:?}"),
    }
}

/// `-p speed_scale:=…`: the fraction of each command `drive` sends, (0, 1] (a live
/// parameter: `ros2 param set` changes it while driving). Drive's own, so taken out of the
/// parameters the checkpoint's configuration sees.
fn speed_scale(params: &mut Parameters) -> Result<f64> {
    match params.remove("speed_scale") {
        None => Ok(1.0),
        Some(v) => match v.as_f64() {
            Some(x) if x > 0.0 && x <= 1.0 => Ok(x),
            _ => bail!("parameter `speed_scale`: expected a number in (0, 1], got {v:?}"),
        },
    }
}

/// A checkpoint loader of one binary: the policy (libtorch's agent or the plain-Rust one)
/// ready to act under the configuration it returns, given the parameters to lay over it.
pub type LoadPolicy<'a> = dyn FnMut(&Parameters) -> Result<(Box<dyn Policy>, TrainConfig)> + 'a;

/// `drive`: loads the policy at once, or on `configure` when managed.
pub fn drive(setup: &NodeSetup, args: DriveArgs, load: &mut LoadPolicy<'_>) -> Result<()> {
    let mut params = setup.params.clone();
    let managed = managed(&mut params)?;
    let speed_scale = speed_scale(&mut params)?;
    let period = match args.rate {
        Some(r) if r.is_finite() && r > 0.0 && r <= 1000.0 => Some(1.0 / r),
        Some(r) => bail!("--rate {r}: must be in (0, 1000] Hz"),
        None => None,
    };
    if !(args.silence.is_finite() && args.silence > 0.0) {
        bail!(
            "--silence {}: must be a positive number of seconds",
            args.silence
        );
    }
    let goal = match args.goal.as_deref() {
        Some([x, y]) if x.is_finite() && y.is_finite() => Some(pernav_msgs::geometry_msgs::Point {
            x: *x,
            y: *y,
            z: 0.0,
        }),
        Some(g) => bail!("--goal {g:?}: expected two finite numbers x,y"),
        None => None,
    };
    let options = learner::drive::DriveOptions {
        period: period.map(std::time::Duration::from_secs_f64),
        silence: std::time::Duration::from_secs_f64(args.silence),
        goal,
        max_goals: args.max_goals,
        tap: args.tap.open()?,
        track_movers: args.track_movers,
        managed,
        speed_scale,
    };
    // Unmanaged, a checkpoint that cannot be loaded is refused before any node exists.
    let mut first = if managed { None } else { Some(load(&params)?) };
    let mut loader = || -> std::result::Result<(Box<dyn Policy>, TrainConfig), String> {
        let (policy, c) = match first.take() {
            Some(loaded) => loaded,
            None => load(&params).map_err(|e| format!("{e:#}"))?,
        };
        tracing::info!(period = period.unwrap_or(c.control_period), "driving");
        Ok((policy, c))
    };
    if managed {
        tracing::info!(
            "managed: unconfigured until `configure` (lifecycle_msgs services on ~/change_state)"
        );
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let tap = options.tap.clone();
    let reached = runtime.block_on(learner::drive::drive(
        &mut loader,
        setup.domain_id,
        &setup.names,
        options,
    ))?;
    tracing::info!(reached, "drive finished");
    finish_tap(tap)
}
