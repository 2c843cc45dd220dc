//! vantage-record: what Vantage shows live and keeps. ROS 2 messages (the `vantage-ros2`
//! structs, CDR with their `ros2msg` schemas, as rosbag2 writes them) go through one
//! [`Recorder`] to two sinks of the Foxglove SDK: an MCAP file (chunked, lz4, bounded memory:
//! `ros2 bag info`/`play`, Foxglove and the `mcap` tools open it as it is) and a Foxglove
//! WebSocket server (live view). [`replay`] reads any MCAP of ROS 2 messages back, ours or a
//! rosbag2 recording of a real robot.
//!
//! The recorder never blocks its caller at run time: messages are encoded on the caller's thread
//! and handed to the recorder's own thread through a bounded queue (messages and bytes); when the
//! queue is full (a slow disk, a slow viewer) the message is dropped and counted, never the plan
//! that produced it. The lab asks for a lossless recorder instead ([`RecordOptions::lossless`]):
//! its simulated time stands still while it waits.
//!
//! Channel names are ROS's ([`topics`]): `/map`, `/odom`, `/scan`, `/tf`, `/cmd_vel`, and the
//! `/vantage/...` views the ROS 2 bridge also publishes.

pub mod replay;
pub mod schema;
pub mod topics;

mod recorder;

pub use recorder::{
    RecordError, RecordOptions, RecordStats, Recorder, DEFAULT_QUEUE, MAX_QUEUED_BYTES,
};

/// The live view's address when `--view` names none: Foxglove's default port, loopback only.
pub const DEFAULT_VIEW: &str = "127.0.0.1:8765";

/// Host and port of a `--view` value (`HOST:PORT`, `:PORT` for loopback, or a bare `PORT`).
pub fn parse_view_addr(s: &str) -> Result<(String, u16), String> {
    let (host, port) = match s.rsplit_once(':') {
        Some((h, p)) => (if h.is_empty() { "127.0.0.1" } else { h }, p),
        None => ("127.0.0.1", s),
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let port: u16 = port.parse().map_err(|_| {
        format!("--view {s:?}: expected HOST:PORT (e.g. {DEFAULT_VIEW}), the port a number 0–65535")
    })?;
    if host.is_empty() || host.chars().any(char::is_whitespace) {
        return Err(format!("--view {s:?}: no host"));
    }
    Ok((host.to_string(), port))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_addresses_default_to_loopback_and_bad_ports_are_named() {
        assert_eq!(
            parse_view_addr(DEFAULT_VIEW),
            Ok(("127.0.0.1".into(), 8765))
        );
        assert_eq!(parse_view_addr(":9000"), Ok(("127.0.0.1".into(), 9000)));
        assert_eq!(parse_view_addr("9001"), Ok(("127.0.0.1".into(), 9001)));
        assert_eq!(parse_view_addr("0.0.0.0:0"), Ok(("0.0.0.0".into(), 0)));
        assert_eq!(parse_view_addr("[::1]:8765"), Ok(("::1".into(), 8765)));
        let e = parse_view_addr("localhost:http").expect_err("not a port");
        assert!(
            e.contains("localhost:http") && e.contains("HOST:PORT"),
            "{e}"
        );
        assert!(parse_view_addr("host:70000").is_err());
    }
}
