//! The Rust types of our interfaces and their `.srv`/`.msg` files cannot drift: serde-reflection
//! reads the Rust fields, a small parser reads the .srv, and both must list the same
//! names and ROS types in the same order.

use pernav_msgs::{
    RosMessage,
    pernav_msgs::{
        RESET_EPISODE_SRV, ResetEpisodeRequest, ResetEpisodeResponse, TRANSITION_BATCH_MSG,
        TransitionBatch, WEIGHTS_MSG, Weights,
    },
};
use serde_reflection::{ContainerFormat, Format, Named, Tracer, TracerConfig};

/// `(ros_type, name)` per field of one half of a .srv.
fn parse_fields(section: &str) -> Vec<(String, String)> {
    section
        .lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .map(|l| {
            let mut it = l.split_whitespace();
            let (ty, name) = (it.next().unwrap(), it.next().expect("field without a name"));
            assert!(
                it.next().is_none(),
                "constants and defaults are not used here: {l}"
            );
            (ty.to_string(), name.to_string())
        })
        .collect()
}

/// The ROS spelling of a traced Rust field format.
fn ros_type(format: &Format) -> String {
    match format {
        Format::Bool => "bool".into(),
        Format::U8 => "uint8".into(),
        Format::U32 => "uint32".into(),
        Format::U64 => "uint64".into(),
        Format::I32 => "int32".into(),
        Format::I64 => "int64".into(),
        Format::F32 => "float32".into(),
        Format::F64 => "float64".into(),
        Format::Str => "string".into(),
        Format::Seq(inner) => format!("{}[]", ros_type(inner)),
        Format::TypeName(name) => {
            let mut full = None;
            macro_rules! find {
                ($t:ty) => {
                    if std::any::type_name::<$t>().rsplit("::").next() == Some(name.as_str()) {
                        let (package, _, n) = <$t as RosMessage>::parts();
                        full = Some(format!("{package}/{n}"));
                    }
                };
            }
            pernav_msgs::for_each_message_type!(find);
            full.unwrap_or_else(|| panic!("{name} is not a known ROS type"))
        }
        other => panic!("no ROS mapping for {other:?}"),
    }
}

fn rust_fields<T: serde::de::DeserializeOwned>() -> Vec<(String, String)> {
    let mut tracer = Tracer::new(TracerConfig::default());
    let samples = serde_reflection::Samples::new();
    let (format, _) = tracer.trace_type::<T>(&samples).unwrap();
    let registry = tracer.registry().unwrap();
    let Format::TypeName(name) = format else {
        panic!("not a struct")
    };
    let Some(ContainerFormat::Struct(fields)) = registry.get(&name) else {
        panic!("{name} is not a struct")
    };
    fields
        .iter()
        .map(|Named { name, value }| (ros_type(value), name.clone()))
        .collect()
}

#[test]
fn reset_episode_rust_types_match_the_srv_file() {
    let (request, response) = RESET_EPISODE_SRV
        .split_once("\n---\n")
        .expect("srv has a --- separator");
    assert_eq!(rust_fields::<ResetEpisodeRequest>(), parse_fields(request));
    assert_eq!(
        rust_fields::<ResetEpisodeResponse>(),
        parse_fields(response)
    );
}

#[test]
fn ape_x_message_rust_types_match_the_msg_files() {
    assert_eq!(
        rust_fields::<TransitionBatch>(),
        parse_fields(TRANSITION_BATCH_MSG)
    );
    assert_eq!(rust_fields::<Weights>(), parse_fields(WEIGHTS_MSG));
}
