//! The [`Bus`]: typed publishers and subscribers whose transport — Zenoh, iceoryx2 or the
//! in-memory hub — is chosen per topic by the [`BusConfig`], so a service never names a transport.
//!
//! Every subscriber has a queue with its topic's [`Delivery`] policy ([`crate::queue`]): events
//! go through a bounded FIFO (`bus.queue_capacity`; a message arriving at a full queue is dropped
//! and counted), state topics (map, odometry, clock, velocity, tracker status) keep only the newest
//! value. Bytes that do not decode are logged, counted and dropped; the
//! subscriber keeps running.

use std::any::Any;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::fixed::FixedShape;
use crate::queue::{Delivery, Pushed, Queue};
use vantage_msgs::topics::{follower_key, followers_prefix, liveliness_key};
use vantage_msgs::{decode, encode, DecodeError, Encoded, Topic, WireMessage, ZeroCopy};

use crate::config::{BusConfig, TransportKind};
use crate::error::{BusError, PublishError};
use crate::iox::IoxNode;
use crate::memory::{AliveCallback, ByteCallback, MemoryHub};
use crate::zenoh_transport as zt;

/// Message counters of one port or of a whole bus.
#[derive(Debug, Default)]
struct Counters {
    published: AtomicU64,
    received: AtomicU64,
    decode_errors: AtomicU64,
    dropped_full: AtomicU64,
    publish_errors: AtomicU64,
}

impl Counters {
    fn snapshot(&self) -> Stats {
        Stats {
            published: self.published.load(Ordering::Relaxed),
            received: self.received.load(Ordering::Relaxed),
            decode_errors: self.decode_errors.load(Ordering::Relaxed),
            dropped_full: self.dropped_full.load(Ordering::Relaxed),
            publish_errors: self.publish_errors.load(Ordering::Relaxed),
        }
    }
}

/// A snapshot of message counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Messages published.
    pub published: u64,
    /// Messages received, decoded and queued.
    pub received: u64,
    /// Messages dropped because they did not decode.
    pub decode_errors: u64,
    /// Messages dropped because the subscriber's queue was full.
    pub dropped_full: u64,
    /// Publishes that failed (logged and counted by [`Publisher::publish_or_count`]).
    pub publish_errors: u64,
}

/// Publish or subscribe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// A publisher.
    Publish,
    /// A subscriber.
    Subscribe,
}

/// What one port is: logged at start-up and listed by [`Bus::ports`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PortInfo {
    /// Topic name, e.g. `local_map`.
    pub topic: &'static str,
    /// Full key, e.g. `vantage/tb3/local_map`.
    pub key: String,
    /// Message type.
    pub message: &'static str,
    /// Transport carrying it.
    pub transport: TransportKind,
    /// Whether iceoryx2 carries the fixed-shape payload (else codec bytes).
    pub zero_copy: bool,
    /// Publish or subscribe.
    pub direction: Direction,
}

impl std::fmt::Display for PortInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let dir = match self.direction {
            Direction::Publish => "publishes",
            Direction::Subscribe => "subscribes",
        };
        let zc = if self.zero_copy { " (zero-copy)" } else { "" };
        write!(
            f,
            "{dir} {} [{}] over {}{zc}",
            self.key, self.message, self.transport
        )
    }
}

/// Hands received messages to a subscriber's bounded queue, counting and logging drops.
struct Deliver<T> {
    queue: Arc<Queue<T>>,
    port: Arc<Counters>,
    bus: Arc<Counters>,
    key: Arc<str>,
    /// Where the topic is keyed by its sender: how a message names its sender, which must be the
    /// last chunk of the key it came on.
    sender: Option<fn(&T) -> &str>,
}

