//! The service lifecycle: a [`Service`] trait each `services/<name>` implements in its library,
//! a [`Shutdown`] signal passed in (so tests stop services without signals), and [`run_service`],
//! which logs the start-up diagnostics, holds the liveliness token, publishes heartbeats and gives
//! the service `bus.stop_grace_s` to finish after shutdown.

use std::future::Future;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tokio::sync::watch;
use vantage_msgs::{frames, topics, Header, Heartbeat, ServiceState, Stamp};

use crate::bus::Bus;
use crate::config::TransportKind;
use crate::error::{BusError, PublishError};

/// Resolves once shutdown is asked for. Clone it into every task.
#[derive(Debug, Clone)]
pub struct Shutdown {
    rx: watch::Receiver<bool>,
}

impl Shutdown {
    /// Waits until shutdown is triggered (or the trigger is dropped).
    pub async fn wait(&self) {
        let mut rx = self.rx.clone();
        // Err means the trigger is gone: nobody can ask any more, so treat it as a shutdown.
        let _ = rx.wait_for(|stop| *stop).await;
    }

    /// Whether shutdown has been triggered.
    pub fn is_triggered(&self) -> bool {
        *self.rx.borrow() || self.rx.has_changed().is_err()
    }
}

/// Triggers a [`Shutdown`].
#[derive(Debug)]
pub struct ShutdownTrigger {
    tx: watch::Sender<bool>,
}

impl ShutdownTrigger {
    /// Asks every holder of the matching [`Shutdown`] to stop.
    pub fn trigger(&self) {
        self.tx.send_replace(true);
    }

    /// Another receiver of this trigger.
    pub fn subscribe(&self) -> Shutdown {
        Shutdown {
            rx: self.tx.subscribe(),
        }
    }
}

/// A new trigger and its signal.
pub fn shutdown_channel() -> (ShutdownTrigger, Shutdown) {
    let (tx, rx) = watch::channel(false);
    (ShutdownTrigger { tx }, Shutdown { rx })
}

/// The environment variable through which `vantage up` tells its children its pid.
pub const SUPERVISOR_PID_ENV: &str = "VANTAGE_SUPERVISOR_PID";

/// How often a supervised service checks that its supervisor is still its parent.
const PARENT_CHECK: std::time::Duration = std::time::Duration::from_millis(250);

/// A [`Shutdown`] that fires on SIGINT or SIGTERM (spawns a task; call inside the runtime).
///
/// A service started by `vantage up` ([`SUPERVISOR_PID_ENV`] set) also stops when its supervisor is
/// gone (killed with `kill -9`, which it cannot forward): its parent pid then changes, and the service
/// shuts down gracefully instead of running on as an orphan.
pub fn shutdown_on_signals() -> std::io::Result<Shutdown> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut int = signal(SignalKind::interrupt())?;
    let mut term = signal(SignalKind::terminate())?;
    let supervisor = supervisor_pid();
    let (trigger, shutdown) = shutdown_channel();
    tokio::spawn(async move {
        let why = tokio::select! {
            _ = int.recv() => "SIGINT",
            _ = term.recv() => "SIGTERM",
            _ = supervisor_gone(supervisor) => "the supervisor is gone",
        };
        tracing::info!(reason = why, "shutdown requested");
        trigger.trigger();
    });
    Ok(shutdown)
}

/// The supervisor's pid if this process was started by it (and it is still the parent).
fn supervisor_pid() -> Option<u32> {
    let pid: u32 = std::env::var(SUPERVISOR_PID_ENV).ok()?.parse().ok()?;
    if std::os::unix::process::parent_id() != pid {
        tracing::warn!(
            supervisor = pid,
            parent = std::os::unix::process::parent_id(),
            "{SUPERVISOR_PID_ENV} names a process that is not this one's parent: not watching it"
        );
        return None;
    }
    Some(pid)
}

/// Resolves when the parent is no longer `supervisor`; never without one.
async fn supervisor_gone(supervisor: Option<u32>) {
    let Some(pid) = supervisor else {
        return std::future::pending().await;
    };
    let mut tick = tokio::time::interval(PARENT_CHECK);
    loop {
        tick.tick().await;
        if std::os::unix::process::parent_id() != pid {
            tracing::error!(
                supervisor = pid,
                "the supervisor (vantage up) is gone: stopping"
            );
            return;
        }
    }
}

/// Topics a service uses and what it waits for, for the start-up log.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ServicePorts {
    /// Topic names it subscribes to.
    pub subscribes: Vec<&'static str>,
    /// Topic names it publishes.
    pub publishes: Vec<&'static str>,
    /// What it waits for before working (e.g. "first map", "model models/gain_mlp.onnx").
    pub waits_for: Vec<String>,
}

/// Why a service stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// Opening a port failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Publishing failed.
    #[error(transparent)]
    Publish(#[from] PublishError),
    /// The service's own failure.
    #[error("{0}")]
    Failed(String),
    /// The service did not stop within `bus.stop_grace_s` after shutdown.
    #[error("{service} did not stop within {grace_s} s of the shutdown signal")]
    StopTimeout {
        /// Service name.
        service: String,
        /// The grace period, seconds.
        grace_s: f64,
    },
}

/// What a running service is handed.
#[derive(Debug, Clone)]
pub struct ServiceContext {
    /// The bus to open ports on.
    pub bus: Bus,
    /// Fires when the service must stop; `run` should return soon after.
    pub shutdown: Shutdown,
}

