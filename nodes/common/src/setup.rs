//! Start-up shared by every node: CLI flags common to all, the `--ros-args` tail, the
//! parameter files, names and the DDS domain, resolved once into a [`NodeSetup`].

use std::{ffi::OsString, path::PathBuf};

use crate::{NameResolver, Parameters, RosArgs, domain_id, names::NameError};

/// Flags every pernav node takes (flatten into the node's clap struct).
#[derive(Clone, Debug, Default, clap::Args)]
pub struct CommonArgs {
    /// ROS 2 parameter YAML (`node_name: {ros__parameters: {...}}`, `/**` honoured); may repeat.
    #[arg(long = "params", value_name = "FILE", global = true)]
    pub params: Vec<PathBuf>,
    /// DDS domain; default `ROS_DOMAIN_ID`, else 0.
    #[arg(long, global = true)]
    pub domain_id: Option<u32>,
}

/// Why a node could not start from its command line.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    RosArgs(#[from] crate::RosArgsError),
    #[error(transparent)]
    Params(#[from] crate::ParamError),
    #[error(transparent)]
    Name(#[from] NameError),
    #[error(transparent)]
    Domain(#[from] crate::DomainError),
}

/// Everything a node needs from its command line before it builds its DDS entities.
#[derive(Clone, Debug)]
pub struct NodeSetup {
    pub names: NameResolver,
    pub params: Parameters,
    pub domain_id: u16,
    pub ros_args: RosArgs,
}

/// Splits off the `--ros-args` tail; call before clap parses the rest.
///
/// # Errors
/// A malformed ROS tail.
pub fn split_args() -> Result<(Vec<OsString>, RosArgs), SetupError> {
    Ok(RosArgs::split(std::env::args_os())?)
}

impl NodeSetup {
    /// Resolves name, namespace, parameters (`--params` files, then `--params-file`, then
    /// `-p`) and domain for a node whose default name is `default_node_name`.
    ///
    /// # Errors
    /// Bad names, unreadable or malformed parameter files, bad `-p` values, bad domain.
    pub fn new(
        default_node_name: &str,
        common: &CommonArgs,
        ros_args: RosArgs,
    ) -> Result<Self, SetupError> {
        let node_name = ros_args.node_name().unwrap_or(default_node_name);
        let names = NameResolver::new(
            ros_args.namespace().unwrap_or("/"),
            node_name,
            &ros_args.remaps,
        )?;
        let mut params = Parameters::new();
        for file in common.params.iter().chain(&ros_args.params_files) {
            params.merge_file(file, &names.node_fqn())?;
        }
        for (name, value) in &ros_args.params {
            params.set_override(name, value)?;
        }
        let domain_id = domain_id(common.domain_id)?;
        if let Some(enclave) = &ros_args.enclave {
            crate::security::set_enclave_arg(enclave);
        }
        Ok(Self {
            names,
            params,
            domain_id,
            ros_args,
        })
    }
}
