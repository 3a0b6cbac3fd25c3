//! `drive`'s parameters as a ROS 2 node serves them (`ros2 param list/get/set`, rclpy's
//! parameter client, nav2_lifecycle_manager's YAML): the few that can change safely while
//! driving, and the checkpoint's layout, listed so a user sees it but refused with the
//! reason when set.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use ros2_client::{NodeOptions, ParameterValue, parameters::SetParametersResult};

use crate::config::TrainConfig;

/// A parameter that may change while driving: its name and the range it must be in.
struct Live {
    name: &'static str,
    check: fn(&ParameterValue) -> Result<(), String>,
}

fn fraction(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Double(x) if *x > 0.0 && *x <= 1.0 => Ok(()),
        _ => Err("must be a double in (0, 1]".into()),
    }
}

fn margin(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Double(x) if (0.0..=2.0).contains(x) => Ok(()),
        _ => Err("must be a double in [0, 2] (metres)".into()),
    }
}

fn horizon(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Double(x) if *x > 0.0 && *x <= 10.0 => Ok(()),
        _ => Err("must be a double in (0, 10]".into()),
    }
}

fn boolean(v: &ParameterValue) -> Result<(), String> {
    match v {
        ParameterValue::Boolean(_) => Ok(()),
        _ => Err("must be a bool".into()),
    }
}

/// What `ros2 param set` may change while the robot drives.
const LIVE: &[Live] = &[
    Live {
        name: "speed_scale",
        check: fraction,
    },
    Live {
        name: "shield.greedy",
        check: boolean,
    },
    Live {
        name: "shield.margin",
        check: margin,
    },
    Live {
        name: "shield.mover_margin",
        check: margin,
    },
    Live {
        name: "shield.horizon",
        check: horizon,
    },
    Live {
        name: "observation.waypoint_lookahead",
        check: horizon,
    },
];

/// The checkpoint's layout: what the network's input and the training it had were shaped
/// by. Listed, refused when set.
const FIXED: &[&str] = &[
    "control_period",
    "observation.sectors",
    "observation.history",
    "observation.waypoint",
    "observation.trail",
    "observation.scan_memory",
    "observation.tracks",
    "route.source",
];

/// The parameters' values taken from a configuration (`speed_scale` is drive's own).
pub fn values(config: &TrainConfig, speed_scale: f64) -> Vec<(&'static str, ParameterValue)> {
    use ParameterValue::{Boolean, Double, Integer, String};
    let o = &config.observation;
    vec![
        ("speed_scale", Double(speed_scale)),
        ("shield.greedy", Boolean(config.shield.greedy)),
        ("shield.margin", Double(config.shield.margin)),
        ("shield.mover_margin", Double(config.shield.mover_margin)),
        ("shield.horizon", Double(config.shield.horizon)),
        (
            "observation.waypoint_lookahead",
            Double(o.waypoint_lookahead),
        ),
        ("control_period", Double(config.control_period)),
        ("observation.sectors", Integer(o.sectors as i64)),
        ("observation.history", Integer(o.history as i64)),
        ("observation.waypoint", Boolean(o.waypoint)),
        ("observation.trail", Integer(o.trail as i64)),
        ("observation.scan_memory", Integer(o.scan_memory as i64)),
        ("observation.tracks", Integer(o.tracks as i64)),
        (
            "route.source",
            String(format!("{:?}", config.route.source).to_lowercase()),
        ),
    ]
}

/// Values the node itself is about to set on the fixed parameters (a new checkpoint at
/// `configure`); the validator lets exactly those through.
#[derive(Clone, Default)]
pub struct Staged(Arc<Mutex<BTreeMap<String, ParameterValue>>>);

