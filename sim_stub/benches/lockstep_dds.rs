//! Lockstep over real DDS with a Rust (ros2-client) client: starts the release `sim_stub`
//! on a random domain, then times N command → scan round trips (the scan whose stamp
//! follows the command). Prints steps/s and command-to-scan latency p50/p99.
//!
//!     cargo bench -p sim_stub --bench lockstep_dds [-- STEPS] [--attach]
//!
//! With `--attach` it drives an already running lockstep `sim_stub` on `ROS_DOMAIN_ID`.

use std::time::{Duration, Instant};

use futures::{StreamExt, pin_mut};
use pernav_msgs::{geometry_msgs::Twist, sensor_msgs::LaserScan};
use pernav_node::{
    NameResolver,
    ros::{self, COMMAND, RELIABLE_SUBSCRIBER},
};

fn main() -> anyhow::Result<()> {
    let steps: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(5000);
    // Quiet unless RUST_LOG asks (e.g. RUST_LOG=rustdds=debug to trace a stall).
    if std::env::var_os("RUST_LOG").is_some() {
        pernav_node::init_logging(None);
    }
    if std::env::args().any(|a| a == "--attach") {
        let domain = pernav_node::domain_id(None)?;
        return tokio::runtime::Runtime::new()?.block_on(run(domain, steps));
    }
    let domain = 100 + (std::process::id() % 100) as u16;
    let mut sim = std::process::Command::new(env!("CARGO_BIN_EXE_sim_stub"))
        .args([
            "--world",
            "paper",
            "--mode",
            "lockstep",
            "--domain-id",
            &domain.to_string(),
        ])
        .env(
            "RUST_LOG",
            std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .spawn()?;
    let result = tokio::runtime::Runtime::new()?.block_on(run(domain, steps));
    let _ = std::process::Command::new("kill")
        .arg(sim.id().to_string())
        .status();
    let _ = sim.wait();
    result
}

async fn run(domain: u16, steps: usize) -> anyhow::Result<()> {
    let context = pernav_node::middleware::Context::new(domain)?;
    let names = NameResolver::new("/", "lockstep_bench", &[])?;
    let mut node = ros::node(&context, &names)?;
    let spinner = tokio::spawn(node.spinner().map_err(anyhow::Error::msg)?);
    let scans = ros::subscription::<LaserScan>(&mut node, &names, "/scan", RELIABLE_SUBSCRIBER)?;
    let cmd = ros::publisher::<Twist>(&mut node, &names, "/cmd_vel", COMMAND)?;
    let result = measure(&scans, &cmd, steps).await;
    drop((cmd, scans));
    drop(node);
    let _ = tokio::time::timeout(Duration::from_secs(1), spinner).await;
    drop(context);
    result
}

async fn measure(
    scans: &pernav_node::middleware::Subscription<LaserScan>,
    cmd: &pernav_node::middleware::Publisher<Twist>,
    steps: usize,
) -> anyhow::Result<()> {
    let stream = scans.async_stream();
    pin_mut!(stream);

    // Until the sim is discovered: send zero commands until a scan comes back.
    let mut last = -1i64;
    let mut discovery_commands = 0;
    let deadline = Instant::now() + Duration::from_secs(20);
    while last < 0 {
        discovery_commands += 1;
        anyhow::ensure!(Instant::now() < deadline, "sim_stub not discovered");
        let _ = cmd.publish(Twist::default());
        if let Ok(Some(Ok((scan, _)))) =
            tokio::time::timeout(Duration::from_millis(200), stream.next()).await
        {
            last = scan.header.stamp.to_nanos();
        }
    }
    let mut latencies = Vec::with_capacity(steps);
    let start = Instant::now();
    for k in 0..steps {
        let t = Instant::now();
        cmd.publish(Twist::planar(0.2, ((k % 11) as f64 - 5.0) * 0.4))
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        loop {
            let (scan, _) = tokio::time::timeout(Duration::from_secs(2), stream.next())
                .await
                .map_err(|_| {
                    anyhow::anyhow!(
                        "no scan within 2 s of command {k} (after {} discovery commands)",
                        discovery_commands
                    )
                })?
                .ok_or_else(|| anyhow::anyhow!("scan stream ended"))?
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
            let stamp = scan.header.stamp.to_nanos();
            if stamp > last {
                last = stamp;
                break;
            }
        }
        latencies.push(t.elapsed());
    }
    let elapsed = start.elapsed();
    latencies.sort();
    let pct = |p: f64| latencies[((latencies.len() as f64 - 1.0) * p) as usize];
    println!(
        "lockstep over DDS: {steps} steps in {:.2} s = {:.0} steps/s; command-to-scan p50 {:?} p99 {:?} max {:?}",
        elapsed.as_secs_f64(),
        steps as f64 / elapsed.as_secs_f64(),
        pct(0.5),
        pct(0.99),
        latencies[latencies.len() - 1]
    );
    Ok(())
}
