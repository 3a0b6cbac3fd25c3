//! Reading a recording back: every message and `episode` record of an MCAP file, walked
//! record by record so that damage is reported at its byte offset and everything before it
//! is still used (a recording cut short by a full disk or a kill has no summary).

use std::{collections::BTreeMap, path::Path, sync::Arc};

/// The first 8 bytes (and the last 8) of every MCAP file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The largest uncompressed chunk read (pernav writes 1 MiB ones; rosbag2 a few MiB).
const MAX_CHUNK: u64 = 1 << 30;

/// Why a file cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not readable at byte {offset}: {reason}")]
    Damaged {
        path: String,
        offset: u64,
        reason: String,
    },
}

/// Where a file stops being readable.
#[derive(Clone, Debug, PartialEq)]
pub struct Damage {
    pub offset: u64,
    pub reason: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at byte {}: {}", self.offset, self.reason)
    }
}

/// One recorded message, still CDR.
#[derive(Clone, Debug)]
pub struct Message {
    pub topic: Arc<str>,
    pub ros_type: Arc<str>,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// What a recording holds, in file order.
#[derive(Clone, Debug, Default)]
pub struct Bag {
    pub profile: String,
    pub messages: Vec<Message>,
    /// The `episode` metadata records.
    pub episodes: Vec<BTreeMap<String, String>>,
    /// Where reading stopped short, if it did: no footer, a cut or corrupt record.
    pub damage: Option<Damage>,
}

impl Bag {
    /// Reads `path` as far as it is readable.
    ///
    /// # Errors
    /// The file cannot be opened, or it does not start as an MCAP file.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&bytes).map_err(|d| ReadError::Damaged {
            path: path.display().to_string(),
            offset: d.offset,
            reason: d.reason,
        })
    }

    /// Reads an MCAP file held in memory.
    ///
    /// # Errors
    /// It does not start with MCAP's magic and header.
    pub fn parse(bytes: &[u8]) -> Result<Self, Damage> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(Damage {
                offset: 0,
                reason: "not an MCAP file (no MCAP magic)".into(),
            });
        }
        let mut bag = Self::default();
        let mut reader = Reader::default();
        let mut offset = MAGIC.len();
        loop {
            let damage = |reason: String| Damage {
                offset: offset as u64,
                reason,
            };
            if offset == bytes.len() {
                bag.damage = Some(damage("the file ends without a footer (cut short)".into()));
                break;
            }
            if bytes.len() - offset < 9 {
                bag.damage = Some(damage(format!(
                    "a record header needs 9 bytes, the file has {} left (cut short)",
                    bytes.len() - offset
                )));
                break;
            }
            let op = bytes[offset];
            let len = u64::from_le_bytes(bytes[offset + 1..offset + 9].try_into().expect("8"));
            let body = offset + 9;
            let left = (bytes.len() - body) as u64;
            if len > left {
                bag.damage = Some(damage(format!(
                    "record 0x{op:02x} claims {len} bytes, the file has {left} left (cut short)"
                )));
                break;
            }
            let end = body + len as usize;
            let record = match mcap::parse_record(op, &bytes[body..end]) {
                Ok(r) => r,
                Err(e) => {
                    bag.damage = Some(damage(format!("record 0x{op:02x}: {e}")));
                    break;
                }
            };
            if offset == MAGIC.len() {
                match &record {
                    mcap::records::Record::Header(h) => bag.profile.clone_from(&h.profile),
                    _ => return Err(damage("the first record is not a header".into())),
                }
            }
            if let mcap::records::Record::Footer(_) = record {
                if bytes.len() - end != MAGIC.len() || &bytes[end..] != MAGIC {
                    bag.damage = Some(Damage {
                        offset: end as u64,
                        reason: "no closing MCAP magic after the footer".into(),
                    });
                }
                break;
            }
            if let Err(reason) = reader.take(record, &mut bag) {
                bag.damage = Some(damage(reason));
                break;
            }
            offset = end;
        }
        Ok(bag)
    }
}

#[derive(Default)]
struct Reader {
    schemas: BTreeMap<u16, Arc<str>>,
    channels: BTreeMap<u16, (Arc<str>, Arc<str>)>,
}