impl Staged {
    /// Sets every value on `node`: the live ones as any client would, the fixed ones
    /// through the stage.
    ///
    /// # Errors
    /// A value the node refused, named.
    pub fn set_all(
        &self,
        node: &pernav_node::middleware::Node,
        values: Vec<(&'static str, ParameterValue)>,
    ) -> Result<(), String> {
        for (name, value) in values {
            if FIXED.contains(&name) {
                self.lock().insert(name.to_string(), value.clone());
            }
            let set = node.set_parameter(name, value);
            self.lock().remove(name);
            set.map_err(|e| format!("parameter `{name}`: {e}"))?;
        }
        Ok(())
    }

    pub fn clear(&self) {
        self.lock().clear();
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<String, ParameterValue>> {
        self.0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// Why `name` may not be set to `value` now (`None`: it may).
pub fn refusal(staged: &Staged, name: &str, value: &ParameterValue) -> Option<String> {
    if let Some(live) = LIVE.iter().find(|l| l.name == name) {
        return (live.check)(value)
            .err()
            .map(|why| format!("`{name}` {why}"));
    }
    if FIXED.contains(&name) {
        if staged.lock().get(name) == Some(value) {
            return None;
        }
        return Some(format!(
            "`{name}` is the checkpoint's layout, fixed while its policy drives (give it \
             with -p at start; changeable: {})",
            LIVE.iter().map(|l| l.name).collect::<Vec<_>>().join(", ")
        ));
    }
    Some(format!("`{name}` is not a parameter of drive"))
}

/// The node's options: every parameter declared with `values`, and the validator. The
/// fixed values are staged, since the store checks declared values too: clear the stage
/// ([`Staged::clear`]) once the node exists.
pub fn options(values: Vec<(&'static str, ParameterValue)>, staged: &Staged) -> NodeOptions {
    let mut options = NodeOptions::new();
    for (name, value) in values {
        if FIXED.contains(&name) {
            staged.lock().insert(name.to_string(), value.clone());
        }
        options = options.declare_parameter(name, value);
    }
    let staged = staged.clone();
    let validator = move |name: &str, value: &ParameterValue| -> SetParametersResult {
        match refusal(&staged, name, value) {
            None => Ok(()),
            Some(why) => Err(why),
        }
    };
    options.parameter_validator(Box::new(validator))
}

/// The live values now in the node's store, laid over `config` (and `speed_scale`).
pub fn read(node: &pernav_node::middleware::Node, config: &mut TrainConfig, speed_scale: &mut f64) {
    let double = |name: &str| match node.get_parameter(name) {
        Some(ParameterValue::Double(x)) => Some(x),
        _ => None,
    };
    if let Some(x) = double("speed_scale") {
        *speed_scale = x;
    }
    if let Some(ParameterValue::Boolean(b)) = node.get_parameter("shield.greedy") {
        config.shield.greedy = b;
    }
    if let Some(x) = double("shield.margin") {
        config.shield.margin = x;
    }
    if let Some(x) = double("shield.mover_margin") {
        config.shield.mover_margin = x;
    }
    if let Some(x) = double("shield.horizon") {
        config.shield.horizon = x;
    }
    if let Some(x) = double("observation.waypoint_lookahead") {
        config.observation.waypoint_lookahead = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_values_are_range_checked_and_the_layout_is_refused_unless_staged() {
        let staged = Staged::default();
        assert_eq!(
            refusal(&staged, "speed_scale", &ParameterValue::Double(0.5)),
            None
        );
        for bad in [0.0, 1.5, f64::NAN] {
            let why = refusal(&staged, "speed_scale", &ParameterValue::Double(bad)).unwrap();
            assert!(
                why.contains("speed_scale") && why.contains("(0, 1]"),
                "{why}"
            );
        }
        assert!(refusal(&staged, "shield.greedy", &ParameterValue::Integer(1)).is_some());
        let sectors = ParameterValue::Integer(30);
        let why = refusal(&staged, "observation.sectors", &sectors).unwrap();
        assert!(
            why.contains("checkpoint's layout") && why.contains("speed_scale"),
            "{why}"
        );
        staged
            .lock()
            .insert("observation.sectors".into(), sectors.clone());
        assert_eq!(refusal(&staged, "observation.sectors", &sectors), None);
        assert!(refusal(&staged, "observation.sectors", &ParameterValue::Integer(31)).is_some());
        staged.clear();
        assert!(refusal(&staged, "observation.sectors", &sectors).is_some());
        assert!(
            refusal(&staged, "nonsense", &sectors)
                .unwrap()
                .contains("not a parameter")
        );
        // Every declared value of a default configuration passes while staged.
        let config = TrainConfig::profile(crate::config::Profile::Paper);
        let values = values(&config, 1.0);
        let _ = options(values.clone(), &staged);
        for (name, value) in &values {
            assert_eq!(refusal(&staged, name, value), None, "{name}");
        }
    }
}
