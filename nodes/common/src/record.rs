//! `--record FILE.mcap`: messages written in rosbag2's MCAP layout, so `ros2 bag play`,
//! `rosbags`, Foxglove and the `mcap` CLI open the file as they open a bag that
//! `ros2 bag record --storage mcap` wrote.
//!
//! The layout (rosbag2_storage_mcap): profile `ros2`; a `ros2msg` schema per type; a `cdr`
//! channel per topic with its `offered_qos_profiles`; a `rosbag2` metadata record holding
//! the bag's `serialized_metadata`. Log times are the messages' sim time, as a bag recorded
//! with `use_sim_time` has them. Episode boundaries are metadata records named `episode`.
//!
//! The control loop never waits on the disk: it encodes and hands each message to a bounded
//! queue that a writer thread drains; a full queue drops the message and counts it. A
//! failed write (a full disk) stops the recording, is logged at once and returned by
//! [`Recorder::finish`]; the chunks written before it stay readable.

use std::{
    collections::BTreeMap,
    fs::File,
    io::{BufWriter, Seek, SeekFrom, Write},
    path::{Path, PathBuf},
    sync::{
        Arc, Mutex,
        atomic::{AtomicU64, Ordering},
        mpsc,
    },
    thread,
    time::{Duration, Instant},
};

use pernav_msgs::RosMessage;
use ros2_client::{
    QosProfile,
    qos::{Durability, History, Reliability},
};

/// Messages waiting for the writer thread before new ones are dropped (about 4 s of one
/// robot's topics at 10 Hz control, 100 Hz odometry).
pub const QUEUE: usize = 4096;

/// Chunks close at this size (before compression) or after [`FLUSH_EVERY`]: what a
/// killed process can lose is the open chunk.
const CHUNK_SIZE: u64 = 1 << 20;
const FLUSH_EVERY: Duration = Duration::from_secs(2);

/// Why a recording could not start, or stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("--record {path}: cannot create the file: {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "recording {path} stopped at byte {offset}: {reason}; the {offset} bytes before stay readable"
    )]
    Write {
        path: PathBuf,
        offset: u64,
        reason: String,
    },
    #[error("recording {path}: {ros_type} has no ros2msg definition (pernav_msgs::schema)")]
    NoSchema {
        path: PathBuf,
        ros_type: &'static str,
    },
    #[error("the writer thread of {path} panicked")]
    Panicked { path: PathBuf },
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recorded {
    pub messages: u64,
    pub episodes: u64,
    /// Dropped because the queue was full (the disk fell behind) or after a failed write.
    pub dropped: u64,
    pub bytes: u64,
}

/// A topic of the recording, from [`Recorder::channel`].
#[derive(Clone, Debug)]
pub struct Channel {
    id: u16,
    topic: Arc<str>,
}

impl Channel {
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

enum Item {
    Channel {
        id: u16,
        topic: Arc<str>,
        ros_type: &'static str,
        definition: &'static str,
        qos: String,
    },
    Message {
        channel: u16,
        log_time: u64,
        data: Vec<u8>,
    },
    Metadata {
        name: String,
        fields: BTreeMap<String, String>,
    },
}

/// A recording in progress: shared by the threads that log to it.
pub struct Recorder {
    path: PathBuf,
    queue: mpsc::SyncSender<Item>,
    /// New channels, unbounded: never dropped and never waited for. The writer takes all
    /// of them before each message, so a channel is in the file before its first message.
    registrations: mpsc::Sender<Item>,
    channels: Mutex<Vec<(Arc<str>, &'static str, u16)>>,
    dropped: Arc<AtomicU64>,
    writer: Mutex<Option<thread::JoinHandle<Result<Recorded, RecordError>>>>,
}

impl Recorder {
    /// Starts recording to `path` (created or truncated).
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::to_writer(
            path,
            BufWriter::with_capacity(1 << 16, file),
        ))
    }

