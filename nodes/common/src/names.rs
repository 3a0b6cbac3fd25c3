//! ROS 2 name resolution: `~/private`, `relative` under the namespace, `/absolute`, then
//! the first matching `-r from:=to` remap rule.

/// A name that is not a valid ROS 2 topic or service name.
#[derive(Debug, PartialEq, thiserror::Error)]
#[error("invalid ROS name {name:?}: {reason}")]
pub struct NameError {
    pub name: String,
    pub reason: &'static str,
}

/// Resolves a node's topic and service names the way rcl does.
#[derive(Clone, Debug)]
pub struct NameResolver {
    namespace: String,
    node_name: String,
    remaps: Vec<(String, String)>,
    /// Put in front of every resolved name: one robot of several served or driven by one
    /// node (`/robot_3`), as if that robot had a node of its own in that namespace.
    prefix: String,
}

impl NameResolver {
    /// # Errors
    /// A namespace or node name ROS 2 would refuse.
    pub fn new(
        namespace: &str,
        node_name: &str,
        remaps: &[(String, String)],
    ) -> Result<Self, NameError> {
        let namespace = if namespace.is_empty() || namespace == "/" {
            String::new()
        } else if namespace.starts_with('/') {
            namespace.trim_end_matches('/').to_string()
        } else {
            format!("/{}", namespace.trim_end_matches('/'))
        };
        check(&namespace, true)?;
        if node_name.is_empty() || node_name.contains('/') || !valid_tokens(node_name) {
            return Err(NameError {
                name: node_name.into(),
                reason: "node names are one token of [A-Za-z0-9_]",
            });
        }
        let remaps = remaps
            .iter()
            .filter(|(from, _)| !from.starts_with("__"))
            .cloned()
            .collect();
        Ok(Self {
            namespace,
            node_name: node_name.into(),
            remaps,
            prefix: String::new(),
        })
    }

    /// The same resolver with `prefix` (an absolute namespace such as `/robot_3`) put in
    /// front of every name it resolves, after remapping: `scan` → `/robot_3/scan`,
    /// `~/reset_episode` → `/robot_3/sim_stub/reset_episode`. The node's own name is
    /// unchanged.
    ///
    /// # Errors
    /// A prefix that is not an absolute namespace.
    pub fn under(&self, prefix: &str) -> Result<Self, NameError> {
        let prefix = prefix.trim_end_matches('/');
        if !prefix.starts_with('/') {
            return Err(NameError {
                name: prefix.into(),
                reason: "a robot prefix is an absolute namespace",
            });
        }
        check(prefix, false)?;
        Ok(Self {
            prefix: format!("{}{prefix}", self.prefix),
            ..self.clone()
        })
    }

    /// The namespace, `/` for the root one.
    pub fn namespace(&self) -> &str {
        if self.namespace.is_empty() {
            "/"
        } else {
            &self.namespace
        }
    }

    pub fn node_name(&self) -> &str {
        &self.node_name
    }

    /// The fully-qualified node name, e.g. `/robot1/sim_stub`.
    pub fn node_fqn(&self) -> String {
        format!("{}/{}", self.namespace, self.node_name)
    }

    /// Expands `name` to an absolute name, then applies the first remap rule whose left side,
    /// expanded the same way, equals it.
    ///
    /// # Errors
    /// An empty name, empty tokens (`a//b`), or characters outside `[A-Za-z0-9_/~]`.
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        let expanded = self.expand(name)?;
        for (from, to) in &self.remaps {
            if self.expand(from)? == expanded {
                return Ok(format!("{}{}", self.prefix, self.expand(to)?));
            }
        }
        Ok(format!("{}{expanded}", self.prefix))
    }

    fn expand(&self, name: &str) -> Result<String, NameError> {
        if name.is_empty() || name == "~" {
            return Err(NameError {
                name: name.into(),
                reason: "empty name",
            });
        }
        let full = if let Some(rest) = name.strip_prefix('~') {
            format!("{}{}", self.node_fqn(), rest)
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            format!("{}/{}", self.namespace, name)
        };
        check(&full, false)?;
        Ok(full)
    }
}

