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

/// Why a file cannot be read at all.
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
    /// Not an MCAP file, or broken before its first message.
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
    mut each: impl FnMut(RecordedMessage<'_>),
) -> Result<ReadSummary, ReplayError> {
    let shown = path.display().to_string();
    let mut file = File::open(path).map_err(|source| ReplayError::Io {
        path: shown.clone(),
        source,
    })?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(1 << 30),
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
                let buf = reader.insert(n);
                let got = file.read(buf).map_err(|source| ReplayError::Io {
                    path: shown.clone(),
                    source,
                })?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { data, opcode } => {
                records += 1;
                let record = match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(e) => {
                        summary.cut_short = Some(format!("record {records}: {e}"));
                        break;
                    }
                };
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
