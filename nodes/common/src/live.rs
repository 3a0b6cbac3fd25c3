//! `--foxglove HOST:PORT`: a Foxglove WebSocket server showing what a node publishes (map,
//! robot, scan, path, goal) in Foxglove with no ROS installed. Messages go out as they do
//! on DDS: `ros2msg` schemas, `cdr` payloads.

use std::{
    collections::HashMap,
    sync::{Arc, Mutex},
    thread,
    time::Duration,
};

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};

/// How often latched topics (`/map`, `/tf_static`) are sent again: Foxglove's protocol has
/// no transient local, so a viewer that subscribes late gets them within this time.
const RELATCH: Duration = Duration::from_secs(1);

/// Why the live view cannot start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("--foxglove {0:?}: expected HOST:PORT, e.g. 127.0.0.1:8765")]
    Address(String),
    #[error("--foxglove {address}: {reason}")]
    Start { address: String, reason: String },
}

type Latched = Arc<Mutex<HashMap<u64, (Arc<RawChannel>, Vec<u8>, u64)>>>;

/// A running Foxglove WebSocket server with its own channels.
pub struct Live {
    context: Arc<Context>,
    port: u16,
    latched: Latched,
    server: Option<foxglove::WebSocketServerHandle>,
}

impl Live {
    /// Starts serving on `address` (`HOST:PORT`; port 0 picks a free one). Call outside
    /// an async runtime: the server runs on a runtime of its own.
    ///
    /// # Errors
    /// A malformed address, or a port that cannot be bound.
    pub fn start(address: &str) -> Result<Self, LiveError> {
        let (host, port) = address
            .rsplit_once(':')
            .and_then(|(h, p)| Some((h, p.parse::<u16>().ok()?)))
            .filter(|(h, _)| !h.is_empty())
            .ok_or_else(|| LiveError::Address(address.into()))?;
        let context = Context::new();
        let server = WebSocketServer::new()
            .name("pernav")
            .context(&context)
            .bind(host.trim_matches(['[', ']']), port)
            .start_blocking()
            .map_err(|e| LiveError::Start {
                address: address.into(),
                reason: e.to_string(),
            })?;
        let latched: Latched = Arc::default();
        let again = Arc::downgrade(&latched);
        thread::Builder::new()
            .name("foxglove-relatch".into())
            .spawn(move || {
                while let Some(latched) = again.upgrade() {
                    for (channel, data, time) in
                        latched.lock().unwrap_or_else(|e| e.into_inner()).values()
                    {
                        channel.log_with_meta(data, PartialMetadata::with_log_time(*time));
                    }
                    drop(latched);
                    thread::sleep(RELATCH);
                }
            })
            .map_err(|e| LiveError::Start {
                address: address.into(),
                reason: e.to_string(),
            })?;
        Ok(Self {
            context,
            port: server.port(),
            latched,
            server: Some(server),
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// A channel for `topic` of `ros_type`, or `None` if it cannot be made (logged).
    pub fn channel(
        &self,
        topic: &str,
        ros_type: &str,
        definition: &'static str,
    ) -> Option<Arc<RawChannel>> {
        ChannelBuilder::new(topic)
            .context(&self.context)
            .message_encoding("cdr")
            .schema(Schema::new(ros_type, "ros2msg", definition.as_bytes()))
            .build_raw()
            .map_err(|e| tracing::warn!("foxglove channel {topic}: {e}"))
            .ok()
    }

    /// Sends `data` to the viewers subscribed to `channel`; a latched message is kept and
    /// sent again to those who come later.
    pub fn log(&self, channel: &Arc<RawChannel>, log_time: u64, data: &[u8], latched: bool) {
        channel.log_with_meta(data, PartialMetadata::with_log_time(log_time));
        if latched {
            self.latched
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .insert(
                    u64::from(channel.id()),
                    (channel.clone(), data.to_vec(), log_time),
                );
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(server) = self.server.take() {
            server.stop().detach_all();
        }
    }
}
