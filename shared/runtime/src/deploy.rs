//! The `[up]` section of a deploy file: which services run on this host and how their Zenoh peers
//! meet. Service `k` of [`crate::ALL_SERVICES`] listens on `tcp/<listen_host>:<base_port + k>` and
//! dials every other service of this host (`tcp/<dial_host>:<port>`) plus `remote_peers` (the other
//! host's services), so peers meet through listed endpoints with scouting off. `vantage up` hands
//! each child its endpoints as `VANTAGE_BUS__ZENOH__LISTEN` / `…__CONNECT` overrides.
//!
//! Secure by default: `listen_host` must be a loopback address, so plain TCP never leaves the
//! host. Another host reaches this one on `tls/<remote_listen_host>:<remote_base_port + k>` with
//! mutual TLS (`[bus.zenoh.tls]`, `enable_mtls = true`), and this host dials the other one only
//! over `tls/`; [`crate::access`] then limits what the other host may publish. Only
//! `insecure_plain_tcp = true` lifts these rules (plain TCP to and from anyone, no access control).
//! The rules are checked by [`crate::access::host_bus`], which every process of the host calls.

use serde::Deserialize;
use vantage_bus::Settings;

use crate::settings::{positive, section};
use crate::{RuntimeError, ALL_SERVICES};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    host: String,
    services: Vec<String>,
    listen_host: String,
    dial_host: String,
    base_port: u16,
    remote_listen_host: String,
    remote_base_port: u16,
    remote_peers: Vec<String>,
    remote_common_names: Vec<String>,
    insecure_plain_tcp: bool,
    time_budget_s: f64,
    end_on_complete: bool,
    out: String,
    restart_backoff_s: f64,
    max_backoff_s: f64,
    max_restarts: u32,
    restart_window_s: f64,
    watchdog_s: f64,
}

/// `[up]`, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct UpSpec {
    /// Name of this host in logs.
    pub host: String,
    /// Services started here, in start order.
    pub services: Vec<String>,
    /// Address this host's services listen on for each other (plain TCP; loopback unless
    /// `insecure_plain_tcp`).
    pub listen_host: String,
    /// Address this host's services dial each other on.
    pub dial_host: String,
    /// Port of the first service; service k listens on `base_port + k`.
    pub base_port: u16,
    /// Address other hosts reach this host's services on (`""`: none), over mutual TLS.
    pub remote_listen_host: String,
    /// Port of the first service on `remote_listen_host`; service k listens on
    /// `remote_base_port + k`.
    pub remote_base_port: u16,
    /// Endpoints of the other hosts' services (`tls/HOST:PORT`).
    pub remote_peers: Vec<String>,
    /// Certificate common names of the other host's peers: the only peers off this host that are
    /// accepted, and only on the keys that host's services publish.
    pub remote_common_names: Vec<String>,
    /// Plain TCP to and from other hosts, no access control (a lab network, a debugging session).
    pub insecure_plain_tcp: bool,
    /// Wall-clock budget, seconds (0: none).
    pub time_budget_s: f64,
    /// End when the exploration is complete (the host that runs the tracker).
    pub end_on_complete: bool,
    /// Result folder.
    pub out: String,
    /// First restart delay, seconds (doubles per crash).
    pub restart_backoff_s: f64,
    /// Longest restart delay, seconds.
    pub max_backoff_s: f64,
    /// Crashes within `restart_window_s` before giving up on a service.
    pub max_restarts: u32,
    /// Window of the crash count, seconds.
    pub restart_window_s: f64,
    /// Wall seconds without progress (the robot moving, a plan answered) before the run is ended
    /// as stalled (0: no watchdog). Only on the host that ends the run (`end_on_complete`).
    pub watchdog_s: f64,
}

/// Index of a service in [`ALL_SERVICES`].
pub fn service_index(name: &str) -> Option<usize> {
    ALL_SERVICES.iter().position(|s| *s == name)
}

