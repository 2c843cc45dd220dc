//! # vantage-core
//!
//! Everything that explores, as plain data in and plain data out: occupancy grids and map files,
//! ground-truth worlds and their generators, the robot's body and the configuration space it makes,
//! the camera as 2-D ray casting, the motion/time model, the
//! local map L_t and its encodings, the sampling-based planners and RH-NBVP, frontiers and the global
//! planner, and the episode runner with the paper's metrics.
//!
//! Invariants: no I/O except reading and writing map files ([`mapfile`]), no async, no bus, no global
//! RNG (every random draw comes from an RNG passed in), no panics on data from outside. Metric units
//! (metres, seconds, radians) at interfaces; inside, positions are grid coordinates in voxels (see
//! [`grid`]).

pub mod audit;
pub mod builtin;
pub mod encoding;
pub mod episode;
pub mod footprint;
pub mod frontier;
pub mod global;
pub mod grid;
pub mod mapfile;
pub mod motion;
pub mod planner;
pub mod scan;
pub mod sensor;
pub mod sim;
pub mod world;

pub use episode::{run_episode, EndReason, EpisodeConfig, EpisodeResult, GlobalMove, Preset};
pub use grid::{Cell, GridPose, OccupancyGrid};
pub use world::World;

/// Errors of the core: bad parameters, impossible worlds, bad map files, failing planner components.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A parameter is out of range; the message names it.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// No start pose with the required free margin exists (or none was found).
    #[error("world `{world}` has no free start with a {margin_m} m margin (gave up after {tries} draws)")]
    NoFreeStart {
        /// The world.
        world: String,
        /// Required free margin around the start (m).
        margin_m: f64,
        /// Draws made.
        tries: usize,
    },
    /// A given start pose is unusable.
    #[error("invalid start: {0}")]
    InvalidStart(String),
    /// A map file is unreadable or inconsistent.
    #[error(transparent)]
    MapFile(#[from] mapfile::MapFileError),
    /// A planner component failed.
    #[error(transparent)]
    Planner(#[from] planner::PlannerError),
}

/// The message of a caught panic (the payload `std::panic::catch_unwind` returns), if it carried
/// one: a `String` or a `&str`.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> Option<String> {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
}