impl<T: WireMessage> Deliver<T> {
    fn result(&self, r: Result<T, DecodeError>) {
        match r {
            Ok(msg) => match self.queue.push(msg) {
                Pushed::Queued | Pushed::Replaced => {
                    self.port.received.fetch_add(1, Ordering::Relaxed);
                    self.bus.received.fetch_add(1, Ordering::Relaxed);
                }
                Pushed::DroppedFull => {
                    let n = self.port.dropped_full.fetch_add(1, Ordering::Relaxed) + 1;
                    self.bus.dropped_full.fetch_add(1, Ordering::Relaxed);
                    if n.is_power_of_two() {
                        tracing::warn!(key = %self.key, dropped = n, "subscriber queue full: message dropped");
                    }
                }
                Pushed::Closed => {}
            },
            Err(error) => {
                self.port.decode_errors.fetch_add(1, Ordering::Relaxed);
                self.bus.decode_errors.fetch_add(1, Ordering::Relaxed);
                tracing::warn!(key = %self.key, %error, "dropped a message that did not decode");
            }
        }
    }

    /// A message of a sender-keyed topic that names another sender than the key it came on
    /// (`vantage/<robot>/health/sampler` carrying the mapper's heartbeat): dropped and counted
    /// with the decode errors, so that a host allowed one sender's key cannot speak for another.
    fn refuse_sender(&self, key: &str, named: &str) {
        self.port.decode_errors.fetch_add(1, Ordering::Relaxed);
        self.bus.decode_errors.fetch_add(1, Ordering::Relaxed);
        tracing::warn!(%key, sender = %named, "dropped a message that names another sender than its key");
    }

    /// Decodes each message and checks its sender against its key where the topic is keyed by
    /// its sender.
    fn into_byte_callback(self) -> ByteCallback {
        Arc::new(
            move |key: &str, bytes: &[u8]| match (self.sender, decode::<T>(bytes)) {
                (Some(sender), Ok(msg)) if key.rsplit('/').next() != Some(sender(&msg)) => {
                    self.refuse_sender(key, sender(&msg));
                }
                (_, r) => self.result(r),
            },
        )
    }
}

impl<T> Drop for Deliver<T> {
    /// The transport dropped its side: the subscriber reads what is queued, then ends.
    fn drop(&mut self) {
        self.queue.close();
    }
}

trait Sink<T>: Send + Sync {
    fn send(&self, msg: &T) -> Result<(), PublishError>;
}

/// Sends codec bytes through one of the byte transports.
enum ByteSink {
    Memory(MemoryHub),
    Zenoh(zt::ZenohSink),
    Iox(Box<crate::iox::BytesPub>),
}

struct BytePort {
    sink: ByteSink,
    key: String,
    transport: TransportKind,
}

impl BytePort {
    fn send_bytes(&self, bytes: Vec<u8>) -> Result<(), PublishError> {
        let r = match &self.sink {
            ByteSink::Memory(hub) => {
                hub.publish(&self.key, &bytes);
                Ok(())
            }
            ByteSink::Zenoh(z) => z.send(bytes),
            ByteSink::Iox(p) => p.send(&bytes),
        };
        r.map_err(|reason| PublishError::Transport {
            key: self.key.clone(),
            transport: self.transport,
            reason,
        })
    }
}

impl<T: WireMessage> Sink<T> for BytePort {
    fn send(&self, msg: &T) -> Result<(), PublishError> {
        self.send_bytes(encode(msg))
    }
}

struct FixedSink<T: FixedShape> {
    publisher: crate::iox::FixedPub<T>,
    key: String,
}

impl<T: FixedShape> Sink<T> for FixedSink<T> {
    fn send(&self, msg: &T) -> Result<(), PublishError> {
        use crate::iox::FixedSendError;
        self.publisher.send(msg).map_err(|e| match e {
            FixedSendError::TooLarge(source) => PublishError::TooLarge {
                key: self.key.clone(),
                source,
            },
            FixedSendError::Transport(reason) => PublishError::Transport {
                key: self.key.clone(),
                transport: TransportKind::Iceoryx2,
                reason,
            },
        })
    }
}

