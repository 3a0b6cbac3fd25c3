//! The bodies of `learner`'s subcommands, one module each: they turn the parsed arguments
//! into the library's calls, and report with anyhow's context. The argument types and the
//! dispatch are `main.rs`'s.

pub(crate) mod actor;
pub(crate) mod baseline;
pub mod deploy;
pub(crate) mod drive;
pub(crate) mod eval;
pub(crate) mod experiment;
pub(crate) mod q;
pub(crate) mod replay;
pub(crate) mod train;

use std::io::IsTerminal;

use anyhow::{Context, Result};
use learner::{config::TrainConfig, config::TransportKind, transport::Transport};
use pernav_node::{NodeSetup, Parameters};

/// A CLI flag, when given, overrides the parameter of that name (flags beat files and `-p`).
pub(crate) fn set_if_given(
    params: &mut Parameters,
    name: &str,
    value: Option<String>,
) -> Result<()> {
    if let Some(v) = value {
        params.set_override(name, &v)?;
    }
    Ok(())
}

pub(crate) fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    if std::io::stdout().is_terminal() {
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ETA {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_prefix(what.to_string());
        bar
    } else {
        indicatif::ProgressBar::hidden()
    }
}

/// `config.envs` in-process simulators, or `config.ros2.robots` robots over ROS 2, each
/// recorded to `tap` when it is on.
pub(crate) fn connect(
    setup: &NodeSetup,
    config: &TrainConfig,
    kind: TransportKind,
    tap: &pernav_node::Tap,
) -> Result<Vec<Box<dyn Transport>>> {
    learner::transport::connect(setup.domain_id, &setup.names, config, kind, tap)
        .context("connecting to the environments")
}

/// Serializes a clap value enum the way serde names it.
pub(crate) mod erased {
    pub trait Yaml {
        fn yaml(&self) -> String;
    }
    impl<T: serde::Serialize> Yaml for T {
        fn yaml(&self) -> String {
            serde_yaml_ng::to_string(self)
                .unwrap_or_default()
                .trim()
                .to_string()
        }
    }
}
