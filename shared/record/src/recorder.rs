//! The recorder: a thread that owns the Foxglove context and its sinks (an MCAP writer, a
//! WebSocket server), fed through a bounded queue that never blocks the producer.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;

use foxglove::{Context, McapCompression, McapWriteOptions, PartialMetadata, RawChannel, Schema};
use vantage_ros2::msg::StringMsg;
use vantage_ros2::RosMessage;

use crate::schema::{ros2msg_schema, UnknownType};

/// Messages that may wait for the recorder thread before new ones are dropped (≈ 2 s of a
/// `vantage up` run's traffic; a lab episode's map changes at every step).
pub const DEFAULT_QUEUE: usize = 1024;

/// CDR bytes that may wait in the queue (a 0.05 m building map is 160 kB a message).
pub const MAX_QUEUED_BYTES: u64 = 64 << 20;

/// MCAP chunk size: what a killed run can lose at most, and what the writer holds in memory.
const CHUNK_BYTES: u64 = 1 << 20;

/// Where the recorder sends what it is given.
#[derive(Debug, Clone, Default)]
pub struct RecordOptions {
    /// The MCAP file to write (created, or replaced; its folder must exist).
    pub mcap: Option<PathBuf>,
    /// The Foxglove WebSocket server's address: host and port (port 0 picks a free one).
    pub view: Option<(String, u16)>,
    /// Messages waiting for the recorder thread before new ones are dropped; 0 means
    /// [`DEFAULT_QUEUE`]. The queue also holds at most [`MAX_QUEUED_BYTES`].
    pub queue: usize,
    /// Wait for room instead of dropping when the queue is full: for the lab, whose simulated
    /// time stands still while it waits (a whole recording, at the price of wall-clock time). A
    /// run on a robot leaves it off: a slow disk drops recorded messages, never a plan.
    pub lossless: bool,
}

impl RecordOptions {
    /// Whether there is anywhere to send messages.
    pub fn is_active(&self) -> bool {
        self.mcap.is_some() || self.view.is_some()
    }
}

/// What went wrong starting or finishing a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The MCAP file cannot be created or written.
    #[error("recording {path}: {why}")]
    Mcap {
        /// The file.
        path: String,
        /// What failed.
        why: String,
    },
    /// The live view's server cannot listen.
    #[error("live view on {addr}: {why}")]
    View {
        /// `host:port`.
        addr: String,
        /// What failed.
        why: String,
    },
    /// A message type without a definition (a programming error, caught by the tests).
    #[error(transparent)]
    Schema(#[from] UnknownType),
    /// The recorder thread is gone.
    #[error("the recorder thread ended early: {0}")]
    Thread(String),
}

/// What a recording took in.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written to the sinks.
    pub messages: u64,
    /// Messages dropped because the queue was full.
    pub dropped: u64,
    /// CDR bytes written (before compression).
    pub bytes: u64,
    /// Channels opened, one per topic.
    pub channels: usize,
}

impl std::fmt::Display for RecordStats {
    /// `N messages on C channels (X MB CDR)`, and the dropped count when there were drops.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} messages on {} channels ({:.1} MB CDR)",
            self.messages,
            self.channels,
            self.bytes as f64 / 1e6
        )?;
        if self.dropped > 0 {
            write!(f, ", {} dropped (the recorder fell behind)", self.dropped)?;
        }
        Ok(())
    }
}

/// One encoded message on its way to the recorder thread.
struct Entry {
    topic: &'static str,
    type_name: &'static str,
    log_time_ns: u64,
    cdr: Vec<u8>,
}

/// Hands ROS 2 messages to the recorder thread; cheap to call from a planning loop (one CDR
/// encode and a non-blocking send).
pub struct Recorder {
    tx: Option<SyncSender<Entry>>,
    thread: Option<JoinHandle<Result<RecordStats, RecordError>>>,
    dropped: Arc<AtomicU64>,
    queued_bytes: Arc<AtomicU64>,
    lossless: bool,
    view_port: Option<u16>,
}

