//! CDR as ROS 2 puts it on the wire: a 4-byte encapsulation header (`00 01 00 00`: plain CDR,
//! little endian; `00 00 00 00` big endian), then the message in OMG CDR (XCDR1) with each
//! primitive aligned to its size relative to the byte after the header.
//!
//! Decoding checks the header, refuses more than [`MAX_MESSAGE_BYTES`] and every length that
//! claims more bytes than are left, and allows at most 3 bytes after the message (the padding a
//! DDS writer may add to a 4-byte boundary). Nothing here panics or allocates more than the input
//! holds, whatever the bytes.

use byteorder::{BigEndian, LittleEndian};

use crate::msg::RosMessage;

/// The encapsulation header of plain little-endian CDR.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Plain big-endian CDR.
pub const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];
/// The largest payload decoded: a 4000² OccupancyGrid (16 MB) fits with room.
pub const MAX_MESSAGE_BYTES: usize = 64 << 20;
/// Trailing bytes allowed after the message (alignment padding).
const MAX_TRAILING: usize = 3;

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Fewer than the 4 header bytes.
    #[error("{0} bytes: shorter than the 4-byte CDR encapsulation header")]
    NoHeader(usize),
    /// A header other than plain CDR (`00 00` / `00 01`): e.g. parameter lists or XCDR2.
    #[error("encapsulation {0:02x} {1:02x}: only plain CDR (00 00 big endian, 00 01 little endian) is read")]
    Encapsulation(u8, u8),
    /// Larger than [`MAX_MESSAGE_BYTES`].
    #[error("{0} bytes: more than the {MAX_MESSAGE_BYTES}-byte limit")]
    TooLarge(usize),
    /// The body does not decode as the type (truncated, a length past the end, bad UTF-8, ...).
    #[error("not a {ty}: {why}")]
    Body {
        /// The type expected.
        ty: &'static str,
        /// The decoder's reason.
        why: String,
    },
    /// Bytes left over after the message.
    #[error("not a {ty}: {extra} bytes after the message")]
    Trailing {
        /// The type expected.
        ty: &'static str,
        /// How many bytes are left.
        extra: usize,
    },
}

/// `msg` as CDR, little endian, header included.
pub fn encode<T: RosMessage>(msg: &T) -> Vec<u8> {
    let mut out = CDR_LE.to_vec();
    // Serialising a plain struct into a Vec cannot fail: the only errors are the writer's (a Vec
    // does not fail) and types CDR cannot express (none of the message structs has one).
    match cdr_encoding::to_vec::<T, LittleEndian>(msg) {
        Ok(body) => out.extend_from_slice(&body),
        Err(e) => unreachable!("CDR of {} failed: {e}", T::TYPE_NAME),
    }
    out
}

/// The message in `bytes` (header first).
pub fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::NoHeader(bytes.len()));
    }
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(CdrError::TooLarge(bytes.len()));
    }
    let body = &bytes[4..];
    let decoded = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<T, BigEndian>(body),
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    };
    let (msg, used) = decoded.map_err(|e| CdrError::Body {
        ty: T::TYPE_NAME,
        why: e.to_string(),
    })?;
    let extra = body.len().saturating_sub(used);
    if extra > MAX_TRAILING {
        return Err(CdrError::Trailing {
            ty: T::TYPE_NAME,
            extra,
        });
    }
    Ok(msg)
}