impl Reader {
    fn take(&mut self, record: mcap::records::Record<'_>, bag: &mut Bag) -> Result<(), String> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name.as_str().into());
            }
            Record::Channel(c) => {
                let ros_type = self
                    .schemas
                    .get(&c.schema_id)
                    .cloned()
                    .unwrap_or_else(|| "".into());
                self.channels
                    .insert(c.id, (c.topic.as_str().into(), ros_type));
            }
            Record::Message { header, data } => {
                let (topic, ros_type) = self
                    .channels
                    .get(&header.channel_id)
                    .cloned()
                    .ok_or_else(|| format!("a message on unknown channel {}", header.channel_id))?;
                bag.messages.push(Message {
                    topic,
                    ros_type,
                    log_time: header.log_time,
                    data: data.into_owned(),
                });
            }
            Record::Chunk { header, data } => {
                // A corrupt header must not make the reader allocate what it claims.
                if header.uncompressed_size > MAX_CHUNK {
                    return Err(format!(
                        "a chunk claims {} bytes uncompressed (at most {MAX_CHUNK} are read)",
                        header.uncompressed_size
                    ));
                }
                let inner = mcap::read::ChunkReader::new(header, &data)
                    .map_err(|e| format!("chunk: {e}"))?;
                for record in inner {
                    self.take(record.map_err(|e| format!("chunk: {e}"))?, bag)?;
                }
            }
            Record::Metadata(m) if m.name == "episode" => bag.episodes.push(m.metadata),
            _ => {}
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Recorder;
    use pernav_msgs::geometry_msgs::Twist;

    fn recording(n: u64) -> Vec<u8> {
        let path =
            std::env::temp_dir().join(format!("pernav-playback-{}-{n}.mcap", std::process::id()));
        let recorder = Recorder::create(&path).unwrap();
        let cmd = recorder
            .channel::<Twist>("/cmd_vel", &crate::ros::COMMAND)
            .unwrap();
        for i in 0..n {
            // The recorder drops what its full queue cannot take (a node must never wait on
            // it); on a loaded machine the writer falls behind, so each message is offered
            // again until it is taken, or the file would have gaps the tests do not expect.
            loop {
                let dropped = recorder.dropped();
                recorder.log(&cmd, i, &Twist::planar(i as f64, 0.0));
                if recorder.dropped() == dropped {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        recorder.metadata("episode", BTreeMap::from([("index".into(), "0".into())]));
        recorder.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        bytes
    }

    #[test]
    fn a_whole_file_reads_back_with_no_damage() {
        let bag = Bag::parse(&recording(100)).unwrap();
        assert_eq!(bag.profile, "ros2");
        assert_eq!(bag.messages.len(), 100);
        assert_eq!(bag.episodes.len(), 1);
        assert_eq!(bag.damage, None);
        let t: Twist = pernav_msgs::cdr::decode(&bag.messages[7].data).unwrap();
        assert_eq!(t.linear.x, 7.0);
    }

    #[test]
    fn a_cut_file_reads_up_to_the_cut_and_names_its_offset() {
        let bytes = recording(100_000);
        let cut = bytes.len() * 2 / 3;
        let bag = Bag::parse(&bytes[..cut]).unwrap();
        let damage = bag.damage.expect("damage");
        assert!(damage.offset <= cut as u64, "{damage}");
        assert!(damage.reason.contains("cut short"), "{damage}");
        assert!(!bag.messages.is_empty() && bag.messages.len() < 100_000);
        for (i, m) in bag.messages.iter().enumerate() {
            assert_eq!(
                m.log_time, i as u64,
                "messages before the cut are whole and in order"
            );
        }
    }

    #[test]
    fn garbage_is_refused_at_byte_zero_and_a_flipped_byte_is_named() {
        assert_eq!(Bag::parse(b"hello world").unwrap_err().offset, 0);
        let mut bytes = recording(100);
        // Flip bytes in the middle of the first chunk's compressed body.
        let mut at = MAGIC.len();
        let chunk = loop {
            let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            if bytes[at] == 0x06 {
                break at;
            }
            at += 9 + len;
        };
        let len = u64::from_le_bytes(bytes[chunk + 1..chunk + 9].try_into().unwrap()) as usize;
        let at = chunk + 9 + len / 2;
        bytes[at] ^= 0xff;
        bytes[at + 1] ^= 0xff;
        let bag = Bag::parse(&bytes).unwrap();
        let damage = bag.damage.expect("damage");
        assert_eq!(damage.offset, chunk as u64, "{damage}");
        // A chunk header claiming 2^62 bytes: refused at that chunk, nothing allocated.
        let mut bytes = recording(100);
        // Chunk body: start time, end time (8 + 8), then the uncompressed size.
        bytes[chunk + 9 + 16..chunk + 9 + 24].copy_from_slice(&(1u64 << 62).to_le_bytes());
        let damage = Bag::parse(&bytes).unwrap().damage.expect("damage");
        assert_eq!(damage.offset, chunk as u64, "{damage}");
        assert!(damage.reason.contains("uncompressed"), "{damage}");
    }
}
