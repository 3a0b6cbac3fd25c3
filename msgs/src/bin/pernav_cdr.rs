//! `pernav_cdr`: converts between YAML values and ROS 2 CDR payloads (hex, one per line)
//! for any pernav message type, through the exact path ros2-client uses on the wire.
//!
//!     pernav_cdr encode sensor_msgs/msg/LaserScan < values.yaml   # one hex line per document
//!     pernav_cdr decode nav_msgs/msg/Odometry < payloads.hex      # one YAML document per line
//!     pernav_cdr types
//!
//! A payload that does not decode gives the document `{error: "..."}` and the tool goes on.

use std::io::{Read, Write};

use anyhow::{Context, Result, bail};
use pernav_msgs::{RosMessage, cdr};

fn encode<M: RosMessage>(input: &str, out: &mut impl Write) -> Result<()> {
    for (i, doc) in serde_yaml_ng::Deserializer::from_str(input).enumerate() {
        let value = M::deserialize(doc)
            .with_context(|| format!("document {i} is not a {}", M::ROS_TYPE))?;
        writeln!(out, "{}", hex(&cdr::encode(&value)?))?;
    }
    Ok(())
}

fn decode<M: RosMessage>(input: &str, out: &mut impl Write) -> Result<()> {
    for (i, line) in input.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let bytes = unhex(line).with_context(|| format!("line {}: not hex", i + 1))?;
        let doc = match cdr::decode::<M>(&bytes) {
            Ok(value) => serde_yaml_ng::to_string(&value)?,
            Err(e) => serde_yaml_ng::to_string(&std::collections::BTreeMap::from([(
                "error",
                e.to_string(),
            )]))?,
        };
        write!(out, "---\n{doc}")?;
    }
    Ok(())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Result<Vec<u8>> {
    if !s.len().is_multiple_of(2) {
        bail!("odd number of hex digits");
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).context("bad hex digit"))
        .collect()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: pernav_cdr (encode|decode) ROS_TYPE < input | pernav_cdr types";
    let (mode, ros_type) = match args.as_slice() {
        [m] if m == "types" => {
            macro_rules! list {
                ($t:ty) => {
                    println!("{}", <$t as RosMessage>::ROS_TYPE);
                };
            }
            pernav_msgs::for_each_message_type!(list);
            return Ok(());
        }
        [m, t] if m == "encode" || m == "decode" => (m.as_str(), t.as_str()),
        _ => bail!("{usage}"),
    };
    let mut input = String::new();
    std::io::stdin()
        .lock()
        .read_to_string(&mut input)
        .context("reading stdin")?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut found = false;
    macro_rules! dispatch {
        ($t:ty) => {
            if !found && ros_type == <$t as RosMessage>::ROS_TYPE {
                found = true;
                if mode == "encode" {
                    encode::<$t>(&input, &mut out)?
                } else {
                    decode::<$t>(&input, &mut out)?
                }
            }
        };
    }
    pernav_msgs::for_each_message_type!(dispatch);
    if !found {
        bail!("unknown type {ros_type:?} (see `pernav_cdr types`)");
    }
    out.flush()?;
    Ok(())
}
