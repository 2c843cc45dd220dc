//! The bridge's ROS 2 node: a Zenoh session on the robot's ROS 2 graph (the rmw_zenoh router, or
//! a zenoh-bridge-ros2dds), publishers that put CDR with rmw_zenoh's attachment, subscribers that
//! hand raw samples to the service, and the liveliness tokens that make the bridge a node in
//! `ros2 node list` / `ros2 topic info -v`. Wire conventions are `vantage_ros2::rmw`'s.
//!
//! Transient local (`/vantage/map`): besides the live put, the publisher answers rmw_zenoh's
//! history query (`<key>/@adv/**`, sent by an AdvancedSubscriber at start and when it detects a
//! publisher) from a queryable on `<key>/@adv/pub/<zid>/uhlc/_` with the last sample, and declares
//! a liveliness token on that key so late subscribers find it — what zenoh-ext's
//! AdvancedPublisher with a one-sample cache does.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicI64, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::mpsc;
use vantage_ros2::rmw::{
    gid_of, Attachment, Durability, EntityKind, KeyMode, NodeIdentity, Qos, ATTACHMENT_LEN,
};
use vantage_ros2::{encode, type_hash, RosMessage};
use zenoh::Wait;

/// A sample as it arrived: CDR payload and the attachment, if any.
#[derive(Debug, Clone)]
pub struct RawSample {
    /// The CDR bytes.
    pub payload: Vec<u8>,
    /// The attachment bytes.
    pub attachment: Option<Vec<u8>>,
}

/// The last sample a publisher put (payload, attachment), which its history queryable answers.
type LastSample = Arc<Mutex<Option<(Vec<u8>, Vec<u8>)>>>;

/// Samples queued per subscription before new ones are dropped (counted by the caller)...
const QUEUE: usize = 32;
/// ... and at most this many bytes' worth of them (a SLAM map queue holds one).
const QUEUE_BYTES: usize = 64 << 20;

/// Why the ROS side could not be set up.
#[derive(Debug, thiserror::Error)]
#[error("ROS 2 side: {what} `{key}`: {reason}")]
pub struct NodeError {
    what: &'static str,
    key: String,
    reason: String,
}

fn nerr<'a>(what: &'static str, key: &'a str) -> impl FnOnce(zenoh::Error) -> NodeError + 'a {
    move |e| NodeError {
        what,
        key: key.to_string(),
        reason: e.to_string(),
    }
}

/// The Zenoh configuration of the ROS side: a peer that dials `connect` (the rmw_zenoh router,
/// `tcp/127.0.0.1:7447` by default), listens on `listen`, no multicast scouting, timestamps on
/// (as rmw_zenoh's session config has them).
pub fn session_config(connect: &[String], listen: &[String]) -> Result<zenoh::Config, NodeError> {
    let mut c = zenoh::Config::default();
    let json = |v: serde_json::Value| v.to_string();
    for (key, value) in [
        ("mode", json("peer".into())),
        ("connect/endpoints", json(connect.to_vec().into())),
        ("listen/endpoints", json(listen.to_vec().into())),
        ("scouting/multicast/enabled", json(false.into())),
        ("timestamping/enabled", json(true.into())),
    ] {
        c.insert_json5(key, &value).map_err(nerr("setting", key))?;
    }
    Ok(c)
}

/// The bridge as a ROS 2 node.
pub struct RosNode {
    session: zenoh::Session,
    mode: KeyMode,
    identity: NodeIdentity,
    next_entity: AtomicU32,
    _token: Option<zenoh::liveliness::LivelinessToken>,
}

impl RosNode {
    /// Opens the session and, for rmw_zenoh, declares the node's token.
    pub async fn open(
        config: zenoh::Config,
        mode: KeyMode,
        namespace: &str,
        name: &str,
    ) -> Result<Self, NodeError> {
        let session = zenoh::open(config)
            .await
            .map_err(nerr("opening the session for node", name))?;
        let domain_id = match &mode {
            KeyMode::RmwZenoh { domain_id } => *domain_id,
            KeyMode::Ros2Dds { .. } => 0,
        };
        let identity = NodeIdentity {
            domain_id,
            zid: session.zid().to_string(),
            node_id: 0,
            namespace: namespace.to_owned(),
            name: name.to_owned(),
        };
        let token = if mode.is_rmw_zenoh() {
            let key = identity.node_token().0;
            Some(
                session
                    .liveliness()
                    .declare_token(key.clone())
                    .await
                    .map_err(nerr("declaring the node token", &key))?,
            )
        } else {
            None
        };
        Ok(Self {
            session,
            mode,
            identity,
            next_entity: AtomicU32::new(1),
            _token: token,
        })
    }

