//! ROS 2 parameter files (`node: {ros__parameters: {...}}`, `/**` wildcard) and `-p`
//! overrides, deserialized into a node's typed config with errors that name the field.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde_yaml_ng::{Mapping, Value};

/// A parameter file or value that cannot be used, with the file and field it came from.
#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("cannot read parameter file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not YAML: {source}")]
    Yaml {
        path: PathBuf,
        source: serde_yaml_ng::Error,
    },
    #[error("{path}: {reason}")]
    Layout { path: PathBuf, reason: String },
    #[error("-p {name}:={value}: {reason}")]
    Override {
        name: String,
        value: String,
        reason: String,
    },
    #[error("parameter `{field}`: {reason}")]
    Invalid { field: String, reason: String },
}

/// Dotted parameter names nest at most this deep: names are applied recursively, and
/// `a.a.a…` from a hostile file or `-p` must be an error, not a stack overflow.
pub const MAX_NAME_DEPTH: usize = 32;

/// At most the first 80 characters of a name or value, for error messages: a hostile one
/// may be megabytes long.
fn shown(text: &str) -> String {
    text.chars().take(80).collect()
}

/// Refuses a name with an empty part, and a name that with the keys of its (mapping)
/// value nests deeper than [`MAX_NAME_DEPTH`].
fn check_name(name: &str, value: &Value) -> Result<(), String> {
    fn depth(value: &Value) -> usize {
        match value {
            Value::Mapping(m) => m
                .iter()
                .filter_map(|(k, v)| Some(k.as_str()?.split('.').count() + depth(v)))
                .max()
                .unwrap_or(0),
            _ => 0,
        }
    }
    if name.split('.').any(str::is_empty) {
        return Err(format!(
            "parameter name `{}` has an empty part",
            shown(name)
        ));
    }
    if name.split('.').count() + depth(value) > MAX_NAME_DEPTH {
        return Err(format!(
            "parameter names nest deeper than {MAX_NAME_DEPTH} levels"
        ));
    }
    Ok(())
}

/// A node's parameters as a nested YAML mapping (dotted names are nested keys).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Parameters {
    values: Mapping,
}

impl Parameters {
    pub fn new() -> Self {
        Self::default()
    }

