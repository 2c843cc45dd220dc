//! The one codec seam: `encode` / `decode` for every [`WireMessage`].
//!
//! Wire layout: `MAGIC` (2 bytes, `b"VT"`), `WIRE_VERSION` (1 byte), the message's
//! [`WireMessage::WIRE_ID`] (1 byte), then the bincode 2 body (standard config: little endian,
//! varint integers). Decoding checks each part in that order and then runs
//! [`WireMessage::validate`], so a truncated, foreign, stale or random byte string gives a typed
//! [`DecodeError`] and never a panic or an unbounded allocation (bincode's size limit bounds every
//! length prefix).

use serde::{de::DeserializeOwned, Serialize};

use crate::header::Header;
use crate::validate::InvalidField;

/// First two bytes of every encoded message.
pub const MAGIC: [u8; 2] = *b"VT";
/// Version of the wire format; bumped on any change to a message's fields.
pub const WIRE_VERSION: u8 = 3;
/// Length of the prefix in front of the bincode body.
pub const PREFIX_LEN: usize = 4;
/// Largest body bincode will allocate for while decoding (64 MiB: a 4096×4096 grid fits).
pub const MAX_BODY_BYTES: usize = 64 << 20;

type Cfg = bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<MAX_BODY_BYTES>,
>;

const fn cfg() -> Cfg {
    bincode::config::standard().with_limit::<MAX_BODY_BYTES>()
}

/// A type that travels between processes.
pub trait WireMessage:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + Send + Sync + 'static
{
    /// Type id in the wire prefix; unique per message type.
    const WIRE_ID: u8;
    /// Type name used in errors and diagnostics.
    const NAME: &'static str;
    /// The message's header.
    fn header(&self) -> &Header;
    /// Checks the invariants a receiver relies on (finite numbers, unit rotations, sizes agree).
    fn validate(&self) -> Result<(), InvalidField>;
}

/// Why bytes did not decode into a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Fewer bytes than the wire prefix.
    #[error("expected a {expected} message: {len} bytes is shorter than the {PREFIX_LEN}-byte wire prefix")]
    Truncated {
        /// Bytes received.
        len: usize,
        /// The message type that was expected.
        expected: &'static str,
    },
    /// The first two bytes are not [`MAGIC`].
    #[error("expected a {expected} message: bad magic {found:02x?} (want {MAGIC:02x?}); not a vantage message")]
    BadMagic {
        /// The two bytes found.
        found: [u8; 2],
        /// The message type that was expected.
        expected: &'static str,
    },
    /// The sender speaks another wire version.
    #[error("expected a {expected} message: wire version {found}, this build speaks version {WIRE_VERSION}")]
    WrongVersion {
        /// Version byte found.
        found: u8,
        /// The message type that was expected.
        expected: &'static str,
    },
    /// A different message type was sent on this topic.
    #[error("expected a {expected} message (type id {expected_id}), got type id {found}")]
    WrongType {
        /// Type id found.
        found: u8,
        /// Type id wanted.
        expected_id: u8,
        /// The message type that was expected.
        expected: &'static str,
    },
    /// The body is not a valid bincode encoding of the type (cut short, bad tag, too large, ...).
    #[error("{expected}: malformed body: {reason}")]
    Malformed {
        /// The message type that was expected.
        expected: &'static str,
        /// bincode's description.
        reason: String,
    },
    /// Bytes are left over after the body.
    #[error("{expected}: {count} trailing bytes after the body")]
    TrailingBytes {
        /// The message type that was expected.
        expected: &'static str,
        /// Number of bytes left over.
        count: usize,
    },
    /// The body decoded but a field breaks its invariant.
    #[error("{expected}: {source}")]
    Invalid {
        /// The message type that was expected.
        expected: &'static str,
        /// The field and what is wrong with it.
        source: InvalidField,
    },
}

/// Encodes a message: wire prefix + bincode body.
pub fn encode<T: WireMessage>(msg: &T) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    encode_into(msg, &mut out);
    out
}

/// Encodes a message into `out` (cleared first), so a publisher can reuse one buffer.
pub fn encode_into<T: WireMessage>(msg: &T, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.push(WIRE_VERSION);
    out.push(T::WIRE_ID);
    // Writing into a Vec cannot fail, and our derived Serialize impls never return errors: the
    // only failure left would be a bug in this crate, not bad data.
    #[allow(clippy::expect_used)]
    bincode::serde::encode_into_std_write(msg, out, cfg())
        .expect("encoding a vantage message into a Vec is infallible");
}

/// Decodes bytes produced by [`encode`]; never panics.
pub fn decode<T: WireMessage>(bytes: &[u8]) -> Result<T, DecodeError> {
    let expected = T::NAME;
    if bytes.len() < PREFIX_LEN {
        return Err(DecodeError::Truncated {
            len: bytes.len(),
            expected,
        });
    }
    let found = [bytes[0], bytes[1]];
    if found != MAGIC {
        return Err(DecodeError::BadMagic { found, expected });
    }
    if bytes[2] != WIRE_VERSION {
        return Err(DecodeError::WrongVersion {
            found: bytes[2],
            expected,
        });
    }
    if bytes[3] != T::WIRE_ID {
        return Err(DecodeError::WrongType {
            found: bytes[3],
            expected_id: T::WIRE_ID,
            expected,
        });
    }
    let body = &bytes[PREFIX_LEN..];
    let (msg, used): (T, usize) =
        bincode::serde::decode_from_slice(body, cfg()).map_err(|e| DecodeError::Malformed {
            expected,
            reason: e.to_string(),
        })?;
    if used != body.len() {
        return Err(DecodeError::TrailingBytes {
            expected,
            count: body.len() - used,
        });
    }
    msg.validate()
        .map_err(|source| DecodeError::Invalid { expected, source })?;
    Ok(msg)
}