/// One service: its behaviour lives in a library and is tested over the in-memory bus.
pub trait Service: Send + 'static {
    /// Name, e.g. `mapper`: the liveliness key and heartbeat name (`[A-Za-z0-9_-]`).
    fn name(&self) -> &str;
    /// Topics it uses, logged at start-up with the transport of each.
    fn ports(&self) -> ServicePorts {
        ServicePorts::default()
    }
    /// Runs until done or until `ctx.shutdown` fires.
    fn run(self, ctx: ServiceContext) -> impl Future<Output = Result<(), ServiceError>> + Send;
}

fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Runs `service` on `bus` until it returns or `shutdown` fires (then it has `bus.stop_grace_s`).
/// Logs its ports with their transports, declares it alive, and publishes a heartbeat on
/// `health/<service>` (`topics::HEALTH`, keyed by its sender) every `bus.health_period_s`.
pub async fn run_service<S: Service>(
    service: S,
    bus: Bus,
    shutdown: Shutdown,
) -> Result<(), ServiceError> {
    let name = service.name().to_string();
    let ports = service.ports();
    let presence = start_presence(bus.clone(), name.clone(), ports, shutdown.clone()).await?;
    let ctx = ServiceContext {
        bus: bus.clone(),
        shutdown: shutdown.clone(),
    };
    // Boxed, not pinned on the stack, so that it can be dropped (the service's ports and state
    // with it) before its presence ends: watchers see it gone only once it is.
    let mut run = Box::pin(service.run(ctx));
    let grace_s = bus.config().stop_grace_s;
    let result = tokio::select! {
        r = &mut run => r,
        _ = shutdown.wait() => match tokio::time::timeout(Duration::from_secs_f64(grace_s), &mut run).await {
            Ok(r) => r,
            Err(_) => Err(ServiceError::StopTimeout { service: name.clone(), grace_s }),
        },
    };
    drop(run);
    presence.end(&result);
    result
}

/// A running service's presence on the bus: its liveliness token and its heartbeat task.
struct Presence {
    name: String,
    _alive: crate::bus::AliveToken,
    beat: tokio::task::JoinHandle<()>,
}

impl Presence {
    /// Stops the heartbeats and logs how the service ended.
    fn end(self, result: &Result<(), ServiceError>) {
        self.beat.abort();
        match result {
            Ok(()) => tracing::info!(service = %self.name, "stopped"),
            Err(e) => tracing::error!(service = %self.name, error = %e, "stopped with an error"),
        }
    }
}

/// Logs the ports, declares the service alive and starts its heartbeats: the part of
/// [`run_service`] that does not depend on the service, boxed so that it is compiled once, in this
/// crate, and not into every service binary (see `zenoh_transport`).
fn start_presence(
    bus: Bus,
    name: String,
    ports: ServicePorts,
    shutdown: Shutdown,
) -> crate::zenoh_transport::BoxFuture<'static, Result<Presence, ServiceError>> {
    Box::pin(async move {
        let cfg = bus.config().clone();
        tracing::info!(service = %name, robot = %cfg.robot_id, "starting");
        let line = |t: &&str| {
            // Heartbeats are keyed by their sender (a subscriber takes every service's key), but
            // not over iceoryx2 (one key there).
            let key = if *t == topics::HEALTH.name()
                && cfg.transport_for(t) != crate::TransportKind::Iceoryx2
            {
                topics::HEALTH.every_sender_key(&cfg.robot_id)
            } else {
                topics::topic_key(&cfg.robot_id, t)
            };
            format!("{t} → {key} over {}", cfg.transport_for(t))
        };
        for t in &ports.subscribes {
            tracing::info!(service = %name, "listens to {}", line(t));
        }
        for t in &ports.publishes {
            tracing::info!(service = %name, "publishes {}", line(t));
        }
        for w in &ports.waits_for {
            tracing::info!(service = %name, "waits for {w}");
        }
        if cfg.uses(TransportKind::Zenoh) {
            tracing::info!(service = %name, listen = ?cfg.zenoh.listen, connect = ?cfg.zenoh.connect,
            multicast = cfg.zenoh.multicast_scouting, gossip = cfg.zenoh.gossip_scouting, "zenoh peer");
        }
        if cfg.uses(TransportKind::Iceoryx2) {
            tracing::info!(service = %name, domain = %cfg.iceoryx2.domain, "iceoryx2 domain");
        }
        let _alive = bus.declare_alive(&name).await?;
        let health = bus.publisher_as(topics::HEALTH, &name).await?;

        let started = Instant::now();
        let beat = {
            let (bus, name, shutdown) = (bus.clone(), name.clone(), shutdown.clone());
            let period = Duration::from_secs_f64(cfg.health_period_s);
            async move {
                let mut seq = 0u64;
                let mut tick = tokio::time::interval(period);
                loop {
                    tokio::select! {
                        _ = tick.tick() => {}
                        _ = shutdown.wait() => return,
                    }
                    let s = bus.stats();
                    let hb = Heartbeat {
                        header: Header::new(
                            bus.robot_id(),
                            seq,
                            Stamp::wall(wall_s()),
                            frames::MAP,
                        ),
                        service: name.clone(),
                        state: ServiceState::Running,
                        uptime_s: started.elapsed().as_secs_f64(),
                        messages_in: s.received,
                        messages_out: s.published,
                        decode_errors: s.decode_errors,
                    };
                    seq += 1;
                    if let Err(e) = health.publish(&hb) {
                        tracing::warn!(service = %name, error = %e, "heartbeat not sent");
                    }
                }
            }
        };
        let beat = tokio::spawn(beat);
        Ok(Presence { name, _alive, beat })
    })
}