    /// Merges the sections of `path` that apply to the node `node_fqn` (e.g. `/sim_stub`):
    /// `/**`, `/**/name`, `name`, and `/ns/name`, in file order, later keys winning.
    ///
    /// # Errors
    /// Unreadable or non-YAML files, and sections without a `ros__parameters` mapping.
    pub fn merge_file(&mut self, path: &Path, node_fqn: &str) -> Result<(), ParamError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamError::Read {
            path: path.into(),
            source,
        })?;
        self.merge_str(&text, path, node_fqn)
    }

    /// [`Parameters::merge_file`] on text already read; `path` names it in errors.
    ///
    /// # Errors
    /// As [`Parameters::merge_file`], but for reading.
    pub fn merge_str(&mut self, text: &str, path: &Path, node_fqn: &str) -> Result<(), ParamError> {
        let doc: Value = serde_yaml_ng::from_str(text).map_err(|source| ParamError::Yaml {
            path: path.into(),
            source,
        })?;
        let layout = |reason: String| ParamError::Layout {
            path: path.into(),
            reason,
        };
        let Value::Mapping(nodes) = doc else {
            return Err(layout(
                "top level must map node names to {ros__parameters: ...}".into(),
            ));
        };
        let base = node_fqn.rsplit('/').next().unwrap_or(node_fqn);
        for (key, section) in nodes {
            let Some(key) = key.as_str() else {
                return Err(layout(format!("node key {key:?} is not a string")));
            };
            let applies = key == "/**"
                || key == base
                || key == node_fqn
                || key
                    .strip_prefix("/**")
                    .is_some_and(|rest| rest == format!("/{base}"));
            if !applies {
                continue;
            }
            let params = section
                .as_mapping()
                .and_then(|m| m.get("ros__parameters"))
                .ok_or_else(|| {
                    layout(format!("section `{key}` has no `ros__parameters` mapping"))
                })?;
            let Value::Mapping(params) = params else {
                return Err(layout(format!("`{key}.ros__parameters` is not a mapping")));
            };
            for (name, value) in params {
                let name = name
                    .as_str()
                    .ok_or_else(|| layout(format!("parameter name {name:?} is not a string")))?;
                check_name(name, value).map_err(|reason| layout(format!("`{key}`: {reason}")))?;
                set_path(&mut self.values, name, value.clone());
            }
        }
        Ok(())
    }

    /// Applies `-p name:=value`; the value is parsed as YAML like rcl does (`3` is an
    /// integer, `true` a bool, `[1, 2]` a list, anything else a string).
    ///
    /// # Errors
    /// A value that is not YAML.
    pub fn set_override(&mut self, name: &str, value: &str) -> Result<(), ParamError> {
        let parsed: Value = serde_yaml_ng::from_str(value).map_err(|e| ParamError::Override {
            name: shown(name),
            value: shown(value),
            reason: e.to_string(),
        })?;
        check_name(name, &parsed).map_err(|reason| ParamError::Override {
            name: shown(name),
            value: shown(value),
            reason,
        })?;
        set_path(&mut self.values, name, parsed);
        Ok(())
    }

    /// These parameters laid over `base` (e.g. a profile's defaults), nested keys merged.
    pub fn over(&self, base: Value) -> Parameters {
        let mut values = match base {
            Value::Mapping(m) => m,
            _ => Mapping::new(),
        };
        for (k, v) in &self.values {
            if let Some(k) = k.as_str() {
                set_path(&mut values, k, v.clone());
            }
        }
        Parameters { values }
    }

    pub fn get(&self, name: &str) -> Option<&Value> {
        get_path(&self.values, name)
    }

    /// Takes a top-level parameter out (one a binary reads itself rather than its config).
    pub fn remove(&mut self, name: &str) -> Option<Value> {
        self.values.remove(name)
    }

    /// Deserializes into a node's config. Use `#[serde(deny_unknown_fields)]` on it so a
    /// misspelt parameter is an error rather than silently ignored.
    ///
    /// # Errors
    /// [`ParamError::Invalid`] naming the dotted path of the first bad field.
    pub fn deserialize<T: DeserializeOwned>(&self) -> Result<T, ParamError> {
        let value = Value::Mapping(self.values.clone());
        serde_path_to_error::deserialize(value).map_err(|e| ParamError::Invalid {
            field: e.path().to_string(),
            reason: e.into_inner().to_string(),
        })
    }
}

fn set_path(map: &mut Mapping, dotted: &str, value: Value) {
    match dotted.split_once('.') {
        None => match (map.get_mut(dotted), value) {
            // Nested mappings merge key by key, as ROS flattens them to dotted names.
            (Some(Value::Mapping(old)), Value::Mapping(new)) => {
                for (k, v) in new {
                    if let Some(k) = k.as_str() {
                        set_path(old, k, v);
                    }
                }
            }
            (_, value) => {
                map.insert(Value::String(dotted.into()), value);
            }
        },
        Some((head, rest)) => {
            let entry = map
                .entry(Value::String(head.into()))
                .or_insert_with(|| Value::Mapping(Mapping::new()));
            if !entry.is_mapping() {
                *entry = Value::Mapping(Mapping::new());
            }
            if let Value::Mapping(inner) = entry {
                set_path(inner, rest, value);
            }
        }
    }
}

