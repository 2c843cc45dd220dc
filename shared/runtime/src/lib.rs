//! vantage-runtime: what the seven Vantage services share, and the tools around them.
//!
//! Each service's behaviour lives in its own room, `services/<name>` (a library with its decisions
//! and their unit tests, a README, a small `main`): `vantage-sim-bridge`, `vantage-mapper`,
//! `vantage-cropper`, `vantage-sampler`, `vantage-gain`, `vantage-frontier`, `vantage-tracker`.
//! This crate holds only what more than one of them (or the supervisor) needs:
//!
//! * [`cli`] — the shared `main` of every service binary (`--config`, `--check`, logging, the bus,
//!   signals).
//! * [`settings`] — the built-in defaults of every section, layered loading, validators whose
//!   errors name the key.
//! * [`convert`] — the only place where wire messages (metres, row-major grids) become core types
//!   (voxels, x-major grids) and back; [`situation`] rebuilds a planning situation from them.
//! * [`world`] — the `[sim_bridge]` world keys (the sim bridge explores it, the supervisor reports
//!   against it).
//! * [`deploy`] — the `[up]` section: which services run on this host and the Zenoh endpoints each
//!   gets; [`access`] — what another host may do on this host's sessions (mutual TLS, Zenoh access
//!   control derived from [`SERVICE_PUBLISHES`]). [`supervisor`] starts, checks, restarts and stops them; [`monitor`] watches the bus and
//!   writes the result folder; [`ctl`] is `vantage-ctl` (gain swap, fault injection).
//! * [`run`] — run identity: persisted state is restored only into the run that wrote it;
//!   [`watchdog`] — when a run stopped progressing and which stage stopped answering.
//!
//! Plan cycle (one `plan_seq` per plan, chosen by the tracker): tracker → `plan_request` (local) →
//! cropper (waits for a map at least as new as the request) → `local_map` (header.seq = plan_seq) →
//! sampler → `candidates` → gain → `next_best_view` → tracker drives → next request. A local minimum
//! (cropper), no feasible sample (sampler) or too many stuck moves (tracker) make a `plan_request`
//! with scope global → frontier → `global_path`; an empty global path means no frontier is left:
//! exploration is complete.
//!
//! Invariants: services never touch bytes or name a transport; bad messages are dropped with a
//! warning, never a panic; every random draw comes from a seeded RNG; every rule of exploration is
//! the core's (this crate and the services call it, they do not re-implement it).

pub mod access;
pub mod cli;
pub mod convert;
pub mod ctl;
pub mod deploy;
pub mod map_stream;
pub mod monitor;
pub mod record;
pub mod run;
pub mod settings;
pub mod situation;
pub mod supervisor;
pub mod watchdog;
pub mod world;

/// Errors of the runtime services.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A settings value is invalid; names the key.
    #[error("settings key `{key}`: {reason}")]
    Config {
        /// Full key, e.g. `mapper.resolution_m`.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A service refused its settings (`--check`) before anything started.
    #[error("service {service} refuses its settings: {reason}")]
    ServiceRefused {
        /// The service.
        service: String,
        /// Its own message (names the key at fault).
        reason: String,
    },
    /// A message is well-formed but does not fit this service (wrong geometry, ...).
    #[error("{0}")]
    BadMessage(String),
    /// The core refused something.
    #[error(transparent)]
    Core(#[from] vantage_core::CoreError),
    /// File I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Settings could not be loaded.
    #[error(transparent)]
    Settings(#[from] vantage_bus::ConfigError),
}

impl RuntimeError {
    /// A [`RuntimeError::Config`] for `key`.
    pub fn config(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Config {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

impl From<RuntimeError> for vantage_bus::ServiceError {
    fn from(e: RuntimeError) -> Self {
        Self::Failed(e.to_string())
    }
}

/// The services, in the order that fixes their Zenoh port offsets (`up.base_port + index`): the
/// seven of the pipeline, then the ROS 2 bridge, which takes the sim bridge's place on a real
/// robot (appended, so the other offsets stay).
pub const ALL_SERVICES: [&str; 8] = [
    "sim-bridge",
    "mapper",
    "cropper",
    "sampler",
    "gain",
    "frontier",
    "tracker",
    "ros2-bridge",
];

/// The topics each service publishes (its heartbeats on `health` aside), in [`ALL_SERVICES`] order.
/// The access control lets another host put exactly the topics of the services it runs
/// ([`access`]); `tests/services.rs` checks the table against every service's own ports.
pub const SERVICE_PUBLISHES: [(&str, &[&str]); 8] = [
    ("sim-bridge", &["scan", "odom", "clock"]),
    ("mapper", &["map", "map_delta"]),
    ("cropper", &["local_map", "plan_request"]),
    ("sampler", &["candidates", "plan_request"]),
    ("gain", &["next_best_view", "gain_swap_ack"]),
    ("frontier", &["global_path"]),
    ("tracker", &["plan_request", "cmd_vel", "tracker_status"]),
    ("ros2-bridge", &["scan", "odom", "map", "explore_request"]),
];