fn valid_tokens(s: &str) -> bool {
    s.chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
}

fn check(full: &str, allow_empty: bool) -> Result<(), NameError> {
    let err = |reason| {
        Err(NameError {
            name: full.into(),
            reason,
        })
    };
    if full.is_empty() {
        return if allow_empty {
            Ok(())
        } else {
            err("empty name")
        };
    }
    if !valid_tokens(full) {
        return err("only [A-Za-z0-9_] tokens separated by '/' are allowed");
    }
    if full.len() > 1 && (full.ends_with('/') || full.contains("//")) {
        return err("empty token");
    }
    if full
        .split('/')
        .any(|t| t.starts_with(|c: char| c.is_ascii_digit()))
    {
        return err("a token may not start with a digit");
    }
    Ok(())
}

/// Splits an absolute name into ros2-client's namespace + base name.
///
/// # Errors
/// A name ros2-client refuses.
pub fn to_ros2_name(absolute: &str) -> Result<ros2_client::Name, NameError> {
    let (ns, base) = absolute.rsplit_once('/').unwrap_or(("", absolute));
    let ns = if ns.is_empty() { "/" } else { ns };
    ros2_client::Name::new(ns, base).map_err(|_| NameError {
        name: absolute.into(),
        reason: "refused by ros2-client",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_private_relative_and_absolute_names() {
        let r = NameResolver::new("/robot1", "sim_stub", &[]).unwrap();
        assert_eq!(r.resolve("scan").unwrap(), "/robot1/scan");
        assert_eq!(r.resolve("/clock").unwrap(), "/clock");
        assert_eq!(
            r.resolve("~/reset_episode").unwrap(),
            "/robot1/sim_stub/reset_episode"
        );
        let root = NameResolver::new("", "sim_stub", &[]).unwrap();
        assert_eq!(root.resolve("scan").unwrap(), "/scan");
        assert_eq!(root.node_fqn(), "/sim_stub");
    }

    #[test]
    fn remaps_match_after_expansion() {
        let remaps = vec![
            ("scan".to_string(), "/front/scan".to_string()),
            ("__ns".into(), "/x".into()),
        ];
        let r = NameResolver::new("/", "learner", &remaps).unwrap();
        assert_eq!(r.resolve("/scan").unwrap(), "/front/scan");
        assert_eq!(r.resolve("odom").unwrap(), "/odom");
    }

    #[test]
    fn a_robot_prefix_goes_in_front_of_every_resolved_name() {
        let remaps = vec![("scan".to_string(), "front/scan".to_string())];
        let r = NameResolver::new("/", "sim_stub", &remaps).unwrap();
        let robot = r.under("/robot_3").unwrap();
        assert_eq!(robot.resolve("scan").unwrap(), "/robot_3/front/scan");
        assert_eq!(robot.resolve("odom").unwrap(), "/robot_3/odom");
        assert_eq!(
            robot.resolve("~/reset_episode").unwrap(),
            "/robot_3/sim_stub/reset_episode"
        );
        assert_eq!(
            robot.resolve("/reset_world").unwrap(),
            "/robot_3/reset_world"
        );
        assert_eq!(robot.node_fqn(), "/sim_stub", "the node keeps its name");
        assert!(r.under("robot_3").is_err(), "relative prefix");
        assert!(r.under("/3robot").is_err(), "token starting with a digit");
    }

    #[test]
    fn bad_names_are_refused() {
        let r = NameResolver::new("/", "n", &[]).unwrap();
        assert!(r.resolve("").is_err());
        assert!(r.resolve("a//b").is_err());
        assert!(r.resolve("sc an").is_err());
        assert!(r.resolve("9lives").is_err());
        assert!(NameResolver::new("/", "bad/name", &[]).is_err());
    }

    #[test]
    fn ros2_names_split_namespace_and_base() {
        let n = to_ros2_name("/robot1/sim_stub/reset_episode").unwrap();
        assert_eq!(
            n.to_dds_name(
                "rq",
                &ros2_client::NodeName::new("/", "x").unwrap(),
                "Request"
            ),
            "rq/robot1/sim_stub/reset_episodeRequest"
        );
    }
}
