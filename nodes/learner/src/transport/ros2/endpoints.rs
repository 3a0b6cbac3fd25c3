//! One robot's topics and reset client, and the DDS participant all of a learner's robots
//! share.

use pernav_msgs::{
    RosService,
    geometry_msgs::{PoseStamped, Twist},
    nav_msgs::Odometry,
    pernav_msgs::{ResetEpisode, ResetEpisodeRequest, ResetEpisodeResponse},
    rosgraph_msgs::Clock,
    sensor_msgs::LaserScan,
    std_srvs::{Empty, EmptyRequest, EmptyResponse},
};
use pernav_node::middleware::{self, Client, Publisher, Subscription};
use pernav_node::{
    NameResolver,
    names::to_ros2_name,
    ros::{self, CLOCK, COMMAND, LATCHED, RELIABLE_SUBSCRIBER, SENSOR_SUBSCRIBER, SERVICE},
};

use super::{ResetKind, Ros2Config, StepMode};
use crate::transport::{TransportError, create, route_topics::RouteTopics};

/// The reset client of either kind.
pub(super) enum Resetter {
    Episode(Client<ResetEpisodeRequest, ResetEpisodeResponse>),
    Empty(Client<EmptyRequest, EmptyResponse>),
}

/// One robot's topics and reset client.
pub(super) struct Endpoints {
    pub(super) cmd: Publisher<Twist>,
    pub(super) scans: Subscription<LaserScan>,
    pub(super) odoms: Subscription<Odometry>,
    pub(super) goals: Subscription<PoseStamped>,
    pub(super) reset: Resetter,
    pub(super) reset_service: String,
    /// `/map`, `/plan` and TF, for the route and the lidar's mount.
    pub(super) route: RouteTopics,
    /// `/clock`, with `use_sim_time`.
    pub(super) clock: Option<Subscription<Clock>>,
}

impl Endpoints {
    pub(super) fn new(
        node: &mut middleware::Node,
        names: &NameResolver,
        config: &Ros2Config,
        route: crate::env::RouteSource,
    ) -> Result<Self, TransportError> {
        // Realtime readers take the sensor-data profile a robot's drivers publish with.
        let sensor_qos = match config.mode {
            StepMode::Lockstep => RELIABLE_SUBSCRIBER,
            StepMode::Realtime => SENSOR_SUBSCRIBER,
        };
        let scans = ros::subscription(node, names, "scan", sensor_qos).map_err(create("scan"))?;
        let odoms =
            ros::subscription(node, names, "odom", RELIABLE_SUBSCRIBER).map_err(create("odom"))?;
        let goals =
            ros::subscription(node, names, "goal_pose", LATCHED).map_err(create("goal_pose"))?;
        let cmd = ros::publisher(node, names, "cmd_vel", COMMAND).map_err(create("cmd_vel"))?;
        let mapping =
            ros::service_mapping(&config.service_mapping).map_err(create("service mapping"))?;
        let reset_service = names
            .resolve(&config.reset_service)
            .map_err(create("reset service name"))?;
        let service = to_ros2_name(&reset_service).map_err(create("reset service name"))?;
        fn client<S: RosService>(
            node: &mut middleware::Node,
            mapping: ros2_client::dds::ServiceMapping,
            service: &ros2_client::Name,
        ) -> Result<Client<S::Request, S::Response>, TransportError> {
            node.create_client::<S::Request, S::Response>(
                mapping,
                service,
                &S::type_name(),
                SERVICE,
            )
            .map_err(create("reset client"))
        }
        let reset = match config.reset {
            ResetKind::ResetEpisode => {
                Resetter::Episode(client::<ResetEpisode>(node, mapping, &service)?)
            }
            ResetKind::StdSrvs => Resetter::Empty(client::<Empty>(node, mapping, &service)?),
        };
        let route = RouteTopics::new(node, names, route)?;
        let clock = config
            .use_sim_time
            .then(|| ros::subscription(node, names, "clock", CLOCK).map_err(create("clock")))
            .transpose()?;
        Ok(Self {
            cmd,
            scans,
            odoms,
            goals,
            reset,
            reset_service,
            route,
            clock,
        })
    }
}

/// A DDS participant with its node and the runtime that spins it: shared by every robot
/// one learner drives, and owned by each Ape-X link.
pub(crate) struct Participant {
    // Drop order (fields drop top to bottom): the node (which tells its spinner to stop),
    // the runtime (ending the spinner and its readers), then the context.
    pub(crate) node: middleware::Node,
    pub(crate) runtime: tokio::runtime::Runtime,
    _context: middleware::Context,
}

impl Participant {
    pub(crate) fn new(domain: u16, names: &NameResolver) -> Result<Self, TransportError> {
        // One worker keeps ros2-client's spinner (graph, discovery info) running while the
        // learner computes between calls.
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .map_err(create("runtime"))?;
        let context = middleware::Context::new(domain).map_err(create("context"))?;
        let mut node = ros::node(&context, names).map_err(create("node"))?;
        runtime.spawn(node.spinner().map_err(create("spinner"))?);
        Ok(Self {
            node,
            runtime,
            _context: context,
        })
    }
}