/// How a topic's messages travel over iceoryx2; implemented for [`Encoded`] and [`ZeroCopy`].
pub trait Carrier<T: WireMessage>: 'static {
    /// Whether iceoryx2 carries the fixed-shape payload.
    const ZERO_COPY: bool;
    #[doc(hidden)]
    fn iox_publisher(node: &IoxNode, key: &str) -> Result<Box<dyn SinkObj<T>>, BusError>;
    #[doc(hidden)]
    fn iox_subscriber(
        node: &IoxNode,
        key: &str,
        deliver: DeliverObj<T>,
    ) -> Result<Box<dyn Any + Send + Sync>, BusError>;
    #[doc(hidden)]
    fn iox_raw(node: &IoxNode, key: &str) -> Result<crate::iox::BytesPub, BusError>;
}

#[doc(hidden)]
pub trait SinkObj<T>: Send + Sync {
    fn send_obj(&self, msg: &T) -> Result<(), PublishError>;
}
impl<T, S: Sink<T>> SinkObj<T> for S {
    fn send_obj(&self, msg: &T) -> Result<(), PublishError> {
        self.send(msg)
    }
}

#[doc(hidden)]
pub struct DeliverObj<T>(Deliver<T>);

impl<T: WireMessage> Carrier<T> for Encoded {
    const ZERO_COPY: bool = false;
    fn iox_publisher(node: &IoxNode, key: &str) -> Result<Box<dyn SinkObj<T>>, BusError> {
        let sink = ByteSink::Iox(Box::new(node.bytes_publisher(key)?));
        Ok(Box::new(BytePort {
            sink,
            key: key.to_string(),
            transport: TransportKind::Iceoryx2,
        }))
    }
    fn iox_subscriber(
        node: &IoxNode,
        key: &str,
        deliver: DeliverObj<T>,
    ) -> Result<Box<dyn Any + Send + Sync>, BusError> {
        let d = deliver.0;
        Ok(Box::new(node.bytes_subscriber(
            key,
            Box::new(move |b| d.result(decode::<T>(b))),
        )?))
    }
    fn iox_raw(node: &IoxNode, key: &str) -> Result<crate::iox::BytesPub, BusError> {
        node.bytes_publisher(key)
    }
}

/// The zero-copy carrier of each fixed-shape message, one concrete impl per type (not a blanket
/// impl over [`FixedShape`]): the iceoryx2 ports are then compiled once, in this crate, instead of
/// into every binary that opens them.
macro_rules! zero_copy_carrier {
    ($($t:ty),*) => {$(
        impl Carrier<$t> for ZeroCopy {
            const ZERO_COPY: bool = true;
            fn iox_publisher(node: &IoxNode, key: &str) -> Result<Box<dyn SinkObj<$t>>, BusError> {
                Ok(Box::new(FixedSink {
                    publisher: node.fixed_publisher::<$t>(key)?,
                    key: key.to_string(),
                }))
            }
            fn iox_subscriber(
                node: &IoxNode,
                key: &str,
                deliver: DeliverObj<$t>,
            ) -> Result<Box<dyn Any + Send + Sync>, BusError> {
                let d = deliver.0;
                Ok(Box::new(
                    node.fixed_subscriber::<$t>(key, move |r| d.result(r))?,
                ))
            }
            fn iox_raw(_node: &IoxNode, key: &str) -> Result<crate::iox::BytesPub, BusError> {
                Err(BusError::RawNotSupported {
                    key: key.to_string(),
                })
            }
        }
    )*};
}
zero_copy_carrier!(vantage_msgs::LaserScan, vantage_msgs::LocalMap);

/// How a message of a sender-keyed topic names its sender.
type SenderFn<T> = fn(&T) -> &str;

/// Publishes messages of type `T` on one topic.
pub struct Publisher<T> {
    sink: Box<dyn SinkObj<T>>,
    info: PortInfo,
    port: Arc<Counters>,
    bus: Arc<Counters>,
    /// On a sender-keyed topic: the sender this publisher speaks for and how a message names it.
    sender: Option<(String, SenderFn<T>)>,
}

