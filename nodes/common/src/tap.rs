//! Where a node's messages go besides DDS: a recording (`--record`), a live view
//! (`--foxglove`), both or neither. Each message is encoded once for both.

use std::{
    collections::{BTreeMap, HashMap},
    path::Path,
    sync::{Arc, Mutex},
};

use pernav_msgs::RosMessage;
use ros2_client::QosProfile;

use crate::{
    live::{Live, LiveError},
    record::{self, RecordError, Recorded, Recorder},
};

/// Why a tap cannot start.
#[derive(Debug, thiserror::Error)]
pub enum TapError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Live(#[from] LiveError),
}

struct Outlet {
    record: Option<record::Channel>,
    live: Option<Arc<foxglove::RawChannel>>,
    latched: bool,
}

struct Inner {
    recorder: Option<Recorder>,
    live: Option<Live>,
    /// By topic, then type: looked up by `&str` with no allocation per message.
    outlets: Mutex<HashMap<String, HashMap<&'static str, Arc<Outlet>>>>,
}

/// A shared handle; the default one goes nowhere and costs a branch per message.
#[derive(Clone, Default)]
pub struct Tap {
    inner: Option<Arc<Inner>>,
}

impl std::fmt::Debug for Tap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let inner = self.inner.as_ref();
        f.debug_struct("Tap")
            .field(
                "record",
                &inner.and_then(|i| i.recorder.as_ref().map(Recorder::path)),
            )
            .field("live", &self.live_port())
            .finish()
    }
}

impl Tap {
    /// Records to `record` and/or serves `foxglove` (`HOST:PORT`); neither: a tap that is off.
    ///
    /// # Errors
    /// The file cannot be created or the address cannot be served.
    pub fn new(record: Option<&Path>, foxglove: Option<&str>) -> Result<Self, TapError> {
        if record.is_none() && foxglove.is_none() {
            return Ok(Self::default());
        }
        let recorder = record.map(Recorder::create).transpose()?;
        let live = foxglove.map(Live::start).transpose()?;
        if let Some(live) = &live {
            tracing::info!(
                port = live.port(),
                "Foxglove: open ws://localhost:{} in Foxglove (Open connection → Foxglove WebSocket)",
                live.port()
            );
        }
        Ok(Self {
            inner: Some(Arc::new(Inner {
                recorder,
                live,
                outlets: Mutex::new(HashMap::new()),
            })),
        })
    }

    pub fn is_on(&self) -> bool {
        self.inner.is_some()
    }

    /// The live view's port, if it runs.
    pub fn live_port(&self) -> Option<u16> {
        self.inner.as_ref()?.live.as_ref().map(Live::port)
    }

    /// Sends `message` of `topic` (published with `qos`) at sim time `time_ns`.
    pub fn log<M: RosMessage>(&self, topic: &str, qos: &QosProfile, time_ns: i64, message: &M) {
        let Some(inner) = &self.inner else { return };
        let Some(outlet) = inner.outlet::<M>(topic, qos) else {
            return;
        };
        let data = match pernav_msgs::cdr::encode(message) {
            Ok(data) => data,
            Err(e) => return tracing::warn!("recording {topic}: {e}"),
        };
        let time = u64::try_from(time_ns).unwrap_or(0);
        if let (Some(live), Some(channel)) = (&inner.live, &outlet.live) {
            live.log(channel, time, &data, outlet.latched);
        }
        if let (Some(recorder), Some(channel)) = (&inner.recorder, &outlet.record) {
            recorder.write(channel, time, data);
        }
    }

    /// Sends `message` to the live view only: what changes too often to be worth a file
    /// (the path so far, every step).
    pub fn log_live<M: RosMessage>(
        &self,
        topic: &str,
        qos: &QosProfile,
        time_ns: i64,
        message: &M,
    ) {
        let Some(inner) = &self.inner else { return };
        let Some(live) = &inner.live else { return };
        let Some(outlet) = inner.outlet::<M>(topic, qos) else {
            return;
        };
        if let (Some(channel), Ok(data)) = (&outlet.live, pernav_msgs::cdr::encode(message)) {
            live.log(channel, u64::try_from(time_ns).unwrap_or(0), &data, false);
        }
    }

    /// Whether a live view is served.
    pub fn is_live(&self) -> bool {
        self.inner.as_ref().is_some_and(|i| i.live.is_some())
    }

    /// An episode boundary: an `episode` metadata record in the recording.
    pub fn episode(&self, fields: BTreeMap<String, String>) {
        if let Some(recorder) = self.inner.as_ref().and_then(|i| i.recorder.as_ref()) {
            recorder.metadata("episode", fields);
        }
    }

    /// Closes the recording (the last handle only; the others just go).
    ///
    /// # Errors
    /// A write failed during the recording.
    pub fn finish(self) -> Result<Option<(std::path::PathBuf, Recorded)>, RecordError> {
        let Some(inner) = self.inner else {
            return Ok(None);
        };
        let Ok(inner) = Arc::try_unwrap(inner) else {
            return Ok(None);
        };
        drop(inner.live);
        match inner.recorder {
            Some(recorder) => {
                let path = recorder.path().to_path_buf();
                recorder.finish().map(|r| Some((path, r)))
            }
            None => Ok(None),
        }
    }
}

impl Inner {
    fn outlet<M: RosMessage>(&self, topic: &str, qos: &QosProfile) -> Option<Arc<Outlet>> {
        let mut outlets = self.outlets.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(o) = outlets.get(topic).and_then(|t| t.get(M::ROS_TYPE)) {
            return Some(o.clone());
        }
        let definition = pernav_msgs::schema::definition(M::ROS_TYPE)?;
        let record = match &self.recorder {
            Some(r) => r
                .channel::<M>(topic, qos)
                .map_err(|e| tracing::warn!("{e}"))
                .ok(),
            None => None,
        };
        let live = self
            .live
            .as_ref()
            .and_then(|l| l.channel(topic, M::ROS_TYPE, definition));
        let outlet = Arc::new(Outlet {
            record,
            live,
            latched: qos.durability == ros2_client::qos::Durability::TransientLocal,
        });
        outlets
            .entry(topic.to_string())
            .or_default()
            .insert(M::ROS_TYPE, outlet.clone());
        Some(outlet)
    }
}
