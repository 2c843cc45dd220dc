//! vantage-msgs: every type that crosses a Vantage process boundary, the topic keys and the one codec.
//!
//! * [`header`] — the [`Header`] every message carries (robot id, sequence, stamp, frame).
//! * [`sensor`], [`map`], [`plan`], [`control`] — the wire types, mirroring ROS 2 messages where one
//!   exists (`sensor_msgs/LaserScan`, `nav_msgs/OccupancyGrid`, `geometry_msgs/PoseArray`, ...), with
//!   units and frames in every field name or doc comment.
//! * [`codec`] — the only way bytes become messages: [`encode`] / [`decode`], a 4-byte prefix
//!   (magic, wire version, message type id) in front of a bincode body, typed [`DecodeError`]s.
//! * [`topics`] — the typed topic table; keys are `vantage/<robot>/<topic>` and built only here.
//!
//! No transport lives here: the `#[repr(C)]` twins that iceoryx2 carries zero-copy are
//! `vantage_bus::fixed`.
//!
//! Invariants: no service decodes bytes by hand; a decode of any byte string returns a value or a
//! [`DecodeError`], never panics; a decoded message has passed [`WireMessage::validate`].
//!
//! Frames used here: `map` (the world-fixed map frame, x east / y north, metres), `base_link` (the
//! robot body, x forward), `sensor` (the range sensor, x along the optical axis). Poses are named
//! `<to>_from_<from>`: `map_from_robot` maps a point in robot coordinates to map coordinates.

pub mod codec;
pub mod control;
pub mod fixtures;
pub mod header;
pub mod map;
pub mod plan;
pub mod sensor;
pub mod topics;
mod validate;

#[cfg(test)]
mod tests;

pub use codec::{decode, encode, encode_into, DecodeError, WireMessage, MAGIC, WIRE_VERSION};
pub use control::{
    GainEvaluator, GainSwapAck, GainSwapRequest, Heartbeat, ServiceState, SwapOutcome,
};
pub use header::{frames, Header, Stamp, TimeSource};
pub use map::{
    CellChange, LocalMap, MapMetaData, OccupancyGrid, OccupancyGridDelta, LOCAL_FREE,
    LOCAL_OCCUPIED, LOCAL_UNKNOWN, MAX_GRID_CELLS, OCC_FREE, OCC_OCCUPIED, OCC_UNKNOWN,
};
pub use plan::{
    Exploration, ExploreCommand, ExploreRequest, NextBestView, Path, PathKind, PlanReason,
    PlanRequest, PlanScope, PoseArray, TrackState, TrackerStatus,
};
pub use sensor::{Clock, LaserScan, Odometry, PoseStamped, Twist};
pub use topics::{validate_robot_id, Delivery, Encoded, Topic, ZeroCopy};
pub use validate::{InvalidField, MAX_NAME_LEN};

/// Re-exported so users of the poses need not pin nalgebra themselves.
pub use nalgebra;