impl<T: WireMessage> Publisher<T> {
    /// Publishes one message; never blocks on slow subscribers (they drop instead). On a
    /// sender-keyed topic a message that names another sender than this publisher's is refused.
    pub fn publish(&self, msg: &T) -> Result<(), PublishError> {
        if let Some((sender, named)) = &self.sender {
            if named(msg) != sender {
                return Err(PublishError::OtherSender {
                    key: self.info.key.clone(),
                    sender: named(msg).to_string(),
                });
            }
        }
        self.sink.send_obj(msg)?;
        self.port.published.fetch_add(1, Ordering::Relaxed);
        self.bus.published.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Publishes one message; a failure (a transport hiccup, a message too large for its
    /// fixed-shape slot) is logged — the first, then at every power of two — and counted, and the
    /// service goes on: state topics are republished with the next change, and every request of
    /// the plan cycle is asked again when its answer does not come. Returns whether it was sent.
    pub fn publish_or_count(&self, msg: &T) -> bool {
        match self.publish(msg) {
            Ok(()) => true,
            Err(error) => {
                let n = self.port.publish_errors.fetch_add(1, Ordering::Relaxed) + 1;
                self.bus.publish_errors.fetch_add(1, Ordering::Relaxed);
                if n.is_power_of_two() {
                    tracing::warn!(key = %self.info.key, failed = n, %error, "publish failed: message dropped, the service goes on");
                }
                false
            }
        }
    }

    /// What this port is.
    pub fn info(&self) -> &PortInfo {
        &self.info
    }

    /// This port's counters.
    pub fn stats(&self) -> Stats {
        self.port.snapshot()
    }
}

/// Receives messages of type `T` from one topic through a queue with the topic's [`Delivery`].
pub struct Subscriber<T> {
    queue: Arc<Queue<T>>,
    delivery: Delivery,
    info: PortInfo,
    port: Arc<Counters>,
    _guard: Box<dyn Any + Send + Sync>,
}

impl<T: WireMessage> Subscriber<T> {
    /// The next message; `None` only if the transport went away.
    pub async fn recv(&mut self) -> Option<T> {
        self.queue.pop().await
    }

    /// The next message if one arrives within `timeout`.
    pub async fn recv_timeout(&mut self, timeout: Duration) -> Option<T> {
        tokio::time::timeout(timeout, self.queue.pop())
            .await
            .ok()
            .flatten()
    }

    /// A queued message, without waiting.
    pub fn try_recv(&mut self) -> Option<T> {
        self.queue.try_pop().ok().flatten()
    }

    /// Waits for the next message on a thread outside any async runtime.
    pub fn blocking_recv(&mut self) -> Option<T> {
        self.queue.blocking_pop()
    }

    /// How this subscriber queues its topic's messages.
    pub fn delivery(&self) -> Delivery {
        self.delivery
    }

    /// What this port is.
    pub fn info(&self) -> &PortInfo {
        &self.info
    }

    /// This port's counters (received, decode errors, queue-full drops).
    pub fn stats(&self) -> Stats {
        self.port.snapshot()
    }
}

impl<T> Drop for Subscriber<T> {
    /// Messages still arriving before the transport lets go are dropped at once.
    fn drop(&mut self) {
        self.queue.abandon();
    }
}

/// The sender a [`RawPublisher`] speaks as on a sender-keyed topic (its key's last chunk).
pub const RAW_SENDER: &str = "raw";

/// Publishes arbitrary bytes on a topic: for fault-injection tests and tools, never for services.
pub struct RawPublisher {
    port: BytePort,
}

impl RawPublisher {
    /// The key it publishes on (on a sender-keyed topic, sender [`RAW_SENDER`]'s).
    pub fn key(&self) -> &str {
        &self.port.key
    }

    /// Publishes `bytes` as they are.
    pub fn publish_bytes(&self, bytes: &[u8]) -> Result<(), PublishError> {
        self.port.send_bytes(bytes.to_vec())
    }
}

/// Keeps a service's liveliness token declared while held.
pub struct AliveToken {
    key: String,
    _guard: Box<dyn Any + Send + Sync>,
}

impl AliveToken {
    /// The token's key, `vantage/<robot>/alive/<service>`.
    pub fn key(&self) -> &str {
        &self.key
    }
}

/// A follower of a topic that came or went ([`Bus::watch_followers`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AliveChange {
    /// The follower's node name (the name its bus was opened with), e.g. `frontier`.
    pub name: String,
    /// Whether it came (`true`: its token was declared) or went (`false`).
    pub alive: bool,
}

/// Liveliness changes as they happen, in order; at most `bus.queue_capacity` unread (the newest
/// beyond that are dropped).
pub struct AliveWatch {
    queue: Arc<Queue<AliveChange>>,
    _guard: Box<dyn Any + Send + Sync>,
}

impl AliveWatch {
    /// The next change. `None` once no change can come any more; while the watch is held that
    /// does not happen (it lasts as long as the watch, whatever the links do).
    pub async fn recv(&mut self) -> Option<AliveChange> {
        self.queue.pop().await
    }

