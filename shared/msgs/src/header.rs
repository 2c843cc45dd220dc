//! The header every wire message carries, and the names of the frames used on the wire.

use serde::{Deserialize, Serialize};

use crate::validate::{check_finite, check_name, InvalidField};

/// Names of the coordinate frames used in `Header::frame_id`.
pub mod frames {
    /// The world-fixed map frame: x east, y north, metres. Occupancy grids and poses live here.
    pub const MAP: &str = "map";
    /// The robot body: x forward, y left, metres. Velocity commands are in this frame.
    pub const BASE_LINK: &str = "base_link";
    /// The range sensor: x along the optical axis. Scan angles are measured in this frame.
    pub const SENSOR: &str = "sensor";
}

/// Which clock a [`Stamp`] was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TimeSource {
    /// Simulated time published by the sim bridge on the clock topic (seconds since the sim started).
    Sim,
    /// Wall-clock time (seconds since the Unix epoch).
    Wall,
}

/// A point in time, in seconds, with the clock it was read from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stamp {
    /// Seconds on the clock named by `source`.
    pub time_s: f64,
    /// The clock `time_s` was read from.
    pub source: TimeSource,
}

impl Stamp {
    /// A stamp in simulated seconds.
    pub fn sim(time_s: f64) -> Self {
        Self {
            time_s,
            source: TimeSource::Sim,
        }
    }

    /// A stamp in wall-clock seconds since the Unix epoch.
    pub fn wall(time_s: f64) -> Self {
        Self {
            time_s,
            source: TimeSource::Wall,
        }
    }
}

/// The header of every message (like `std_msgs/Header`, plus the robot id and sequence number).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// The robot this message is about; the `<robot>` in the topic key. `[A-Za-z0-9_-]`, ≤ 32 bytes.
    pub robot_id: String,
    /// Sequence number, counted per publisher from 0.
    pub seq: u64,
    /// When the data was taken (sensor data) or made (everything else).
    pub stamp: Stamp,
    /// The frame the message's coordinates are in (see [`frames`]); ≤ 32 bytes.
    pub frame_id: String,
}

impl Header {
    /// A header with the given fields.
    pub fn new(
        robot_id: impl Into<String>,
        seq: u64,
        stamp: Stamp,
        frame_id: impl Into<String>,
    ) -> Self {
        Self {
            robot_id: robot_id.into(),
            seq,
            stamp,
            frame_id: frame_id.into(),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), InvalidField> {
        check_name("header.robot_id", &self.robot_id, false)?;
        check_name("header.frame_id", &self.frame_id, true)?;
        check_finite("header.stamp.time_s", self.stamp.time_s)
    }
}