    /// Records to any seekable writer (buffered here); `path` names it in messages and in
    /// the bag's metadata.
    pub fn to_writer<W: Write + Seek + Send + 'static>(path: &Path, out: W) -> Self {
        let (queue, items) = mpsc::sync_channel(QUEUE);
        let (channels, registered) = mpsc::channel();
        let dropped = Arc::new(AtomicU64::new(0));
        let thread_path = path.to_path_buf();
        let thread_dropped = dropped.clone();
        let writer = thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || write_all(&thread_path, out, &items, &registered, &thread_dropped))
            .expect("spawning the recording thread");
        Self {
            path: path.to_path_buf(),
            queue,
            registrations: channels,
            channels: Mutex::new(Vec::new()),
            dropped,
            writer: Mutex::new(Some(writer)),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The channel of `topic` for `M`, offered with `qos` (added on first use).
    ///
    /// # Errors
    /// `M` has no ros2msg definition.
    pub fn channel<M: RosMessage>(
        &self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<Channel, RecordError> {
        let mut channels = self.channels.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((t, _, id)) = channels
            .iter()
            .find(|(t, ty, _)| &**t == topic && *ty == M::ROS_TYPE)
        {
            return Ok(Channel {
                id: *id,
                topic: t.clone(),
            });
        }
        let definition =
            pernav_msgs::schema::definition(M::ROS_TYPE).ok_or_else(|| RecordError::NoSchema {
                path: self.path.clone(),
                ros_type: M::ROS_TYPE,
            })?;
        let id = u16::try_from(channels.len() + 1).unwrap_or(u16::MAX);
        let topic: Arc<str> = topic.into();
        channels.push((topic.clone(), M::ROS_TYPE, id));
        let _ = self.registrations.send(Item::Channel {
            id,
            topic: topic.clone(),
            ros_type: M::ROS_TYPE,
            definition,
            qos: offered_qos_yaml(qos),
        });
        Ok(Channel { id, topic })
    }

    /// Queues an encoded message (its CDR bytes, encapsulation header first); drops it if
    /// the queue is full.
    pub fn write(&self, channel: &Channel, log_time: u64, data: Vec<u8>) {
        self.offer(Item::Message {
            channel: channel.id,
            log_time,
            data,
        });
    }

    /// Encodes and queues `message`.
    pub fn log<M: RosMessage>(&self, channel: &Channel, log_time: u64, message: &M) {
        match pernav_msgs::cdr::encode(message) {
            Ok(data) => self.write(channel, log_time, data),
            Err(e) => tracing::warn!("recording {}: {e}", channel.topic),
        }
    }

    /// An MCAP metadata record (`episode`: where one starts or ends, and how).
    pub fn metadata(&self, name: &str, fields: BTreeMap<String, String>) {
        self.offer(Item::Metadata {
            name: name.into(),
            fields,
        });
    }

    fn offer(&self, item: Item) {
        if self.queue.try_send(item).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Messages dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Writes the summary and closes the file; returns what it holds.
    ///
    /// # Errors
    /// A write failed (the file keeps what was written before it).
    pub fn finish(self) -> Result<Recorded, RecordError> {
        let Self {
            path,
            queue,
            registrations,
            writer,
            ..
        } = self;
        drop((queue, registrations));
        let handle = writer.lock().unwrap_or_else(|e| e.into_inner()).take();
        match handle.map(thread::JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(RecordError::Panicked { path }),
            None => Ok(Recorded::default()),
        }
    }
}

/// rosbag2's `offered_qos_profiles` (metadata version 9: enum names, lower case).
pub fn offered_qos_yaml(qos: &QosProfile) -> String {
    let (history, depth) = match qos.history {
        History::KeepAll => ("keep_all", 0),
        History::KeepLast { depth } => ("keep_last", depth),
    };
    let reliability = match qos.reliability {
        Reliability::BestEffort => "best_effort",
        Reliability::Reliable { .. } => "reliable",
    };
    let durability = match qos.durability {
        Durability::TransientLocal => "transient_local",
        Durability::Volatile => "volatile",
    };
    let infinite = "{sec: 9223372036, nsec: 854775807}";
    format!(
        "- history: {history}\n  depth: {depth}\n  reliability: {reliability}\n  durability: {durability}\n  \
         deadline: {infinite}\n  lifespan: {infinite}\n  liveliness: automatic\n  \
         liveliness_lease_duration: {infinite}\n  avoid_ros_namespace_conventions: false"
    )
}

/// Counts the bytes the file took, so a failure can say where the readable part ends.
struct Counted<W> {
    inner: W,
    position: u64,
}

impl<W: Write> Write for Counted<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.position += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Counted<W> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.position = self.inner.seek(pos)?;
        Ok(self.position)
    }
}

