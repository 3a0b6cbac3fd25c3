//! `sim_stub`: the headless parry2d world as a ROS 2 node (a thin shell over
//! [`sim_stub::Simulator`]: context → node → spinner → topics and services → one loop
//! raced against SIGINT/SIGTERM).

mod node;

use anyhow::{Context as _, Result};
use clap::Parser;
use pernav_node::{CommonArgs, NodeSetup, split_args};

use sim_stub::config::{Mode, SimConfig};

/// Headless 2-D world with a differential-drive robot and a lidar, served over ROS 2.
///
/// Publishes /scan, /odom, /clock, /goal_pose, /map, /tf and /tf_static, obeys /cmd_vel,
/// and serves /reset_world, /reset_simulation and ~/reset_episode.
#[derive(Debug, Parser)]
#[command(
    version,
    after_help = "ROS arguments: --ros-args [-r from:=to] [-r __ns:=/ns] [-r __node:=name] [-p name:=value] [--params-file FILE]\n\
                  Parameters (under `sim_stub: ros__parameters:`): world, mode, seed, physics_rate, scan_rate,\n\
                  odom_rate, control_period, robots, service_mapping, map_frame, odom_frame, base_frame, scan_frame, lidar_noise_stddev,\n\
                  imperfect.{lidar_profile (world|lds01), lidar_dropout, lidar_dropout_value (nan|inf), lidar_bias, odom_drift,\n\
                  command_latency (control periods), actuation_noise} (all off by default), lidar.mount ([x, y, z, yaw]),\n\
                  real_time_factor (realtime mode)."
)]
struct Cli {
    #[command(flatten)]
    common: CommonArgs,
    /// World: a shipped name (empty, corridor, paper, deadzones), a generated one
    /// (gen:barn:7, gen:rooms:7, gen:clutter:7; without the seed, a new one each episode) or a
    /// YAML path.
    #[arg(long)]
    world: Option<String>,
    /// Stepping mode.
    #[arg(long, value_enum)]
    mode: Option<Mode>,
    /// Seed of the episode stream and lidar noise.
    #[arg(long)]
    seed: Option<u64>,
    /// Robots served, each in its own copy of the world under `/robot_i` (default 1: no prefix).
    #[arg(long)]
    robots: Option<u32>,
    /// Record every published message (and every command obeyed) to FILE.mcap, in
    /// rosbag2's MCAP layout.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<std::path::PathBuf>,
    /// Serve a Foxglove WebSocket live view on HOST:PORT (e.g. 127.0.0.1:8765).
    #[arg(long, value_name = "HOST:PORT")]
    foxglove: Option<String>,
    /// Print the resolved configuration and exit.
    #[arg(long)]
    print_config: bool,
    /// Print the world as a world file (YAML) and exit: a generated world
    /// (`gen:<family>:<seed>`) written out, to edit or to load as a file.
    #[arg(long)]
    dump_world: bool,
    /// Print the episode that `reset_episode` with `use_seed` draws from SEED (start, goal,
    /// each path mover's phase, each agent's start and first goal) as YAML and exit: another
    /// simulator serves the same trials.
    #[arg(long, value_name = "SEED")]
    episode: Vec<u64>,
}

/// The episodes of `seeds` as `reset_episode` with `use_seed` starts them, as YAML.
fn episodes(
    world: &sim_stub::world::WorldSource,
    physics_rate: f64,
    seeds: &[u64],
) -> Result<String> {
    let mut sim = sim_stub::Simulator::from_source(world.clone(), 0, physics_rate)
        .context("world has no valid episode")?;
    let mut out = String::new();
    for &seed in seeds {
        let e = sim
            .reset_episode_random(Some(seed))
            .with_context(|| format!("--episode {seed}"))?;
        let movers: Vec<String> = sim
            .movers()
            .iter()
            .map(|m| match m.goal() {
                Some(goal) => {
                    let at = m.position();
                    format!(
                        "{{at: [{}, {}], goal: [{}, {}]}}",
                        at[0], at[1], goal[0], goal[1]
                    )
                }
                None => {
                    let (s, direction) = m.phase();
                    format!("{{s: {s}, direction: {direction}}}")
                }
            })
            .collect();
        out.push_str(&format!(
            "- seed: {seed}\n  world: {:?}\n  start: [{}, {}, {}]\n  goal: [{}, {}]\n  movers: [{}]\n",
            sim.world().spec.name,
            e.start.x,
            e.start.y,
            e.start.yaw,
            e.goal[0],
            e.goal[1],
            movers.join(", ")
        ));
    }
    Ok(out)
}

fn main() -> Result<()> {
    let (args, ros_args) = split_args()?;
    let cli = Cli::parse_from(args);
    pernav_node::init_logging(ros_args.log_level.as_deref());
    let mut setup = NodeSetup::new("sim_stub", &cli.common, ros_args)?;
    // Explicit flags win over parameter files and -p.
    if let Some(world) = &cli.world {
        setup
            .params
            .set_override("world", &serde_yaml_ng::to_string(world)?)?;
    }
    if let Some(mode) = cli.mode {
        setup.params.set_override("mode", mode.as_str())?;
    }
    if let Some(seed) = cli.seed {
        setup.params.set_override("seed", &seed.to_string())?;
    }
    if let Some(robots) = cli.robots {
        setup.params.set_override("robots", &robots.to_string())?;
    }
    let config: SimConfig = setup.params.deserialize()?;
    config.validate()?;
    if cli.print_config {
        print!("{}", serde_yaml_ng::to_string(&config)?);
        return Ok(());
    }
    let world = sim_stub::world::WorldSource::load(&config.world)
        .with_context(|| format!("parameter `world` = {:?}", config.world))?;
    if !cli.episode.is_empty() {
        print!("{}", episodes(&world, config.physics_rate, &cli.episode)?);
        return Ok(());
    }
    if cli.dump_world {
        let sim_stub::world::WorldSource::Fixed(world) = &world else {
            anyhow::bail!(
                "parameter `world` = {:?} draws a new world each episode: name one with a seed \
                 ({}:<seed>) to dump it",
                config.world,
                config.world
            );
        };
        print!("{}", serde_yaml_ng::to_string(&world.spec)?);
        return Ok(());
    }
    let name = match &world {
        sim_stub::world::WorldSource::Fixed(w) => w.spec.name.clone(),
        sim_stub::world::WorldSource::PerEpisode(f) => {
            format!("gen:{} (a new world each episode)", f.label())
        }
    };
    tracing::info!(world = %name, mode = config.mode.as_str(), domain = setup.domain_id, node = %setup.names.node_fqn(), "starting");
    // The live view starts its own runtime: before ours, outside any async context.
    let tap = pernav_node::Tap::new(cli.record.as_deref(), cli.foxglove.as_deref())?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(node::run(setup, config, world, tap))
}
