//! The bus's integration tests that can share one process: layered settings, the service
//! lifecycle, and one suite per transport. One test binary instead of three (each links the whole
//! transport stack, about a minute of a CI core apiece). `reconnect.rs` (timing-sensitive, a relay
//! it stalls) and `signals.rs` (signals are process-wide) keep their own binaries.

mod config;
mod service;
mod transports;