struct TopicCount {
    topic: Arc<str>,
    ros_type: &'static str,
    qos: String,
    messages: u64,
}

/// The writer thread: drains the queue into the file until every sender is gone.
fn write_all<W: Write + Seek>(
    path: &Path,
    out: W,
    items: &mpsc::Receiver<Item>,
    registered: &mpsc::Receiver<Item>,
    dropped: &AtomicU64,
) -> Result<Recorded, RecordError> {
    // Counted under the buffer: a failure's offset is what the file itself took.
    let mut file = BufWriter::with_capacity(
        1 << 16,
        Counted {
            inner: out,
            position: 0,
        },
    );
    let mut topics: BTreeMap<u16, TopicCount> = BTreeMap::new();
    let mut recorded = Recorded::default();
    let mut bounds: Option<(u64, u64)> = None;
    let result = (|| -> Result<(), mcap::McapError> {
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("pernav ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            // zstd's fastest level: scans compress about as well, at a fraction of the CPU.
            .compression_level(1)
            .chunk_size(Some(CHUNK_SIZE))
            .create(&mut file)?;
        let mut sequence = 0u32;
        let mut last_flush = Instant::now();
        let mut unflushed = false;
        loop {
            let item = match items.recv_timeout(FLUSH_EVERY) {
                Ok(item) => item,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if unflushed {
                        writer.flush()?;
                        unflushed = false;
                        last_flush = Instant::now();
                    }
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            };
            for item in registered.try_iter().chain(std::iter::once(item)) {
                match item {
                    channel @ Item::Channel { .. } => {
                        add_channel(&mut writer, &mut topics, channel)?
                    }
                    Item::Message {
                        channel,
                        log_time,
                        data,
                    } => {
                        sequence = sequence.wrapping_add(1);
                        writer.write_to_known_channel(
                            &mcap::records::MessageHeader {
                                channel_id: channel,
                                sequence,
                                log_time,
                                publish_time: log_time,
                            },
                            &data,
                        )?;
                        recorded.messages += 1;
                        if let Some(t) = topics.get_mut(&channel) {
                            t.messages += 1;
                        }
                        bounds = Some(bounds.map_or((log_time, log_time), |(a, b)| {
                            (a.min(log_time), b.max(log_time))
                        }));
                        unflushed = true;
                    }
                    Item::Metadata { name, fields } => {
                        if name == "episode" {
                            recorded.episodes += 1;
                        }
                        writer.write_metadata(&mcap::records::Metadata {
                            name,
                            metadata: fields,
                        })?;
                    }
                }
            }
            if unflushed && last_flush.elapsed() >= FLUSH_EVERY {
                writer.flush()?;
                unflushed = false;
                last_flush = Instant::now();
            }
        }
        // Channels that never carried a message still go in, as rosbag2 lists every topic.
        for channel in registered.try_iter() {
            add_channel(&mut writer, &mut topics, channel)?;
        }
        let file_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        writer.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([(
                "serialized_metadata".into(),
                bag_metadata(&file_name, &topics, recorded.messages, bounds),
            )]),
        })?;
        writer.finish()?;
        Ok(())
    })();
    let flushed = file.flush();
    let position = file.get_ref().position;
    recorded.dropped = dropped.load(Ordering::Relaxed);
    recorded.bytes = position;
    let failure = match (result, flushed) {
        (Ok(()), Ok(())) => None,
        (Err(mcap::McapError::Io(e)), _) | (Ok(()), Err(e)) => Some(e.to_string()),
        (Err(e), _) => Some(e.to_string()),
    };
    match failure {
        None => Ok(recorded),
        Some(reason) => {
            let error = RecordError::Write {
                path: path.to_path_buf(),
                offset: position,
                reason,
            };
            tracing::error!("{error}");
            // Whatever is still queued is lost: count it, so the senders' tally is whole.
            let rest = items.iter().count() as u64;
            dropped.fetch_add(rest, Ordering::Relaxed);
            Err(error)
        }
    }
}

