//! Reading a recording back: every message of an MCAP file in file order, with its channel's
//! topic and schema, streamed (a file of any size in bounded memory). Chunks may be lz4 (ours) or
//! zstd (rosbag2's default). A file cut short (a run killed mid-way) yields every message it still
//! holds, then says where it ended; any other damage (a bad record, an unknown compression) is an
//! error naming it.

use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

/// One recorded message.
#[derive(Debug, Clone, Copy)]
pub struct RecordedMessage<'a> {
    /// The channel's topic (`/map`).
    pub topic: &'a str,
    /// The schema's name (`nav_msgs/msg/OccupancyGrid`), empty without a schema.
    pub schema_name: &'a str,
    /// The channel's message encoding (`cdr` for ROS 2).
    pub encoding: &'a str,
    /// Log time, nanoseconds (the run's clock: simulated in the lab, the robot's at run time).
    pub log_time_ns: u64,
    /// The serialized message (CDR with its encapsulation header, for ROS 2).
    pub data: &'a [u8],
}

/// What reading a file found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadSummary {
    /// Messages handed to the caller.
    pub messages: u64,
    /// Channels declared.
    pub channels: usize,
    /// Why reading stopped before a proper end (a file cut short), if it did.
    pub cut_short: Option<String>,
}

/// Why a file cannot be read, or could not be read to its end (messages handed over before the
/// error stand).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not an MCAP file, or damaged anywhere (a record that does not parse or does not fit its
    /// chunk, an unknown compression); a file merely cut short is a
    /// [`ReadSummary::cut_short`] instead.
    #[error("{path} is not a readable MCAP file: {why}")]
    NotMcap {
        /// The file.
        path: String,
        /// What the reader said.
        why: String,
    },
}