impl Recorder {
    /// Starts the recorder thread with its sinks; fails if the file cannot be created or the
    /// server cannot listen.
    pub fn start(options: RecordOptions) -> Result<Self, RecordError> {
        let queue = if options.queue == 0 {
            DEFAULT_QUEUE
        } else {
            options.queue
        };
        let (tx, rx) = mpsc::sync_channel(queue);
        let (ready_tx, ready_rx) = mpsc::channel();
        let queued_bytes = Arc::new(AtomicU64::new(0));
        let lossless = options.lossless;
        let written = queued_bytes.clone();
        let thread = std::thread::Builder::new()
            .name("vantage-recorder".into())
            .spawn(move || {
                let sinks = match Sinks::open(&options) {
                    Ok(s) => {
                        let _ = ready_tx.send(Ok(s.view_port));
                        s
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return Ok(RecordStats::default());
                    }
                };
                sinks.run(rx, &written)
            })
            .map_err(|e| RecordError::Thread(e.to_string()))?;
        let view_port = match ready_rx.recv() {
            Ok(Ok(port)) => port,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => return Err(RecordError::Thread("it did not start".into())),
        };
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            dropped: Arc::new(AtomicU64::new(0)),
            queued_bytes,
            lossless,
            view_port,
        })
    }

    /// The port the live view listens on, if it runs.
    pub fn view_port(&self) -> Option<u16> {
        self.view_port
    }

    /// Records `msg` on `topic` at `time_s` (seconds of the run's clock: simulated time in the
    /// lab, the messages' own stamps at run time). Never blocks: a full queue drops it.
    pub fn log<T: RosMessage>(&self, topic: &'static str, time_s: f64, msg: &T) {
        let Some(tx) = &self.tx else { return };
        let entry = Entry {
            topic,
            type_name: T::TYPE_NAME,
            log_time_ns: nanos(time_s),
            cdr: vantage_ros2::encode(msg),
        };
        let len = entry.cdr.len() as u64;
        if self.lossless {
            // Waits for room: in bytes (while anything is queued), then in messages.
            while self.queued_bytes.load(Ordering::Relaxed) > 0
                && self.queued_bytes.load(Ordering::Relaxed) + len > MAX_QUEUED_BYTES
                && !self.thread.as_ref().is_some_and(JoinHandle::is_finished)
            {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            self.queued_bytes.fetch_add(len, Ordering::Relaxed);
            if tx.send(entry).is_err() {
                self.queued_bytes.fetch_sub(len, Ordering::Relaxed);
            }
            return;
        }
        if self.queued_bytes.load(Ordering::Relaxed) + len > MAX_QUEUED_BYTES {
            self.count_drop();
            return;
        }
        // Counted before the send, so the writer never takes away more than was added.
        self.queued_bytes.fetch_add(len, Ordering::Relaxed);
        match tx.try_send(entry) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                self.queued_bytes.fetch_sub(len, Ordering::Relaxed);
                self.count_drop();
            }
            Err(TrySendError::Disconnected(_)) => {
                self.queued_bytes.fetch_sub(len, Ordering::Relaxed);
            }
        }
    }

    fn count_drop(&self) {
        let n = self.dropped.fetch_add(1, Ordering::Relaxed) + 1;
        if n.is_power_of_two() {
            tracing::warn!(
                dropped = n,
                "recorder queue full (slow disk or viewer): dropping recorded messages, not plans"
            );
        }
    }

    /// Records `text` (JSON) as a `std_msgs/String` on `topic`.
    pub fn log_text(&self, topic: &'static str, time_s: f64, text: String) {
        self.log(topic, time_s, &StringMsg { data: text });
    }

    /// Messages dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Writes what is queued, closes the file (its summary and index) and stops the server.
    pub fn finish(mut self) -> Result<RecordStats, RecordError> {
        self.tx = None;
        let Some(thread) = self.thread.take() else {
            return Ok(RecordStats::default());
        };
        let mut stats = thread
            .join()
            .map_err(|_| RecordError::Thread("it panicked".into()))??;
        stats.dropped = self.dropped();
        Ok(stats)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Nanoseconds of `time_s` (negative and non-finite times are 0).
fn nanos(time_s: f64) -> u64 {
    if time_s.is_finite() && time_s > 0.0 {
        (time_s * 1e9).round() as u64
    } else {
        0
    }
}

/// The recorder thread's state: the context, its sinks and one channel per topic.
struct Sinks {
    context: Arc<Context>,
    mcap: Option<(
        String,
        foxglove::McapWriterHandle<std::io::BufWriter<std::fs::File>>,
    )>,
    view: Option<foxglove::WebSocketServerHandle>,
    view_port: Option<u16>,
    channels: HashMap<&'static str, Arc<RawChannel>>,
}

impl Sinks {
    fn open(options: &RecordOptions) -> Result<Self, RecordError> {
        let context = Context::new();
        // The server first: a port that cannot be bound leaves no empty file behind.
        let (view, view_port) = match &options.view {
            Some((host, port)) => {
                let handle = context
                    .websocket_server()
                    .name("vantage")
                    .bind(host.clone(), *port)
                    .start_blocking()
                    .map_err(|e| RecordError::View {
                        addr: format!("{host}:{port}"),
                        why: e.to_string(),
                    })?;
                let port = handle.port();
                (Some(handle), Some(port))
            }
            None => (None, None),
        };
        let mcap = match &options.mcap {
            Some(path) => {
                let shown = path.display().to_string();
                let failed = |why: String| RecordError::Mcap {
                    path: shown.clone(),
                    why,
                };
                let file = std::fs::File::create(path).map_err(|e| failed(e.to_string()))?;
                let write = McapWriteOptions::new()
                    .profile("ros2")
                    .compression(Some(McapCompression::Lz4))
                    .chunk_size(Some(CHUNK_BYTES));
                let handle = context
                    .mcap_writer_with_options(write)
                    .create(std::io::BufWriter::new(file))
                    .map_err(|e| failed(e.to_string()))?;
                Some((shown, handle))
            }
            None => None,
        };
        Ok(Self {
            context,
            mcap,
            view,
            view_port,
            channels: HashMap::new(),
        })
    }

    fn channel(
        &mut self,
        topic: &'static str,
        type_name: &'static str,
    ) -> Result<Arc<RawChannel>, RecordError> {
        if let Some(c) = self.channels.get(topic) {
            return Ok(c.clone());
        }
        let schema = ros2msg_schema(type_name)?;
        let channel = self
            .context
            .channel_builder(topic)
            .message_encoding("cdr")
            .schema(Schema::new(type_name, "ros2msg", schema.into_bytes()))
            .build_raw()
            .map_err(|e| RecordError::Thread(format!("channel {topic}: {e}")))?;
        self.channels.insert(topic, channel.clone());
        Ok(channel)
    }

    fn run(mut self, rx: Receiver<Entry>, queued: &AtomicU64) -> Result<RecordStats, RecordError> {
        let mut stats = RecordStats::default();
        for e in rx {
            let _ = queued.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |q| {
                Some(q.saturating_sub(e.cdr.len() as u64))
            });
            let channel = self.channel(e.topic, e.type_name)?;
            channel.log_with_meta(
                &e.cdr,
                PartialMetadata {
                    log_time: Some(e.log_time_ns),
                },
            );
            stats.messages += 1;
            stats.bytes += e.cdr.len() as u64;
        }
        stats.channels = self.channels.len();
        if let Some(view) = self.view.take() {
            view.stop().wait_blocking();
        }
        if let Some((path, handle)) = self.mcap.take() {
            handle.close().map_err(|e| RecordError::Mcap {
                path,
                why: e.to_string(),
            })?;
        }
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::read_messages;
    use vantage_ros2::msg as ros;

    fn grid(n: u32, known: usize) -> ros::OccupancyGrid {
        let mut data = vec![-1i8; (n * n) as usize];
        for v in data.iter_mut().take(known) {
            *v = 0;
        }
        ros::OccupancyGrid {
            header: vantage_ros2::convert::header(1.5, "map"),
            info: ros::MapMetaData {
                resolution: 0.05,
                width: n,
                height: n,
                ..Default::default()
            },
            data,
        }
    }

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("vantage-record-{}-{name}.mcap", std::process::id()))
    }

    #[test]
    fn what_is_logged_is_read_back_in_order_with_its_schema_and_time() {
        let path = temp("roundtrip");
        let r = Recorder::start(RecordOptions {
            mcap: Some(path.clone()),
            ..Default::default()
        })
        .expect("start");
        for i in 0..5 {
            r.log("/map", i as f64 * 0.5, &grid(40, i * 100));
        }
        r.log_text("/vantage/status", 2.5, "{\"ok\":true}".into());
        let stats = r.finish().expect("finish");
        assert_eq!((stats.messages, stats.dropped, stats.channels), (6, 0, 2));
        assert!(
            stats.to_string().starts_with("6 messages on 2 channels ("),
            "{stats}"
        );
        assert!(!stats.to_string().contains("dropped"));
        let mut seen = Vec::new();
        let summary = read_messages(&path, |m| {
            seen.push((
                m.topic.to_string(),
                m.schema_name.to_string(),
                m.log_time_ns,
                m.encoding.to_string(),
            ));
            if m.topic == "/map" {
                let g: ros::OccupancyGrid = vantage_ros2::decode(m.data).expect("CDR");
                assert_eq!(g.info.width, 40);
                assert_eq!(
                    g.data.iter().filter(|v| **v >= 0).count() as u64,
                    m.log_time_ns / 5_000_000
                );
            }
        })
        .expect("read");
        assert_eq!(summary.messages, 6);
        assert!(summary.cut_short.is_none());
        assert_eq!(
            seen[0],
            (
                "/map".into(),
                "nav_msgs/msg/OccupancyGrid".into(),
                0,
                "cdr".into()
            )
        );
        assert_eq!(seen[4].2, 2_000_000_000);
        assert_eq!(seen[5].1, "std_msgs/msg/String");
        std::fs::remove_file(&path).ok();
    }

    #[test]
    fn a_file_cut_short_is_read_up_to_its_last_whole_chunk() {
        let path = temp("cut");
        let r = Recorder::start(RecordOptions {
            mcap: Some(path.clone()),
            ..Default::default()
        })
        .expect("start");
        // 40 maps of 250 kB: about ten 1 MiB chunks (lz4 shrinks them on disk, not in count).
        for i in 0..40 {
            r.log("/map", i as f64, &grid(500, i * 6000));
        }
        assert_eq!(r.finish().expect("finish").messages, 40);
        let bytes = std::fs::read(&path).expect("file");
        std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("cut");
        let summary = read_messages(&path, |_| {}).expect("a cut file still opens");
        assert!(summary.messages > 5 && summary.messages < 40, "{summary:?}");
        assert!(summary.cut_short.is_some());
        std::fs::write(&path, b"garbage").expect("junk");
        assert!(matches!(
            read_messages(&path, |_| {}),
            Err(crate::replay::ReplayError::NotMcap { .. })
        ));
        std::fs::remove_file(&path).ok();
    }

    #[test]
    fn an_existing_file_is_replaced() {
        let path = temp("replace");
        std::fs::write(&path, b"an older recording").expect("write");
        let r = Recorder::start(RecordOptions {
            mcap: Some(path.clone()),
            ..Default::default()
        })
        .expect("start over an existing file");
        r.log_text("/vantage/status", 0.0, "{}".into());
        assert_eq!(r.finish().expect("finish").messages, 1);
        assert_eq!(read_messages(&path, |_| {}).expect("read").messages, 1);
        std::fs::remove_file(&path).ok();
    }

    #[test]
    fn a_folder_that_does_not_exist_is_refused_at_start_by_name() {
        let e = Recorder::start(RecordOptions {
            mcap: Some(PathBuf::from("/nonexistent-vantage-dir/run.mcap")),
            ..Default::default()
        })
        .err()
        .expect("refused");
        assert!(
            e.to_string().contains("/nonexistent-vantage-dir/run.mcap"),
            "{e}"
        );
    }
}
