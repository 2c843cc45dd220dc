//! vantage-bus: one publish/subscribe API over Zenoh, iceoryx2 and an in-memory hub, with the
//! transport chosen per topic by configuration; layered settings; the service lifecycle.
//!
//! * [`config`] — `Settings` (defaults → deploy TOML → `VANTAGE_…` env) and the validated
//!   [`BusConfig`]; every error names its key.
//! * [`bus`] — [`Bus`], [`Publisher`], [`Subscriber`]: typed by the topic table of `vantage-msgs`.
//! * [`fixed`] — the `#[repr(C)]` twins of the scan and the local map that iceoryx2 carries
//!   zero-copy (written and read in place in shared memory).
//! * [`service`] — the [`Service`] trait, [`Shutdown`] signal, and [`run_service`], which logs what
//!   a service listens to and publishes, keeps its liveliness token and heartbeat, and stops it
//!   gracefully.
//!
//! Invariants: a service never names a transport; no channel is unbounded; bad bytes on a topic
//! are logged, counted and dropped, and never stop a subscriber.
//!
//! ```
//! # #[tokio::main(flavor = "multi_thread", worker_threads = 2)]
//! # async fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use vantage_bus::{Bus, MemoryHub};
//! use vantage_msgs::{fixtures, topics};
//!
//! let hub = MemoryHub::new();
//! let bus = Bus::in_memory("tb3", "example", &hub)?;
//! let mut sub = bus.subscriber(topics::CMD_VEL).await?;
//! let publisher = bus.publisher(topics::CMD_VEL).await?;
//! publisher.publish(&fixtures::twist("tb3", 0))?;
//! assert_eq!(sub.recv().await, Some(fixtures::twist("tb3", 0)));
//! # Ok(()) }
//! ```

pub mod bus;
pub mod config;
pub mod error;
pub mod fixed;
mod iox;
mod memory;
pub mod queue;
pub mod service;
mod zenoh_transport;

pub use bus::{
    AliveChange, AliveToken, AliveWatch, Bus, Carrier, Direction, PortInfo, Publisher,
    RawPublisher, Stats, Subscriber, RAW_SENDER,
};
pub use config::{
    AccessPolicy, BusConfig, ConfigError, IoxSettings, IoxWake, Settings, SettingsBuilder,
    TransportKind, ZenohSettings,
};
pub use error::{BusError, PublishError};
pub use fixed::{FixedLaserScan, FixedLocalMap, FixedShape, ToFixedError};
pub use memory::MemoryHub;
pub use queue::Delivery;
pub use service::{
    run_service, shutdown_channel, shutdown_on_signals, Service, ServiceContext, ServiceError,
    ServicePorts, Shutdown, ShutdownTrigger, SUPERVISOR_PID_ENV,
};
pub use zenoh_transport::zenoh_config;