impl UpSpec {
    /// Reads and checks `[up]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "up")?;
        if r.services.is_empty() {
            return Err(RuntimeError::config("up.services", "no service to start"));
        }
        for (i, name) in r.services.iter().enumerate() {
            if service_index(name).is_none() {
                return Err(RuntimeError::config(
                    format!("up.services[{i}]"),
                    format!(
                        "unknown service {name:?} (known: {})",
                        ALL_SERVICES.join(", ")
                    ),
                ));
            }
            if r.services[..i].contains(name) {
                return Err(RuntimeError::config(
                    format!("up.services[{i}]"),
                    format!("{name} listed twice"),
                ));
            }
        }
        let bridges = ["sim-bridge", "ros2-bridge"];
        if bridges.iter().all(|b| r.services.iter().any(|s| s == b)) {
            return Err(RuntimeError::config(
                "up.services",
                "sim-bridge and ros2-bridge both listed: a run bridges one robot, simulated or real",
            ));
        }
        if usize::from(r.base_port) + ALL_SERVICES.len() > 65_535 || r.base_port == 0 {
            return Err(RuntimeError::config(
                "up.base_port",
                format!(
                    "{} leaves no room for {} ports",
                    r.base_port,
                    ALL_SERVICES.len()
                ),
            ));
        }
        for (key, h) in [
            ("up.listen_host", &r.listen_host),
            ("up.dial_host", &r.dial_host),
            ("up.remote_listen_host", &r.remote_listen_host),
        ] {
            if key == "up.remote_listen_host" && h.is_empty() {
                continue;
            }
            if h.is_empty() || h.contains('/') || h.contains(' ') {
                return Err(RuntimeError::config(
                    key,
                    format!("{h:?} is not a host address"),
                ));
            }
        }
        for (i, p) in r.remote_peers.iter().enumerate() {
            if !(p.starts_with("tcp/") || p.starts_with("tls/") || p.starts_with("udp/"))
                || !p.contains(':')
            {
                return Err(RuntimeError::config(
                    format!("up.remote_peers[{i}]"),
                    format!("{p:?} is not PROTO/HOST:PORT"),
                ));
            }
        }
        if !r.remote_listen_host.is_empty() {
            let (lo, hi) = (
                r.base_port.min(r.remote_base_port),
                r.base_port.max(r.remote_base_port),
            );
            if usize::from(r.remote_base_port) + ALL_SERVICES.len() > 65_535
                || r.remote_base_port == 0
                || usize::from(hi - lo) < ALL_SERVICES.len()
            {
                return Err(RuntimeError::config(
                    "up.remote_base_port",
                    format!(
                        "{} must leave room for {} ports that do not overlap up.base_port ({})",
                        r.remote_base_port,
                        ALL_SERVICES.len(),
                        r.base_port
                    ),
                ));
            }
        }
        if !(r.time_budget_s >= 0.0 && r.time_budget_s.is_finite()) {
            return Err(RuntimeError::config(
                "up.time_budget_s",
                "must be ≥ 0 (0: no budget)",
            ));
        }
        if !(r.watchdog_s >= 0.0 && r.watchdog_s.is_finite()) {
            return Err(RuntimeError::config(
                "up.watchdog_s",
                format!("{} must be ≥ 0 seconds (0: no watchdog)", r.watchdog_s),
            ));
        }
        Ok(Self {
            host: r.host,
            services: r.services,
            listen_host: r.listen_host,
            dial_host: r.dial_host,
            base_port: r.base_port,
            remote_listen_host: r.remote_listen_host,
            remote_base_port: r.remote_base_port,
            remote_peers: r.remote_peers,
            remote_common_names: r.remote_common_names,
            insecure_plain_tcp: r.insecure_plain_tcp,
            time_budget_s: r.time_budget_s,
            end_on_complete: r.end_on_complete,
            out: r.out,
            restart_backoff_s: positive("up.restart_backoff_s", r.restart_backoff_s)?,
            max_backoff_s: positive("up.max_backoff_s", r.max_backoff_s)?,
            max_restarts: r.max_restarts,
            restart_window_s: positive("up.restart_window_s", r.restart_window_s)?,
            watchdog_s: r.watchdog_s,
        })
    }

    fn port(&self, service: &str) -> u16 {
        self.base_port + service_index(service).unwrap_or(0) as u16
    }

    /// The endpoint `service` listens on for this host's peers.
    pub fn listen_endpoint(&self, service: &str) -> String {
        format!("tcp/{}:{}", self.listen_host, self.port(service))
    }

    /// Protocol of the endpoints between hosts: `tls`, or `tcp` with `insecure_plain_tcp`.
    pub fn remote_protocol(&self) -> &'static str {
        if self.insecure_plain_tcp {
            "tcp"
        } else {
            "tls"
        }
    }

    /// Every endpoint `service` listens on: this host's, then the one for the other host (if
    /// `remote_listen_host` is set).
    pub fn listen_endpoints(&self, service: &str) -> Vec<String> {
        let mut eps = vec![self.listen_endpoint(service)];
        if !self.remote_listen_host.is_empty() {
            let k = service_index(service).unwrap_or(0) as u16;
            eps.push(format!(
                "{}/{}:{}",
                self.remote_protocol(),
                self.remote_listen_host,
                self.remote_base_port + k
            ));
        }
        eps
    }

    /// The endpoints a process on this host dials: every local service but `except`, and the
    /// remote peers.
    pub fn connect_endpoints(&self, except: Option<&str>) -> Vec<String> {
        self.services
            .iter()
            .filter(|s| Some(s.as_str()) != except)
            .map(|s| format!("tcp/{}:{}", self.dial_host, self.port(s)))
            .chain(self.remote_peers.iter().cloned())
            .collect()
    }

    /// Environment overrides for a service's process.
    pub fn env_for(&self, service: &str) -> Vec<(String, String)> {
        vec![
            (
                "VANTAGE_BUS__ZENOH__LISTEN".into(),
                self.listen_endpoints(service).join(","),
            ),
            (
                "VANTAGE_BUS__ZENOH__CONNECT".into(),
                self.connect_endpoints(Some(service)).join(","),
            ),
        ]
    }
}