/// Calls `each` with every message of the MCAP file at `path`, in file order.
pub fn read_messages(
    path: &Path,
    each: impl FnMut(RecordedMessage<'_>),
) -> Result<ReadSummary, ReplayError> {
    let shown = path.display().to_string();
    let file = File::open(path).map_err(|source| ReplayError::Io {
        path: shown.clone(),
        source,
    })?;
    read_messages_from(file, &shown, each)
}

/// Bytes handed to the MCAP reader per read.
const READ_STEP: usize = 1 << 20;

/// The largest record (a chunk, or a message in it) a recording may hold: 128 MiB, four times
/// the largest map Vantage records (2^25 cells, `vantage_msgs::MAX_GRID_CELLS`: 32 MiB of CDR)
/// and room for a camera frame or a point cloud of a rosbag2 recording. A record that claims more
/// is an error naming it.
pub const MAX_RECORD_BYTES: usize = 128 << 20;

/// [`read_messages`] of MCAP bytes from any reader; `shown` names the source in errors. The
/// bytes are handed to the MCAP reader in steps of [`READ_STEP`], so what a record header in the
/// file claims costs only the bytes that are really there. Inside a compressed chunk the reader
/// sets aside the length a record claims before decompressing it: at most
/// [`MAX_RECORD_BYTES`].
pub fn read_messages_from(
    mut file: impl Read,
    shown: &str,
    mut each: impl FnMut(RecordedMessage<'_>),
) -> Result<ReadSummary, ReplayError> {
    let shown = shown.to_string();
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(MAX_RECORD_BYTES),
    );
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, (String, u16, String)> = HashMap::new();
    let mut summary = ReadSummary::default();
    let mut records = 0u64;
    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(e) => e,
            Err(e) => {
                let ended = matches!(e, McapError::UnexpectedEof | McapError::UnexpectedEoc);
                if records == 0 || !ended {
                    return Err(ReplayError::NotMcap {
                        path: shown,
                        why: format!("{e} (after {records} records)"),
                    });
                }
                summary.cut_short = Some(e.to_string());
                break;
            }
        };
        match event {
            LinearReadEvent::ReadRequest(n) => {
                // At most READ_STEP at a time: the reader's buffer grows with the bytes that are
                // there, not with the length a (possibly corrupt) record header claims.
                let buf = reader.insert(n.min(READ_STEP));
                let got = file.read(buf).map_err(|source| ReplayError::Io {
                    path: shown.clone(),
                    source,
                })?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { data, opcode } => {
                records += 1;
                // The reader hands over whole records only, so one that does not parse is
                // damage, not a file cut short.
                let record =
                    mcap::parse_record(opcode, data).map_err(|e| ReplayError::NotMcap {
                        path: shown.clone(),
                        why: format!("record {records}: {e}"),
                    })?;
                match record {
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id, header.name);
                    }
                    Record::Channel(c) => {
                        channels.insert(c.id, (c.topic, c.schema_id, c.message_encoding));
                    }
                    Record::Message { header, data } => {
                        let Some((topic, schema_id, encoding)) = channels.get(&header.channel_id)
                        else {
                            continue;
                        };
                        let schema_name = schemas.get(schema_id).map_or("", String::as_str);
                        summary.messages += 1;
                        each(RecordedMessage {
                            topic,
                            schema_name,
                            encoding,
                            log_time_ns: header.log_time,
                            data: &data,
                        });
                    }
                    _ => {}
                }
            }
        }
    }
    summary.channels = channels.len();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader that remembers the largest read asked of it.
    struct Widest<'a> {
        bytes: &'a [u8],
        widest: usize,
    }

    impl Read for Widest<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            self.widest = self.widest.max(buf.len());
            self.bytes.read(buf)
        }
    }

    /// A recording of one status line, as the recorder writes it.
    fn recording() -> Vec<u8> {
        let path = std::env::temp_dir().join(format!("vantage-replay-{}.mcap", std::process::id()));
        let r = crate::Recorder::start(crate::RecordOptions {
            mcap: Some(path.clone()),
            ..Default::default()
        })
        .expect("start");
        r.log_text("/vantage/status", 0.0, "{}".into());
        r.finish().expect("finish");
        let bytes = std::fs::read(&path).expect("read");
        std::fs::remove_file(&path).ok();
        bytes
    }

    #[test]
    fn a_record_that_runs_past_its_uncompressed_chunk_is_an_error_before_it_is_read() {
        // Found by the `mcap` fuzz target: mcap 0.26 read such a record and then subtracted its
        // length from what was left of its chunk, which overflowed (a panic with overflow checks,
        // else the rest of the file read as that chunk's records); third_party/mcap refuses it
        // before reading past the chunk, so the error is the same whether the file holds the
        // claim or not.
        // (chunk bytes, bytes after the chunk): a record's header and 3 bytes of its claimed 100,
        // the same with the claim there to read, and a chunk too short for a record's header.
        for (chunk_len, after) in [(12usize, 0usize), (12, 200), (5, 0)] {
            let mut file = b"\x89MCAP0\r\n".to_vec();
            // Header record: opcode 1, 8 bytes (empty profile and library).
            file.push(0x01);
            file.extend(8u64.to_le_bytes());
            file.extend([0u8; 8]);
            // Chunk record, uncompressed: times, uncompressed size, no CRC, compression "", then
            // its compressed size and data: one record (opcode 0x80) that claims 100 bytes.
            let mut record = vec![0x80];
            record.extend(100u64.to_le_bytes());
            record.resize(chunk_len, 0);
            file.push(0x06);
            file.extend((40 + chunk_len as u64).to_le_bytes());
            file.extend([0u8; 16]);
            file.extend((chunk_len as u64).to_le_bytes());
            file.extend([0u8; 8]);
            file.extend((chunk_len as u64).to_le_bytes());
            file.extend(&record);
            file.extend(vec![0u8; after]);
            let shown = format!("chunk-{chunk_len}-{after}.mcap");
            let err = read_messages_from(&file[..], &shown, |_| {}).expect_err("a damaged chunk");
            let text = err.to_string();
            assert!(matches!(err, ReplayError::NotMcap { .. }), "{text}");
            assert!(text.contains(&shown), "{text}");
            let want = if chunk_len < 9 { 9 } else { 109 };
            assert!(
                text.contains(&format!("({want}) exceeds space in record ({chunk_len})")),
                "{text}"
            );
        }
    }

    #[test]
    fn an_attachment_too_short_for_its_crc_is_named_not_a_panic() {
        // Found by the `mcap` fuzz target: mcap 0.26 sliced an attachment's data as
        // `header..len - 4`, which panicked when the record was too short for its CRC.
        let mut file = b"\x89MCAP0\r\n".to_vec();
        file.push(0x01);
        file.extend(8u64.to_le_bytes());
        file.extend([0u8; 8]);
        // Attachment (opcode 9): log and create time, empty name and media type, data length 0
        // (32 bytes), then 2 bytes where its data's 4-byte CRC should be.
        file.push(0x09);
        file.extend(34u64.to_le_bytes());
        file.extend([0u8; 34]);
        let err = read_messages_from(&file[..], "attachment.mcap", |_| {}).expect_err("damage");
        let text = err.to_string();
        assert!(matches!(err, ReplayError::NotMcap { .. }), "{text}");
        assert!(text.contains("attachment.mcap"), "{text}");
        assert!(
            text.contains("record 2: Attachment length (4) exceeds space in record (2)"),
            "{text}"
        );
    }

    #[test]
    fn a_record_that_claims_more_than_the_file_holds_is_not_allocated_for() {
        // Found by the `mcap` fuzz target: a 3 KB file whose record claimed 900 MiB made the
        // reader ask for (and zero) the whole claim before a byte of it was read.
        let good = recording();
        let mut src = Widest {
            bytes: &good,
            widest: 0,
        };
        let summary = read_messages_from(&mut src, "good.mcap", |_| {}).expect("reads");
        assert_eq!(summary.messages, 1);
        // The first record (the header, opcode 1) after the 8-byte magic: its length is the
        // next 8 bytes. Under the record limit the claim is read for, in steps; over it, refused.
        assert_eq!(good[8], 0x01, "a header record first");
        for claim in [100u64 << 20, MAX_RECORD_BYTES as u64 + 1] {
            let mut bad = good.clone();
            bad[9..17].copy_from_slice(&claim.to_le_bytes());
            let mut src = Widest {
                bytes: &bad,
                widest: 0,
            };
            let err = read_messages_from(&mut src, "bad.mcap", |_| {}).expect_err("cut short");
            assert!(matches!(err, ReplayError::NotMcap { .. }), "{err}");
            assert!(err.to_string().contains("bad.mcap"), "{err}");
            assert!(
                src.widest <= READ_STEP,
                "a claim of {claim} bytes: asked for a {} byte read of a {} byte file",
                src.widest,
                bad.len()
            );
        }
    }
}