    /// The node's Zenoh id.
    pub fn zid(&self) -> &str {
        &self.identity.zid
    }

    async fn endpoint_token(
        &self,
        kind: EntityKind,
        topic: &str,
        type_name: &str,
        qos: &Qos,
    ) -> Result<(Option<zenoh::liveliness::LivelinessToken>, [u8; 16]), NodeError> {
        let id = self.next_entity.fetch_add(1, Ordering::Relaxed);
        let hash = type_hash(type_name).map_err(|e| NodeError {
            what: "type hash of",
            key: type_name.into(),
            reason: e.to_string(),
        })?;
        let key = self
            .identity
            .endpoint_token(kind, id, topic, type_name, &hash, qos)
            .0;
        let gid = gid_of(&key);
        if !self.mode.is_rmw_zenoh() {
            return Ok((None, gid));
        }
        let token = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .await
            .map_err(nerr("declaring the token", &key))?;
        Ok((Some(token), gid))
    }

    fn data_key(&self, topic: &str, type_name: &str) -> Result<String, NodeError> {
        let hash = type_hash(type_name).map_err(|e| NodeError {
            what: "type hash of",
            key: type_name.into(),
            reason: e.to_string(),
        })?;
        Ok(self.mode.data_key(topic, type_name, &hash))
    }

    /// A publisher of `T` on `topic` (fully qualified) with `qos`.
    pub async fn publisher<T: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<RosPublisher<T>, NodeError> {
        self.publisher_with(topic, qos, zenoh::qos::Priority::default())
            .await
    }

    /// A publisher for commands: Zenoh's real-time priority, sent at once (express), so a large
    /// map on the same session never holds a stop command back.
    pub async fn command_publisher<T: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<RosPublisher<T>, NodeError> {
        self.publisher_with(topic, qos, zenoh::qos::Priority::RealTime)
            .await
    }

    async fn publisher_with<T: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
        priority: zenoh::qos::Priority,
    ) -> Result<RosPublisher<T>, NodeError> {
        let key = self.data_key(topic, T::TYPE_NAME)?;
        let (token, gid) = self
            .endpoint_token(EntityKind::Publisher, topic, T::TYPE_NAME, &qos)
            .await?;
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .congestion_control(zenoh::qos::CongestionControl::Drop)
            .priority(priority)
            .express(priority == zenoh::qos::Priority::RealTime)
            .await
            .map_err(nerr("declaring a publisher on", &key))?;
        let last: LastSample = Arc::default();
        let history = if qos.durability == Durability::TransientLocal {
            let cache_key = format!("{key}/@adv/pub/{}/uhlc/_", self.identity.zid);
            let (reply_key, cached) = (key.clone(), last.clone());
            let queryable = self
                .session
                .declare_queryable(cache_key.clone())
                .callback(move |query| {
                    let sample = cached.lock().ok().and_then(|g| g.clone());
                    if let Some((payload, attachment)) = sample {
                        let reply = query.reply(reply_key.clone(), payload);
                        let sent = if attachment.is_empty() {
                            reply.wait()
                        } else {
                            reply.attachment(attachment).wait()
                        };
                        if let Err(e) = sent {
                            tracing::debug!(key = %reply_key, "history reply refused: {e}");
                        }
                    }
                })
                .await
                .map_err(nerr("declaring the history queryable on", &cache_key))?;
            let token = self
                .session
                .liveliness()
                .declare_token(cache_key.clone())
                .await
                .map_err(nerr("declaring the history token", &cache_key))?;
            Some((queryable, token))
        } else {
            None
        };
        Ok(RosPublisher {
            publisher,
            key,
            gid,
            rmw: self.mode.is_rmw_zenoh(),
            sequence: AtomicI64::new(1),
            last,
            _history: history,
            _token: token,
            _type: PhantomData,
        })
    }

    /// What a transient-local publisher of `T` on `topic` holds (the last sample of its history),
    /// asked as rmw_zenoh's AdvancedSubscriber asks it: `<key>/@adv/**`, replies on the data key;
    /// the first reply that fits `max_bytes`, waiting at most 0.3 s.
    pub async fn latched<T: RosMessage>(&self, topic: &str, max_bytes: usize) -> Vec<RawSample> {
        let Ok(key) = self.data_key(topic, T::TYPE_NAME) else {
            return Vec::new();
        };
        let replies = self
            .session
            .get(format!("{key}/@adv/**?_max=1"))
            .accept_replies(zenoh::query::ReplyKeyExpr::Any)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(std::time::Duration::from_millis(300))
            .await;
        let Ok(replies) = replies else {
            return Vec::new();
        };
        // The first fitting reply only: one map is what is wanted, and a queryable answering
        // many (or huge) ones must not make the bridge hold them all.
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                if sample.key_expr().as_str() == key && sample.payload().len() <= max_bytes {
                    return vec![RawSample {
                        payload: sample.payload().to_bytes().into_owned(),
                        attachment: sample.attachment().map(|a| a.to_bytes().into_owned()),
                    }];
                }
            }
        }
        Vec::new()
    }

    /// A subscription to `T` on `topic` (fully qualified): raw samples, decoded by the caller (so
    /// it can count what is wrong with them).
    pub async fn subscriber<T: RosMessage>(
        &self,
        topic: &str,
        qos: Qos,
        max_bytes: usize,
    ) -> Result<RosSubscriber, NodeError> {
        let key = self.data_key(topic, T::TYPE_NAME)?;
        let (token, _) = self
            .endpoint_token(EntityKind::Subscription, topic, T::TYPE_NAME, &qos)
            .await?;
        let (tx, rx) = mpsc::channel((QUEUE_BYTES / max_bytes.max(1)).clamp(1, QUEUE));
        let dropped = Arc::new(AtomicU32::new(0));
        let oversize = Arc::new(AtomicU32::new(0));
        let lost = dropped.clone();
        let too_large = oversize.clone();
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                // Refused before it is copied: a bad publisher cannot make the bridge hold
                // gigabytes in its queue.
                if sample.payload().len() > max_bytes {
                    too_large.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                let raw = RawSample {
                    payload: sample.payload().to_bytes().into_owned(),
                    attachment: sample.attachment().map(|a| a.to_bytes().into_owned()),
                };
                if tx.try_send(raw).is_err() {
                    lost.fetch_add(1, Ordering::Relaxed);
                }
            })
            .await
            .map_err(nerr("declaring a subscriber on", &key))?;
        Ok(RosSubscriber {
            rx,
            key,
            dropped,
            oversize,
            _subscriber: subscriber,
            _token: token,
        })
    }
}