/// Settings for a bus client on this host that is not a service (`vantage up`'s monitor,
/// `vantage-ctl`): it listens nowhere and dials every local service and the remote peers.
pub fn client_settings(deploy: &std::path::Path) -> Result<(Settings, UpSpec), RuntimeError> {
    let base = crate::settings::load(Some(deploy))?;
    let spec = UpSpec::from_settings(&base)?;
    let list = spec
        .connect_endpoints(None)
        .iter()
        .map(|e| format!("{e:?}"))
        .collect::<Vec<_>>()
        .join(", ");
    let s = Settings::builder()
        .defaults_toml(crate::settings::RUNTIME_DEFAULTS_TOML)
        .file(deploy)
        .toml(&format!("[bus.zenoh]\nlisten = []\nconnect = [{list}]\n"))
        .env_vars(
            std::env::vars()
                .filter(|(k, _)| {
                    // Its own endpoints replace a service's; TLS files and the rest still apply.
                    k.starts_with("VANTAGE_")
                        && k != "VANTAGE_BUS__ZENOH__LISTEN"
                        && k != "VANTAGE_BUS__ZENOH__CONNECT"
                })
                .collect(),
        )
        .build()?;
    Ok((s, spec))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_service_gets_its_port_and_dials_the_others() {
        let s = crate::settings::from_toml(
            "[up]\nservices = [\"mapper\", \"gain\"]\nremote_peers = [\"tcp/10.0.0.2:7450\"]\ninsecure_plain_tcp = true\n",
        )
        .expect("settings");
        let spec = UpSpec::from_settings(&s).expect("spec");
        assert_eq!(spec.listen_endpoint("gain"), "tcp/127.0.0.1:7454");
        assert_eq!(
            spec.connect_endpoints(Some("gain")),
            vec!["tcp/127.0.0.1:7451", "tcp/10.0.0.2:7450"]
        );
        let bad = crate::settings::from_toml("[up]\nservices = [\"mapper\", \"planner\"]\n")
            .expect("settings");
        let e = UpSpec::from_settings(&bad).unwrap_err().to_string();
        assert!(e.contains("up.services[1]"), "{e}");
        let both = crate::settings::from_toml(
            "[up]\nservices = [\"sim-bridge\", \"mapper\", \"ros2-bridge\"]\n",
        )
        .expect("settings");
        let e = UpSpec::from_settings(&both).unwrap_err().to_string();
        assert!(e.contains("up.services") && e.contains("both"), "{e}");
        // The ROS 2 bridge has its port after the seven of the pipeline.
        let ros = crate::settings::from_toml("[up]\nservices = [\"ros2-bridge\", \"mapper\"]\n")
            .expect("settings");
        let spec = UpSpec::from_settings(&ros).expect("spec");
        assert_eq!(spec.listen_endpoint("ros2-bridge"), "tcp/127.0.0.1:7457");
    }
}