/// A channel's schema and channel records (anything but an [`Item::Channel`] is ignored).
fn add_channel<W: Write + Seek>(
    writer: &mut mcap::Writer<W>,
    topics: &mut BTreeMap<u16, TopicCount>,
    item: Item,
) -> Result<(), mcap::McapError> {
    let Item::Channel {
        id,
        topic,
        ros_type,
        definition,
        qos,
    } = item
    else {
        return Ok(());
    };
    let schema = writer.add_schema(ros_type, "ros2msg", definition.as_bytes())?;
    let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.clone())]);
    writer.add_channel_with_id(id, schema, &topic, "cdr", &metadata)?;
    topics.insert(
        id,
        TopicCount {
            topic,
            ros_type,
            qos,
            messages: 0,
        },
    );
    Ok(())
}

/// rosbag2's `rosbag2_bagfile_information` (version 9) for a one-file bag.
fn bag_metadata(
    file: &str,
    topics: &BTreeMap<u16, TopicCount>,
    messages: u64,
    bounds: Option<(u64, u64)>,
) -> String {
    let (start, end) = bounds.unwrap_or((0, 0));
    let duration = end - start;
    let mut yaml = format!(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  \
         duration:\n    nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n  \
         message_count: {messages}\n  topics_with_message_count:\n"
    );
    for t in topics.values() {
        let qos = t.qos.replace('\n', "\n          ");
        yaml.push_str(&format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        \
             offered_qos_profiles:\n          {qos}\n        type_description_hash: \"\"\n      message_count: {}\n",
            t.topic, t.ros_type, t.messages
        ));
    }
    yaml.push_str(&format!(
        "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  \
         files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: {start}\n      \
         duration:\n        nanoseconds: {duration}\n      message_count: {messages}\n  \
         custom_data: ~\n  ros_distro: jazzy\n"
    ));
    yaml
}

#[cfg(test)]
mod tests {
    use super::*;
    use pernav_msgs::{geometry_msgs::Twist, rosgraph_msgs::Clock};
    use std::io::Cursor;

    /// A file on a disk that fills up after `room` bytes.
    struct SmallDisk {
        data: Arc<Mutex<Cursor<Vec<u8>>>>,
        room: u64,
    }

