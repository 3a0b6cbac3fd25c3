//! A node reads `/clock` only while `use_sim_time` is true, as rclcpp's TimeSource does
//! (patches/README.md, ros2-client fix 6). Before, every node's spinner read `/clock`
//! whatever the parameter said, so sim_stub, which publishes `/clock`, sent each sample to
//! itself over the network, and every other node received them all.

use std::time::{Duration, Instant};

use pernav_msgs::{builtin_interfaces::Time, rosgraph_msgs::Clock};
use pernav_node::ros;
use ros2_client::{
    MessageTypeName, Name, NodeName, NodeOptions, ROSTime,
    dds::{Context, Node, Publisher},
    parameters::ParameterValue,
};

fn node(context: &Context, name: &str, runtime: &tokio::runtime::Runtime) -> Node {
    let mut node = context
        .new_node(
            NodeName::new("/", name).unwrap(),
            NodeOptions::new().enable_rosout(false),
        )
        .unwrap();
    runtime.spawn(node.spinner().unwrap().spin());
    node
}

/// Publishes the clock at 20 Hz until `done` holds or `timeout` passes; gives whether
/// `done` held.
fn publish_until(
    clock: &Publisher<Clock>,
    stamp: Time,
    timeout: Duration,
    mut done: impl FnMut() -> bool,
) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        clock.publish(Clock { clock: stamp }).unwrap();
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

#[test]
fn a_node_reads_clock_only_while_use_sim_time_is_true() {
    let domain = 130 + (std::process::id() % 50) as u16;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    // Two participants, as two processes would be.
    let listener = node(
        &ros::context(domain).unwrap(),
        "sim_time_listener",
        &runtime,
    );
    let mut source = node(&ros::context(domain).unwrap(), "clock_source", &runtime);
    let topic = source
        .create_topic(
            &Name::new("/", "clock").unwrap(),
            MessageTypeName::new("rosgraph_msgs", "Clock"),
            &ros::CLOCK,
        )
        .unwrap();
    let clock: Publisher<Clock> = source.create_publisher(&topic, Some(ros::CLOCK)).unwrap();
    let stamp = Time {
        sec: 42,
        nanosec: 500_000_000,
    };
    let simulated = ROSTime::from_nanos(42_500_000_000);

    // Off (the default): no reader on /clock, and the node keeps the wall clock.
    assert!(!publish_until(
        &clock,
        stamp,
        Duration::from_secs(3),
        || { clock.get_subscription_count(&source) > 0 }
    ));
    assert!(listener.time_now().to_nanos() > 1_700_000_000_000_000_000);

    // On: the reader appears and the node's time is the published clock.
    listener
        .set_parameter("use_sim_time", ParameterValue::Boolean(true))
        .unwrap();
    assert!(
        publish_until(&clock, stamp, Duration::from_secs(20), || listener
            .time_now()
            == simulated),
        "time_now() = {:?}, matched readers {}",
        listener.time_now(),
        clock.get_subscription_count(&source)
    );
    assert_eq!(clock.get_subscription_count(&source), 1);

    // Off again: the reader goes, and the wall clock is back.
    listener
        .set_parameter("use_sim_time", ParameterValue::Boolean(false))
        .unwrap();
    assert!(publish_until(
        &clock,
        stamp,
        Duration::from_secs(20),
        || { clock.get_subscription_count(&source) == 0 }
    ));
    assert!(listener.time_now().to_nanos() > 1_700_000_000_000_000_000);
}