    /// A change already received, without waiting.
    pub fn try_recv(&mut self) -> Option<AliveChange> {
        self.queue.try_pop().ok().flatten()
    }
}

impl Drop for AliveWatch {
    fn drop(&mut self) {
        self.queue.abandon();
    }
}

struct Inner {
    config: BusConfig,
    node_name: String,
    memory: MemoryHub,
    zenoh: Option<zenoh::Session>,
    iox: Option<IoxNode>,
    counters: Arc<Counters>,
    ports: Mutex<Vec<PortInfo>>,
}

/// One process's connection to every transport its config uses. Cheap to clone.
#[derive(Clone)]
pub struct Bus {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("robot_id", &self.inner.config.robot_id)
            .field("node", &self.inner.node_name)
            .finish()
    }
}

impl Bus {
    /// Opens the transports `config` uses (a Zenoh peer session, an iceoryx2 node in the domain).
    /// `node_name` names this process in logs and iceoryx2. Needs tokio's multi-threaded runtime.
    pub async fn open(config: BusConfig, node_name: &str) -> Result<Self, BusError> {
        Self::open_with_hub(config, node_name, MemoryHub::new()).await
    }

    /// As [`Bus::open`], with `memory` topics going through `hub` (shared by the test's buses).
    pub async fn open_with_hub(
        config: BusConfig,
        node_name: &str,
        hub: MemoryHub,
    ) -> Result<Self, BusError> {
        // Boxed, so that it is compiled once, in this crate (see `zenoh_transport`).
        Self::open_boxed(config, node_name.to_string(), hub).await
    }