    impl Write for SmallDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let mut data = self.data.lock().unwrap();
            let free = self.room.saturating_sub(data.position());
            if free == 0 {
                return Err(std::io::Error::from(std::io::ErrorKind::StorageFull));
            }
            let n = buf.len().min(free as usize);
            data.write(&buf[..n])
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for SmallDisk {
        fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
            self.data.lock().unwrap().seek(pos)
        }
    }

    fn record(room: u64, messages: u64) -> (Result<Recorded, RecordError>, Vec<u8>, u64) {
        let data = Arc::new(Mutex::new(Cursor::new(Vec::new())));
        let recorder = Recorder::to_writer(
            Path::new("test.mcap"),
            SmallDisk {
                data: data.clone(),
                room,
            },
        );
        let qos = crate::ros::COMMAND;
        let cmd = recorder.channel::<Twist>("/cmd_vel", &qos).unwrap();
        let clock = recorder.channel::<Clock>("/clock", &qos).unwrap();
        let mut sent = 0;
        for i in 0..messages {
            // Pseudo-random speeds: a chunk that compresses to nothing would never fill it.
            let x = ((i * 2_654_435_761) % 1000) as f64 / 1000.0;
            recorder.log(&cmd, i * 1_000_000, &Twist::planar(x, -x));
            recorder.log(
                &clock,
                i * 1_000_000,
                &Clock {
                    clock: pernav_msgs::builtin_interfaces::Time::from_nanos(i as i64 * 1_000_000),
                },
            );
            sent += 2;
            if i % 512 == 0 {
                // Let the writer keep up: these tests are about the disk, not the queue.
                thread::sleep(Duration::from_millis(2));
            }
        }
        recorder.metadata("episode", BTreeMap::from([("index".into(), "0".into())]));
        let result = recorder.finish();
        let bytes = data.lock().unwrap().get_ref().clone();
        (result, bytes, sent)
    }

    #[test]
    fn a_finished_recording_reads_back_every_message_with_the_rosbag2_layout() {
        let (result, bytes, sent) = record(u64::MAX, 1000);
        let recorded = result.unwrap();
        assert_eq!(recorded.messages, sent);
        assert_eq!((recorded.episodes, recorded.dropped), (1, 0));
        assert_eq!(recorded.bytes, bytes.len() as u64);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!(stats.message_count, sent);
        assert_eq!(stats.metadata_count, 2, "episode and rosbag2");
        let mut twists = 0;
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            let schema = message.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(message.channel.message_encoding, "cdr");
            assert!(message.channel.metadata["offered_qos_profiles"].contains("reliable"));
            if message.channel.topic == "/cmd_vel" {
                assert_eq!(schema.name, "geometry_msgs/msg/Twist");
                let t: Twist = pernav_msgs::cdr::decode(&message.data).unwrap();
                let i = message.log_time / 1_000_000;
                let x = ((i * 2_654_435_761) % 1000) as f64 / 1000.0;
                assert_eq!(t, Twist::planar(x, -x));
                twists += 1;
            }
        }
        assert_eq!(twists, sent / 2);
    }

    #[test]
    fn a_full_disk_stops_the_recording_with_its_offset_and_keeps_the_chunks_before_it() {
        let room = 200_000;
        let (result, bytes, sent) = record(room, 200_000);
        let Err(RecordError::Write { offset, reason, .. }) = result else {
            panic!("expected a write error, got {result:?}");
        };
        assert!(offset <= room && offset > 0, "{offset}");
        assert!(
            reason.contains("storage full") || reason.contains("space"),
            "{reason}"
        );
        // No summary or footer: read it as a stream, up to where the disk filled.
        let mut read = 0u64;
        let mut stream = mcap::MessageStream::new(&bytes).unwrap();
        for message in stream.by_ref() {
            match message {
                Ok(m) => {
                    assert!(m.channel.topic == "/cmd_vel" || m.channel.topic == "/clock");
                    read += 1;
                }
                Err(_) => break,
            }
        }
        assert!(read > 1000 && read < sent, "{read} of {sent}");
    }

    /// A disk that stalls on its first write (the file's header) until the gate opens.
    struct StallingDisk {
        gate: Option<mpsc::Receiver<()>>,
        data: Cursor<Vec<u8>>,
    }

    impl Write for StallingDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if let Some(gate) = self.gate.take() {
                // Bounded, so a logger that wrongly waited for the disk fails the test
                // (nothing dropped) instead of hanging it.
                let _ = gate.recv_timeout(Duration::from_secs(30));
            }
            self.data.write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for StallingDisk {
        fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
            self.data.seek(pos)
        }
    }

    #[test]
    fn a_disk_that_falls_behind_costs_dropped_messages_never_a_wait() {
        let (open, gate) = mpsc::channel();
        let recorder = Recorder::to_writer(
            Path::new("slow.mcap"),
            StallingDisk {
                gate: Some(gate),
                data: Cursor::new(Vec::new()),
            },
        );
        let cmd = recorder
            .channel::<Twist>("/cmd_vel", &crate::ros::COMMAND)
            .unwrap();
        let n = 3 * QUEUE as u64;
        for i in 0..n {
            recorder.log(&cmd, i, &Twist::planar(i as f64, 0.0));
        }
        // All logged while the disk was stalled: what did not fit the queue was dropped.
        let dropped = recorder.dropped();
        open.send(()).unwrap();
        let recorded = recorder.finish().unwrap();
        assert_eq!(
            recorded.dropped, dropped,
            "nothing lost once the disk came back"
        );
        assert_eq!(recorded.messages + recorded.dropped, n);
        // The queue's worth (and at most one more, in the writer's hands) got through.
        assert!(
            (QUEUE as u64 - 1..=QUEUE as u64 + 1).contains(&recorded.messages),
            "{}",
            recorded.messages
        );
    }

    #[test]
    fn offered_qos_reads_as_rosbag2_writes_it() {
        let yaml = offered_qos_yaml(&crate::ros::LATCHED);
        assert!(yaml.contains("durability: transient_local"), "{yaml}");
        assert!(yaml.contains("reliability: reliable"), "{yaml}");
        let sensor = offered_qos_yaml(&crate::ros::SENSOR_PUBLISHER);
        assert!(sensor.starts_with("- history: keep_last"), "{sensor}");
        let parsed: Vec<BTreeMap<String, serde_yaml_ng::Value>> =
            serde_yaml_ng::from_str(&sensor).unwrap();
        assert_eq!(parsed.len(), 1);
    }
}