/// A ROS 2 publisher.
pub struct RosPublisher<T> {
    publisher: zenoh::pubsub::Publisher<'static>,
    key: String,
    gid: [u8; 16],
    rmw: bool,
    sequence: AtomicI64,
    last: LastSample,
    _history: Option<(
        zenoh::query::Queryable<()>,
        zenoh::liveliness::LivelinessToken,
    )>,
    _token: Option<zenoh::liveliness::LivelinessToken>,
    _type: PhantomData<fn(&T)>,
}

fn unix_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

impl<T: RosMessage> RosPublisher<T> {
    /// The Zenoh key it puts on.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Puts `msg` (CDR; with the attachment under rmw_zenoh).
    pub fn publish(&self, msg: &T) -> Result<(), String> {
        let payload = encode(msg);
        let put = self.publisher.put(payload.clone());
        let result = if self.rmw {
            let attachment = Attachment {
                sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
                source_timestamp_ns: unix_ns(),
                gid: self.gid,
            }
            .encode();
            debug_assert_eq!(attachment.len(), ATTACHMENT_LEN);
            if let Ok(mut last) = self.last.lock() {
                *last = Some((payload, attachment.to_vec()));
            }
            put.attachment(attachment.to_vec()).wait()
        } else {
            if let Ok(mut last) = self.last.lock() {
                *last = Some((payload, Vec::new()));
            }
            put.wait()
        };
        result.map_err(|e| format!("put on {}: {e}", self.key))
    }
}

/// A ROS 2 subscription's queue of raw samples.
pub struct RosSubscriber {
    rx: mpsc::Receiver<RawSample>,
    key: String,
    dropped: Arc<AtomicU32>,
    oversize: Arc<AtomicU32>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _token: Option<zenoh::liveliness::LivelinessToken>,
}

impl RosSubscriber {
    /// The next sample (None once the session closed).
    pub async fn recv(&mut self) -> Option<RawSample> {
        self.rx.recv().await
    }

    /// The Zenoh key it listens on.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Samples dropped because the queue was full, since the last call.
    pub fn take_dropped(&self) -> u32 {
        self.dropped.swap(0, Ordering::Relaxed)
    }

    /// Samples refused as larger than the subscription's limit, since the last call.
    pub fn take_oversize(&self) -> u32 {
        self.oversize.swap(0, Ordering::Relaxed)
    }
}