    fn open_boxed(
        config: BusConfig,
        node_name: String,
        hub: MemoryHub,
    ) -> zt::BoxFuture<'static, Result<Self, BusError>> {
        Box::pin(async move {
            let node_name = node_name.as_str();
            Self::open_unboxed(config, node_name, hub).await
        })
    }

    async fn open_unboxed(
        config: BusConfig,
        node_name: &str,
        hub: MemoryHub,
    ) -> Result<Self, BusError> {
        let zenoh = if config.uses(TransportKind::Zenoh) {
            if tokio::runtime::Handle::try_current()
                .map(|h| h.runtime_flavor())
                .ok()
                != Some(tokio::runtime::RuntimeFlavor::MultiThread)
            {
                return Err(BusError::Runtime("zenoh needs a multi-threaded tokio runtime (#[tokio::main] or flavor = \"multi_thread\")".into()));
            }
            Some(zt::open(&config.zenoh).await?)
        } else {
            None
        };
        let iox = if config.uses(TransportKind::Iceoryx2) {
            Some(IoxNode::new(&config.iceoryx2, node_name)?)
        } else {
            None
        };
        tracing::info!(node = node_name, robot = %config.robot_id, zenoh = zenoh.is_some(), iceoryx2 = iox.is_some(),
            listen = ?config.zenoh.listen, connect = ?config.zenoh.connect, domain = %config.iceoryx2.domain, "bus open");
        Ok(Self {
            inner: Arc::new(Inner {
                config,
                node_name: node_name.to_string(),
                memory: hub,
                zenoh,
                iox,
                counters: Arc::default(),
                ports: Mutex::default(),
            }),
        })
    }

    /// A bus with every topic on the in-memory `hub`: for unit tests of services.
    pub fn in_memory(robot_id: &str, node_name: &str, hub: &MemoryHub) -> Result<Self, BusError> {
        let config = BusConfig::with_defaults(robot_id, TransportKind::Memory)?;
        Ok(Self {
            inner: Arc::new(Inner {
                config,
                node_name: node_name.to_string(),
                memory: hub.clone(),
                zenoh: None,
                iox: None,
                counters: Arc::default(),
                ports: Mutex::default(),
            }),
        })
    }

    /// The configuration it was opened with.
    pub fn config(&self) -> &BusConfig {
        &self.inner.config
    }

    /// This robot's id.
    pub fn robot_id(&self) -> &str {
        &self.inner.config.robot_id
    }

    /// This process's node name.
    pub fn node_name(&self) -> &str {
        &self.inner.node_name
    }

    /// The transport that carries `topic`.
    pub fn transport_of<T, R>(&self, topic: Topic<T, R>) -> TransportKind {
        self.inner.config.transport_for(topic.name())
    }

    /// Every port opened so far.
    pub fn ports(&self) -> Vec<PortInfo> {
        self.inner
            .ports
            .lock()
            .map(|p| p.clone())
            .unwrap_or_default()
    }

    /// Counters summed over every port.
    pub fn stats(&self) -> Stats {
        self.inner.counters.snapshot()
    }

    /// What a port on `topic` is. A sender-keyed topic over Zenoh or in memory has one key per
    /// sender: a publisher's is `vantage/<robot>/<topic>/<sender>` (`sender` must be given, and a
    /// key chunk, on every transport), a subscriber's takes every sender (`…/<topic>/*`). Over
    /// iceoryx2 (one host, no access control between hosts) every sender shares the topic's key.
    fn port_info<T: WireMessage, R: Carrier<T>>(
        &self,
        topic: Topic<T, R>,
        direction: Direction,
        sender: Option<&str>,
    ) -> Result<PortInfo, BusError> {
        let transport = self.transport_of(topic);
        let robot = self.robot_id();
        let one_key = transport == TransportKind::Iceoryx2;
        let key = match (topic.sender_fn(), direction) {
            (None, _) => topic.key(robot),
            (Some(_), Direction::Subscribe) if one_key => topic.key(robot),
            (Some(_), Direction::Subscribe) => topic.every_sender_key(robot),
            (Some(_), Direction::Publish) => {
                let sender = sender.ok_or_else(|| {
                    BusError::Runtime(format!(
                        "topic `{}` is keyed by its sender: publish it with Bus::publisher_as",
                        topic.name()
                    ))
                })?;
                let key = topic
                    .sender_key(robot, sender)
                    .map_err(|e| BusError::Runtime(format!("topic `{}`: {e}", topic.name())))?;
                if one_key {
                    topic.key(robot)
                } else {
                    key
                }
            }
        };
        Ok(PortInfo {
            topic: topic.name(),
            key,
            message: T::NAME,
            transport,
            zero_copy: transport == TransportKind::Iceoryx2 && R::ZERO_COPY,
            direction,
        })
    }

    fn record(&self, info: &PortInfo) {
        tracing::info!(node = %self.inner.node_name, "{info}");
        if let Ok(mut p) = self.inner.ports.lock() {
            p.push(info.clone());
        }
    }

    fn zenoh(&self) -> Result<&zenoh::Session, BusError> {
        self.inner
            .zenoh
            .as_ref()
            .ok_or_else(|| BusError::Runtime("zenoh session not open".into()))
    }

    fn iox(&self) -> Result<&IoxNode, BusError> {
        self.inner
            .iox
            .as_ref()
            .ok_or_else(|| BusError::Runtime("iceoryx2 node not open".into()))
    }

    /// A publisher on `topic`, over the transport the config assigns to it. A topic keyed by its
    /// sender (`health`) needs [`Bus::publisher_as`].
    pub async fn publisher<T: WireMessage, R: Carrier<T>>(
        &self,
        topic: Topic<T, R>,
    ) -> Result<Publisher<T>, BusError> {
        self.open_publisher(topic, None).await
    }

    /// A publisher on a topic keyed by its sender (`health`), speaking for `sender` (a key
    /// chunk, e.g. the service's name): over Zenoh on `vantage/<robot>/<topic>/<sender>`, and it
    /// refuses a message that names another sender.
    pub async fn publisher_as<T: WireMessage, R: Carrier<T>>(
        &self,
        topic: Topic<T, R>,
        sender: &str,
    ) -> Result<Publisher<T>, BusError> {
        if topic.sender_fn().is_none() {
            return Err(BusError::Runtime(format!(
                "topic `{}` is not keyed by its sender: publish it with Bus::publisher",
                topic.name()
            )));
        }
        self.open_publisher(topic, Some(sender)).await
    }

    async fn open_publisher<T: WireMessage, R: Carrier<T>>(
        &self,
        topic: Topic<T, R>,
        sender: Option<&str>,
    ) -> Result<Publisher<T>, BusError> {
        let info = self.port_info(topic, Direction::Publish, sender)?;
        let key = info.key.clone();
        let sink: Box<dyn SinkObj<T>> = match info.transport {
            TransportKind::Memory => Box::new(BytePort {
                sink: ByteSink::Memory(self.inner.memory.clone()),
                key,
                transport: info.transport,
            }),
            TransportKind::Zenoh => {
                let z = zt::ZenohSink::new(self.zenoh()?, key.clone()).await?;
                Box::new(BytePort {
                    sink: ByteSink::Zenoh(z),
                    key,
                    transport: info.transport,
                })
            }
            TransportKind::Iceoryx2 => R::iox_publisher(self.iox()?, &key)?,
        };
        self.record(&info);
        Ok(Publisher {
            sink,
            info,
            port: Arc::default(),
            bus: self.inner.counters.clone(),
            sender: sender
                .zip(topic.sender_fn())
                .map(|(s, f)| (s.to_string(), f)),
        })
    }

    /// A subscriber on `topic`, over the transport the config assigns to it.
    pub async fn subscriber<T: WireMessage, R: Carrier<T>>(
        &self,
        topic: Topic<T, R>,
    ) -> Result<Subscriber<T>, BusError> {
        let info = self.port_info(topic, Direction::Subscribe, None)?;
        let delivery = topic.delivery();
        let queue = Arc::new(Queue::new(self.inner.config.queue_capacity, delivery));
        let port = Arc::<Counters>::default();
        let deliver = Deliver {
            queue: queue.clone(),
            port: port.clone(),
            bus: self.inner.counters.clone(),
            key: info.key.as_str().into(),
            sender: topic.sender_fn(),
        };
        let guard: Box<dyn Any + Send + Sync> = match info.transport {
            TransportKind::Memory => Box::new(
                self.inner
                    .memory
                    .subscribe(&info.key, deliver.into_byte_callback()),
            ),
            TransportKind::Zenoh => Box::new(
                zt::subscribe(
                    self.zenoh()?,
                    info.key.clone(),
                    deliver.into_byte_callback(),
                )
                .await?,
            ),
            TransportKind::Iceoryx2 => {
                R::iox_subscriber(self.iox()?, &info.key, DeliverObj(deliver))?
            }
        };
        self.record(&info);
        Ok(Subscriber {
            queue,
            delivery,
            info,
            port,
            _guard: guard,
        })
    }

    /// A publisher of raw bytes on `topic` (fault injection). Not available for topics that
    /// iceoryx2 carries as fixed-shape payloads. On a sender-keyed topic it speaks as sender
    /// [`RAW_SENDER`].
    pub async fn raw_publisher<T: WireMessage, R: Carrier<T>>(
        &self,
        topic: Topic<T, R>,
    ) -> Result<RawPublisher, BusError> {
        let sender = topic.sender_fn().map(|_| RAW_SENDER);
        let key = self.port_info(topic, Direction::Publish, sender)?.key;
        let transport = self.transport_of(topic);
        let sink = match transport {
            TransportKind::Memory => ByteSink::Memory(self.inner.memory.clone()),
            TransportKind::Zenoh => {
                ByteSink::Zenoh(zt::ZenohSink::new(self.zenoh()?, key.clone()).await?)
            }
            TransportKind::Iceoryx2 => ByteSink::Iox(Box::new(R::iox_raw(self.iox()?, &key)?)),
        };
        Ok(RawPublisher {
            port: BytePort {
                sink,
                key,
                transport,
            },
        })
    }

    /// Declares `service` alive (a Zenoh liveliness token when Zenoh is open, else in memory)
    /// until the token is dropped.
    pub async fn declare_alive(&self, service: &str) -> Result<AliveToken, BusError> {
        self.declare_token(liveliness_key(self.robot_id(), service))
            .await
    }

    /// Declares a liveliness token on `key` (Zenoh when open, else in memory) until it drops.
    async fn declare_token(&self, key: String) -> Result<AliveToken, BusError> {
        let guard: Box<dyn Any + Send + Sync> = match &self.inner.zenoh {
            Some(z) => Box::new(zt::declare_token(z, key.clone()).await?),
            None => Box::new(self.inner.memory.declare_alive(&key)),
        };
        Ok(AliveToken { key, _guard: guard })
    }

    /// Declares this node a follower of `topic` (a token on
    /// `vantage/<robot>/follows/<topic>/<node>`, [`vantage_msgs::topics::follower_key`]) until the
    /// token is dropped. Declare it once the node's subscribers on the topic are declared: a
    /// publisher that answers the token (the mapper sends the whole map) then reaches them, as
    /// Zenoh keeps one session's declarations in order. The node's name must be one key chunk.
    pub async fn declare_follower<T, R>(&self, topic: Topic<T, R>) -> Result<AliveToken, BusError> {
        let key =
            follower_key(self.robot_id(), topic.name(), &self.inner.node_name).map_err(|e| {
                BusError::Runtime(format!("following `{}`: node name: {e}", topic.name()))
            })?;
        self.declare_token(key).await
    }

    /// Every follower of `topic` ([`Bus::declare_follower`]) that comes or goes from now on
    /// (Zenoh liveliness when Zenoh is open, else the memory hub's); followers already there are
    /// not reported.
    pub async fn watch_followers<T, R>(&self, topic: Topic<T, R>) -> Result<AliveWatch, BusError> {
        self.watch_tokens(followers_prefix(self.robot_id(), topic.name()))
            .await
    }

    /// Liveliness changes of every token `<prefix><name>` (one key chunk after the prefix).
    async fn watch_tokens(&self, prefix: String) -> Result<AliveWatch, BusError> {
        let queue = Arc::new(Queue::new(
            self.inner.config.queue_capacity,
            Delivery::Every,
        ));
        let changed: AliveCallback = {
            let (queue, prefix) = (queue.clone(), prefix.clone());
            Arc::new(move |key: &str, alive: bool| {
                if let Some(name) = key.strip_prefix(&prefix) {
                    let _ = queue.push(AliveChange {
                        name: name.to_string(),
                        alive,
                    });
                }
            })
        };
        let guard: Box<dyn Any + Send + Sync> = match &self.inner.zenoh {
            Some(z) => Box::new(zt::watch_tokens(z, format!("{prefix}*"), changed).await?),
            None => Box::new(self.inner.memory.watch_alive(&prefix, changed)),
        };
        Ok(AliveWatch {
            queue,
            _guard: guard,
        })
    }

    /// Names of this robot's services that are alive right now, sorted (waits up to `timeout`
    /// for Zenoh replies).
    pub async fn alive_services(&self, timeout: Duration) -> Result<Vec<String>, BusError> {
        let prefix = liveliness_key(self.robot_id(), "");
        let keys = match &self.inner.zenoh {
            Some(z) => zt::live_tokens(z, format!("{prefix}*"), timeout).await?,
            None => self.inner.memory.alive_with_prefix(&prefix),
        };
        Ok(keys
            .into_iter()
            .filter_map(|k| k.strip_prefix(&prefix).map(str::to_string))
            .collect())
    }
}
