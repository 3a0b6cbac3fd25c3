//! CDR encoding exactly as ros2-client sends and receives: rustdds's serde CDR adapters
//! behind the 4-byte RTPS encapsulation header.
//!
//! Decoding is for bytes from outside the process: every failure is an [`Error`], never a
//! panic, and a claimed sequence length is never allocated before the bytes are there
//! (serde's `size_hint::cautious` caps pre-allocation; rustdds checks lengths against input).

use rustdds::{
    CDRDeserializerAdapter, CDRSerializerAdapter, RepresentationIdentifier,
    no_key::{DeserializerAdapter, SerializerAdapter},
};

use crate::RosMessage;

/// Why bytes could not be turned into a message, or a message into bytes.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("payload of {len} bytes is shorter than the 4-byte encapsulation header")]
    TooShort { len: usize },
    #[error("unsupported encapsulation {0:02x?} (expected CDR_LE 00 01 or CDR_BE 00 00)")]
    Encapsulation([u8; 2]),
    #[error("cannot decode {ros_type}: {reason}")]
    Decode {
        ros_type: &'static str,
        reason: String,
    },
    #[error("cannot encode {ros_type}: {reason}")]
    Encode {
        ros_type: &'static str,
        reason: String,
    },
}

/// Serializes `message` as CDR little endian with its encapsulation header, the bytes a
/// ros2-client publisher puts in an RTPS DATA submessage.
///
/// # Errors
/// Only if serde refuses the value (no message type of this crate does).
pub fn encode<M: RosMessage>(message: &M) -> Result<Vec<u8>, Error> {
    let payload = CDRSerializerAdapter::<M>::to_bytes(message).map_err(|e| Error::Encode {
        ros_type: M::ROS_TYPE,
        reason: e.to_string(),
    })?;
    let mut bytes = Vec::with_capacity(4 + payload.len());
    bytes.extend_from_slice(&RepresentationIdentifier::CDR_LE.to_bytes());
    bytes.extend_from_slice(&[0, 0]); // options
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Parses an encapsulated CDR payload (either endianness) into `M`. Trailing bytes are
/// accepted: DDS writers may pad a payload to a multiple of 4.
///
/// # Errors
/// [`Error::TooShort`], [`Error::Encapsulation`] for anything but plain CDR, and
/// [`Error::Decode`] for truncated data, bad UTF-8, bad bools or impossible lengths.
pub fn decode<M: RosMessage>(bytes: &[u8]) -> Result<M, Error> {
    if bytes.len() < 4 {
        return Err(Error::TooShort { len: bytes.len() });
    }
    let id = [bytes[0], bytes[1]];
    let encoding = match RepresentationIdentifier::from_bytes(&id) {
        Ok(e) if e == RepresentationIdentifier::CDR_LE || e == RepresentationIdentifier::CDR_BE => {
            e
        }
        _ => return Err(Error::Encapsulation(id)),
    };
    CDRDeserializerAdapter::<M>::from_bytes(&bytes[4..], encoding).map_err(|e| Error::Decode {
        ros_type: M::ROS_TYPE,
        reason: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{geometry_msgs::Twist, sensor_msgs::LaserScan};

    #[test]
    fn twist_has_the_rmw_layout() {
        let bytes = encode(&Twist::planar(0.5, -1.0)).unwrap();
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(bytes.len(), 4 + 6 * 8);
        assert_eq!(&bytes[4..12], &0.5f64.to_le_bytes());
        assert_eq!(&bytes[44..52], &(-1.0f64).to_le_bytes());
        assert_eq!(decode::<Twist>(&bytes).unwrap(), Twist::planar(0.5, -1.0));
    }

    #[test]
    fn absurd_sequence_length_is_an_error_not_an_allocation() {
        let mut bytes = encode(&LaserScan::default()).unwrap();
        // ranges' length prefix sits right after the header (8) + frame_id (4 + 1, padded) + 7 f32.
        let at = 4 + 8 + 8 + 7 * 4;
        bytes[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decode::<LaserScan>(&bytes),
            Err(Error::Decode { .. })
        ));
    }

    #[test]
    fn wrong_header_and_truncation_are_errors() {
        let bytes = encode(&Twist::planar(1.0, 2.0)).unwrap();
        assert!(matches!(
            decode::<Twist>(&bytes[..2]),
            Err(Error::TooShort { len: 2 })
        ));
        let mut pl = bytes.clone();
        pl[1] = 0x03; // PL_CDR_LE: not a plain message payload
        assert!(matches!(decode::<Twist>(&pl), Err(Error::Encapsulation(_))));
        assert!(matches!(
            decode::<Twist>(&bytes[..20]),
            Err(Error::Decode { .. })
        ));
    }
}