fn get_path<'a>(map: &'a Mapping, dotted: &str) -> Option<&'a Value> {
    match dotted.split_once('.') {
        None => map.get(dotted),
        Some((head, rest)) => get_path(map.get(head)?.as_mapping()?, rest),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Config {
        rate: f64,
        mode: String,
        lidar: Lidar,
    }
    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Lidar {
        beams: u32,
    }

    fn write(text: &str) -> tempfile_path::TempPath {
        tempfile_path::TempPath::new(text)
    }

    mod tempfile_path {
        pub struct TempPath(pub std::path::PathBuf);
        impl TempPath {
            pub fn new(text: &str) -> Self {
                use std::sync::atomic::{AtomicU32, Ordering};
                static N: AtomicU32 = AtomicU32::new(0);
                let p = std::env::temp_dir().join(format!(
                    "pernav-params-{}-{}.yaml",
                    std::process::id(),
                    N.fetch_add(1, Ordering::Relaxed)
                ));
                std::fs::write(&p, text).unwrap();
                Self(p)
            }
        }
        impl Drop for TempPath {
            fn drop(&mut self) {
                let _ = std::fs::remove_file(&self.0);
            }
        }
    }

    #[test]
    fn wildcard_then_node_sections_then_overrides() {
        let f = write(
            "/**:\n  ros__parameters:\n    rate: 10.0\n    mode: realtime\n    lidar: {beams: 90}\n\
             other:\n  ros__parameters:\n    rate: 99.0\n\
             sim_stub:\n  ros__parameters:\n    lidar.beams: 360\n",
        );
        let mut p = Parameters::new();
        p.merge_file(&f.0, "/sim_stub").unwrap();
        p.set_override("mode", "lockstep").unwrap();
        let c: Config = p.deserialize().unwrap();
        assert_eq!(
            c,
            Config {
                rate: 10.0,
                mode: "lockstep".into(),
                lidar: Lidar { beams: 360 }
            }
        );
    }

    #[test]
    fn names_nested_past_the_limit_are_errors_not_stack_overflows() {
        let deep = vec!["a"; 100_000].join(".");
        let mut p = Parameters::new();
        let e = p.set_override(&deep, "1").unwrap_err().to_string();
        assert!(e.contains("deeper than 32"), "{e}");
        // YAML keys stop at 1024 characters; nesting through a mapping value is still counted.
        let nested = vec!["a"; 300].join(".");
        let e = p
            .set_override("agent", &format!("{{{nested}: 1}}"))
            .unwrap_err();
        assert!(e.to_string().contains("deeper than 32"), "{e}");
        let e = p.set_override("a..b", "1").unwrap_err().to_string();
        assert!(e.contains("empty part"), "{e}");
        let text = format!("learner:\n  ros__parameters:\n    {deep}: 1\n");
        let e = p
            .merge_str(&text, Path::new("deep.yaml"), "/learner")
            .unwrap_err();
        assert!(e.to_string().contains("deep.yaml"), "{e}");
        // The limit leaves real names alone.
        p.set_override("agent.gamma", "0.9").unwrap();
        p.set_override("observation", "{range: {scale: 3.5}}")
            .unwrap();
        assert_eq!(p.get("observation.range.scale"), Some(&Value::from(3.5)));
    }

    #[test]
    fn errors_name_the_field() {
        let mut p = Parameters::new();
        p.set_override("rate", "1.0").unwrap();
        p.set_override("mode", "x").unwrap();
        p.set_override("lidar.beams", "-3").unwrap();
        let e = p.deserialize::<Config>().unwrap_err().to_string();
        assert!(e.contains("lidar.beams"), "{e}");
        p.set_override("lidar.beams", "3").unwrap();
        p.set_override("lidar.bemas", "3").unwrap();
        let e = p.deserialize::<Config>().unwrap_err().to_string();
        assert!(e.contains("bemas"), "{e}");
    }

    #[test]
    fn a_section_without_ros_parameters_is_refused() {
        let f = write("sim_stub:\n  rate: 3\n");
        let e = Parameters::new().merge_file(&f.0, "/sim_stub").unwrap_err();
        assert!(e.to_string().contains("ros__parameters"), "{e}");
    }
}
