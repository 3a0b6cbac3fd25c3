//! The ROS 2 command-line tail: `--ros-args -r from:=to -p name:=value --params-file F`.
//!
//! Split off before clap sees the arguments, as rcl does, so every node accepts what
//! `ros2 run` and launch files pass it.

use std::{ffi::OsString, path::PathBuf};

/// Errors in a `--ros-args` tail, naming the flag and the offending text.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum RosArgsError {
    #[error("{flag} needs a value")]
    MissingValue { flag: String },
    #[error("{flag} {value:?}: expected `name:=value`")]
    NotAssignment { flag: String, value: String },
    #[error(
        "unknown ROS argument {0:?} (supported: -r/--remap, -p/--param, --params-file, --log-level, -e/--enclave)"
    )]
    Unknown(String),
    #[error("argument is not valid UTF-8: {0:?}")]
    NotUtf8(OsString),
}

/// The parsed `--ros-args` sections of a command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r from:=to`, in order (the first matching rule wins, as in rcl).
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value`, value as YAML text.
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL`.
    pub log_level: Option<String>,
    /// `-e/--enclave ENCLAVE` (DDS Security, see [`crate::security`]).
    pub enclave: Option<String>,
}

impl RosArgs {
    /// Splits `args` (program name first) into the arguments for clap and the ROS tail.
    /// `--ros-args` opens a ROS section, `--` closes it; there may be several.
    ///
    /// # Errors
    /// An unknown flag, a flag without its value, or a malformed `name:=value`.
    pub fn split(
        args: impl IntoIterator<Item = OsString>,
    ) -> Result<(Vec<OsString>, RosArgs), RosArgsError> {
        let mut app = Vec::new();
        let mut ros = RosArgs::default();
        let mut args = args.into_iter();
        while let Some(arg) = args.next() {
            if arg != "--ros-args" {
                app.push(arg);
                continue;
            }
            while let Some(arg) = args.next() {
                let arg = arg.into_string().map_err(RosArgsError::NotUtf8)?;
                let mut value = |flag: &str| -> Result<String, RosArgsError> {
                    args.next()
                        .ok_or_else(|| RosArgsError::MissingValue { flag: flag.into() })?
                        .into_string()
                        .map_err(RosArgsError::NotUtf8)
                };
                match arg.as_str() {
                    "--" => break,
                    "-r" | "--remap" => ros.remaps.push(assignment(&arg, value(&arg)?)?),
                    "-p" | "--param" => ros.params.push(assignment(&arg, value(&arg)?)?),
                    "--params-file" => ros.params_files.push(value(&arg)?.into()),
                    "--log-level" => ros.log_level = Some(value(&arg)?),
                    "-e" | "--enclave" => ros.enclave = Some(value(&arg)?),
                    _ => return Err(RosArgsError::Unknown(arg)),
                }
            }
        }
        Ok((app, ros))
    }

    /// The `__ns` remap, if any (`-r __ns:=/robot1`).
    pub fn namespace(&self) -> Option<&str> {
        self.special("__ns")
    }

    /// The `__node` remap, if any (`-r __node:=other_name`).
    pub fn node_name(&self) -> Option<&str> {
        self.special("__node")
    }

    fn special(&self, key: &str) -> Option<&str> {
        self.remaps
            .iter()
            .find(|(from, _)| from == key)
            .map(|(_, to)| to.as_str())
    }
}

fn assignment(flag: &str, text: String) -> Result<(String, String), RosArgsError> {
    match text.split_once(":=") {
        Some((name, value)) if !name.is_empty() => Ok((name.to_string(), value.to_string())),
        _ => Err(RosArgsError::NotAssignment {
            flag: flag.into(),
            value: text,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn os(v: &[&str]) -> Vec<OsString> {
        v.iter().map(OsString::from).collect()
    }

    #[test]
    fn splits_app_and_ros_sections() {
        let (app, ros) = RosArgs::split(os(&[
            "sim_stub",
            "--mode",
            "lockstep",
            "--ros-args",
            "-r",
            "scan:=/robot/scan",
            "-r",
            "__ns:=/robot1",
            "-p",
            "rate:=20.0",
            "--params-file",
            "p.yaml",
            "--",
            "--seed",
            "3",
        ]))
        .unwrap();
        assert_eq!(app, os(&["sim_stub", "--mode", "lockstep", "--seed", "3"]));
        assert_eq!(ros.remaps[0], ("scan".into(), "/robot/scan".into()));
        assert_eq!(ros.namespace(), Some("/robot1"));
        assert_eq!(ros.params, vec![("rate".into(), "20.0".into())]);
        assert_eq!(ros.params_files, vec![PathBuf::from("p.yaml")]);
    }

    #[test]
    fn malformed_tails_are_named_errors() {
        assert_eq!(
            RosArgs::split(os(&["x", "--ros-args", "-p"])).unwrap_err(),
            RosArgsError::MissingValue { flag: "-p".into() }
        );
        assert!(matches!(
            RosArgs::split(os(&["x", "--ros-args", "-r", "noassign"])),
            Err(RosArgsError::NotAssignment { .. })
        ));
        assert!(matches!(
            RosArgs::split(os(&["x", "--ros-args", "--bogus"])),
            Err(RosArgsError::Unknown(_))
        ));
    }
}
