//! The one error type of creating middleware entities, shared by the DDS and Zenoh paths.

/// Why DDS entities could not be created.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error("cannot create the DDS participant on domain {domain}: {reason}")]
    Context { domain: u16, reason: String },
    #[error("cannot create node {node}: {reason}")]
    Node { node: String, reason: String },
    #[error("{name}: {reason}")]
    Entity { name: String, reason: String },
    #[error(
        "unknown service_mapping {0:?}: expected `enhanced` (rmw_fastrtps), `cyclone` (rmw_cyclonedds) or `basic`"
    )]
    ServiceMapping(String),
    #[error(
        "RMW_IMPLEMENTATION={0:?} is not a middleware this build has: expected rmw_fastrtps_cpp, rmw_cyclonedds_cpp (DDS, the default){zenoh}",
        zenoh = if cfg!(feature = "zenoh") { " or rmw_zenoh_cpp" } else { "; rmw_zenoh_cpp needs a build with the `zenoh` feature" }
    )]
    Middleware(String),
}
