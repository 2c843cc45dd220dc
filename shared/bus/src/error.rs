//! Errors of the bus: opening transports and ports, and publishing.

use crate::config::{ConfigError, TransportKind};

/// Opening the bus, a port or a liveliness token failed.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Zenoh refused to open a session or declare something.
    #[error("zenoh: {what} `{key}`: {reason}")]
    Zenoh {
        /// What was attempted (e.g. "opening the session on").
        what: &'static str,
        /// The key or endpoint list concerned.
        key: String,
        /// Zenoh's message.
        reason: String,
    },
    /// iceoryx2 refused to create a node, a service or a port.
    #[error("iceoryx2: {what} `{key}`: {reason}")]
    Iceoryx2 {
        /// What was attempted.
        what: &'static str,
        /// The service name concerned.
        key: String,
        /// iceoryx2's message.
        reason: String,
    },
    /// The tokio runtime cannot run this transport.
    #[error("{0}")]
    Runtime(String),
    /// A raw (byte) publisher was asked for on a topic that travels as a fixed-shape payload.
    #[error("topic `{key}` travels over iceoryx2 as a fixed-shape payload; raw bytes cannot be published on it")]
    RawNotSupported {
        /// The topic key.
        key: String,
    },
}

/// Publishing one message failed; the publisher stays usable.
#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    /// The message does not fit the topic's fixed-shape iceoryx2 payload.
    #[error("`{key}`: {source}")]
    TooLarge {
        /// The topic key.
        key: String,
        /// The field that does not fit.
        source: crate::fixed::ToFixedError,
    },
    /// On a topic keyed by its sender, a message that names another sender than the publisher's.
    #[error("`{key}`: the message names sender `{sender}`, not this publisher's")]
    OtherSender {
        /// The publisher's key.
        key: String,
        /// The sender the message names.
        sender: String,
    },
    /// The transport failed to send.
    #[error("publishing on `{key}` over {transport} failed: {reason}")]
    Transport {
        /// The topic key.
        key: String,
        /// The transport.
        transport: TransportKind,
        /// The transport's message.
        reason: String,
    },
}
