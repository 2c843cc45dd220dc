//! Layered settings (built-in defaults → deploy TOML file → `VANTAGE_…` environment) and the
//! validated [`BusConfig`].
//!
//! Environment variables name keys with `__` between levels after the `VANTAGE_` prefix:
//! `VANTAGE_BUS__ROBOT_ID=tb3_2`, `VANTAGE_BUS__TOPICS__SCAN=zenoh`,
//! `VANTAGE_BUS__ZENOH__CONNECT=tcp/192.0.2.1:7447,tcp/192.0.2.2:7447` (lists are comma separated).
//! Every error names the key it is about.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Deserialize;
use vantage_msgs::topics::ALL_TOPIC_NAMES;
use vantage_msgs::validate_robot_id;

/// The built-in defaults of the `[bus]` section; a deploy file overrides any of them.
pub const BUS_DEFAULTS_TOML: &str = r#"
[bus]
robot_id = "robot"
default_transport = "zenoh"
queue_capacity = 64
health_period_s = 1.0
stop_grace_s = 2.0

[bus.topics]

[bus.zenoh]
listen = []
connect = []
multicast_scouting = false
gossip_scouting = false
lease_s = 10.0
compression = true

[bus.iceoryx2]
domain = "vantage"
wake = "event"
buffer_size = 8
max_publishers = 4
max_subscribers = 16
max_nodes = 32
initial_slice_len = 4096
"#;

/// Environment prefix of every override.
pub const ENV_PREFIX: &str = "VANTAGE";

/// Keys whose environment value is a comma-separated list.
const ENV_LIST_KEYS: &[&str] = &[
    "bus.zenoh.listen",
    "bus.zenoh.connect",
    "ros2_bridge.connect",
    "ros2_bridge.listen",
    "tracker.home",
];

/// A settings or validation error; each names its key (or file).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A layer could not be read or parsed, or a value has the wrong type (the config crate's
    /// message names the key or the file).
    #[error("settings: {0}")]
    Load(#[from] config::ConfigError),
    /// A value has the right type but is not allowed.
    #[error("settings key `{key}`: {reason}")]
    Invalid {
        /// Full key, e.g. `bus.zenoh.listen[1]`.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

impl ConfigError {
    fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Which transport carries a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TransportKind {
    /// Zenoh: any host, bincode bytes.
    Zenoh,
    /// iceoryx2 shared memory: same host (same iceoryx2 domain) only.
    Iceoryx2,
    /// In-process hub: unit tests of services.
    Memory,
}

impl TransportKind {
    /// Parses `zenoh`, `iceoryx2` or `memory`; `key` names the setting in the error.
    pub fn parse(key: &str, s: &str) -> Result<Self, ConfigError> {
        match s {
            "zenoh" => Ok(Self::Zenoh),
            "iceoryx2" => Ok(Self::Iceoryx2),
            "memory" => Ok(Self::Memory),
            other => Err(ConfigError::invalid(
                key,
                format!(
                    "unknown transport {other:?} (expected \"zenoh\", \"iceoryx2\" or \"memory\")"
                ),
            )),
        }
    }

    /// The name used in config files.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Zenoh => "zenoh",
            Self::Iceoryx2 => "iceoryx2",
            Self::Memory => "memory",
        }
    }
}

impl std::fmt::Display for TransportKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How an iceoryx2 subscriber learns of new samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IoxWake {
    /// Block on an iceoryx2 event the publisher signals (no CPU while idle).
    Event,
    /// Busy-poll: lowest latency, one core per subscriber. For benchmarks, not 2-core robots.
    Spin,
}

/// TLS files for Zenoh `tls/` endpoints (paths on this host, PEM).
#[derive(Debug, Clone, Default, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsSettings {
    /// CA certificate that signs the peers' certificates.
    pub root_ca_certificate: Option<PathBuf>,
    /// This host's certificate for listening.
    pub listen_certificate: Option<PathBuf>,
    /// Private key of `listen_certificate`.
    pub listen_private_key: Option<PathBuf>,
    /// This host's certificate for connecting (mutual TLS).
    pub connect_certificate: Option<PathBuf>,
    /// Private key of `connect_certificate`.
    pub connect_private_key: Option<PathBuf>,
    /// Require client certificates.
    #[serde(default)]
    pub enable_mtls: bool,
}

/// `[bus.zenoh]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohSettings {
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447`.
    pub listen: Vec<String>,
    /// Endpoints of peers to connect to (retried until they come up).
    pub connect: Vec<String>,
    /// UDP multicast scouting (off: peers are found only through `connect`).
    pub multicast_scouting: bool,
    /// Gossip scouting over established links (off unless a deploy turns it on).
    pub gossip_scouting: bool,
    /// A link silent this long (seconds) is declared dead and re-dialled (Zenoh's
    /// `transport/link/tx/lease`; keep-alives go out four times per lease).
    pub lease_s: f64,
    /// LZ4 compression of every batch on the session's unicast links (Zenoh's
    /// `transport/unicast/compression`), used on a link when both ends ask for it, so a peer
    /// without it (an rmw_zenoh router as shipped) still connects, uncompressed. A whole map is
    /// long runs of one value: a 1000² map mostly unknown, 1.0 MB → 42 KB on the robot→laptop
    /// link (24×, `zenoh_compression_cuts_a_whole_maps_bytes_on_the_link`; docs/performance.md).
    /// It applies to every unicast link of the session, loopback ones too: LZ4 costs little next
    /// to a link, and topics on one host go over iceoryx2 where the deploy file says so.
    pub compression: bool,
    /// TLS files, needed for `tls/` endpoints.
    #[serde(default)]
    pub tls: Option<TlsSettings>,
    /// Zenoh access control of this process's session. Never read from a file: the runtime
    /// derives it from the deploy file's `[up]` section (`vantage_runtime::deploy`), so the rules
    /// follow which service publishes what.
    #[serde(skip)]
    pub access: Option<AccessPolicy>,
}

/// Who may do what on a Zenoh session of a host that other hosts can reach (mapped onto Zenoh's
/// `access_control`, default deny): peers on `local_interfaces` (this host's own services, over
/// loopback) may do everything; peers whose TLS certificate names one of `remote_common_names`
/// may subscribe to, query and receive anything under `key_space`, but put only on
/// `remote_put_keys` and declare liveliness only on `remote_token_keys`; anybody else nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AccessPolicy {
    /// Network interfaces of this host's own peers, e.g. `lo`.
    pub local_interfaces: Vec<String>,
    /// Certificate common names (CN) of the other host's peers.
    pub remote_common_names: Vec<String>,
    /// Everything the hosts share, e.g. `vantage/tb3/**`.
    pub key_space: String,
    /// Keys the other host may put on (the topics its services publish).
    pub remote_put_keys: Vec<String>,
    /// Keys the other host may declare liveliness tokens on (its services' tokens).
    pub remote_token_keys: Vec<String>,
}

/// `[bus.iceoryx2]` (raw form, validated into [`IoxSettings`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIox {
    domain: String,
    wake: String,
    buffer_size: usize,
    max_publishers: usize,
    max_subscribers: usize,
    max_nodes: usize,
    initial_slice_len: usize,
}

/// `[bus.iceoryx2]`, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IoxSettings {
    /// Domain of this simulated host: every iceoryx2 file is prefixed `<domain>_`, so two hosts
    /// sharing `/dev/shm` (network namespaces) never see each other's services.
    pub domain: String,
    /// How subscribers wait.
    pub wake: IoxWake,
    /// Samples buffered per subscriber (oldest overwritten when full).
    pub buffer_size: usize,
    /// Publishers per topic.
    pub max_publishers: usize,
    /// Subscribers per topic.
    pub max_subscribers: usize,
    /// Processes per topic.
    pub max_nodes: usize,
    /// First slice size for codec-byte topics, bytes (grows by powers of two).
    pub initial_slice_len: usize,
}

/// `[bus]` as written (before validation).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBus {
    robot_id: String,
    default_transport: String,
    queue_capacity: usize,
    health_period_s: f64,
    stop_grace_s: f64,
    topics: BTreeMap<String, String>,
    zenoh: ZenohSettings,
    iceoryx2: RawIox,
}

/// The validated `[bus]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct BusConfig {
    /// This robot's id: the `<robot>` in every key.
    pub robot_id: String,
    /// Transport of topics not named in `topics`.
    pub default_transport: TransportKind,
    /// Transport per topic name.
    pub topics: BTreeMap<String, TransportKind>,
    /// Capacity of every subscriber's queue (messages beyond it are dropped and counted).
    pub queue_capacity: usize,
    /// Heartbeat period of services, seconds.
    pub health_period_s: f64,
    /// How long a service may take to stop after the shutdown signal, seconds.
    pub stop_grace_s: f64,
    /// Zenoh settings.
    pub zenoh: ZenohSettings,
    /// iceoryx2 settings.
    pub iceoryx2: IoxSettings,
}

impl BusConfig {
    /// The built-in defaults with `robot_id` and every topic on `transport`, ignoring the
    /// environment (handy in tests).
    pub fn with_defaults(robot_id: &str, transport: TransportKind) -> Result<Self, ConfigError> {
        Settings::builder()
            .toml(&format!(
                "[bus]\nrobot_id = {robot_id:?}\ndefault_transport = {:?}\n",
                transport.as_str()
            ))
            .without_env()
            .build()?
            .bus()
    }

    /// Transport that carries `topic`.
    pub fn transport_for(&self, topic: &str) -> TransportKind {
        self.topics
            .get(topic)
            .copied()
            .unwrap_or(self.default_transport)
    }

    /// Whether any topic (named or by default) uses `kind`.
    pub fn uses(&self, kind: TransportKind) -> bool {
        self.default_transport == kind || self.topics.values().any(|k| *k == kind)
    }

    fn from_raw(raw: RawBus) -> Result<Self, ConfigError> {
        validate_robot_id(&raw.robot_id)
            .map_err(|e| ConfigError::invalid("bus.robot_id", e.reason))?;
        let default_transport =
            TransportKind::parse("bus.default_transport", &raw.default_transport)?;
        let mut topics = BTreeMap::new();
        for (name, t) in &raw.topics {
            let key = format!("bus.topics.{name}");
            if !ALL_TOPIC_NAMES.contains(&name.as_str()) {
                return Err(ConfigError::invalid(
                    key,
                    format!("unknown topic (known: {})", ALL_TOPIC_NAMES.join(", ")),
                ));
            }
            topics.insert(name.clone(), TransportKind::parse(&key, t)?);
        }
        if !(1..=65_536).contains(&raw.queue_capacity) {
            return Err(ConfigError::invalid(
                "bus.queue_capacity",
                format!("{} not in 1..=65536", raw.queue_capacity),
            ));
        }
        if !(0.1..=3600.0).contains(&raw.zenoh.lease_s) {
            return Err(ConfigError::invalid(
                "bus.zenoh.lease_s",
                format!("{} s not in 0.1..=3600", raw.zenoh.lease_s),
            ));
        }
        for (key, v) in [
            ("bus.health_period_s", raw.health_period_s),
            ("bus.stop_grace_s", raw.stop_grace_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::invalid(
                    key,
                    format!("{v} is not a positive number of seconds"),
                ));
            }
        }
        for (list, eps) in [
            ("listen", &raw.zenoh.listen),
            ("connect", &raw.zenoh.connect),
        ] {
            for (i, ep) in eps.iter().enumerate() {
                check_endpoint(ep, raw.zenoh.tls.is_some())
                    .map_err(|r| ConfigError::invalid(format!("bus.zenoh.{list}[{i}]"), r))?;
            }
        }
        if let Some(tls) = &raw.zenoh.tls {
            check_tls_files(tls)?;
        }
        let iox = validate_iox(raw.iceoryx2)?;
        let cfg = Self {
            robot_id: raw.robot_id,
            default_transport,
            topics,
            queue_capacity: raw.queue_capacity,
            health_period_s: raw.health_period_s,
            stop_grace_s: raw.stop_grace_s,
            zenoh: raw.zenoh,
            iceoryx2: iox,
        };
        let z = &cfg.zenoh;
        if cfg.uses(TransportKind::Zenoh)
            && z.listen.is_empty()
            && z.connect.is_empty()
            && !z.multicast_scouting
        {
            return Err(ConfigError::invalid(
                "bus.zenoh",
                "topics use zenoh but there is no listen or connect endpoint and multicast scouting is off: no peer can be reached",
            ));
        }
        Ok(cfg)
    }
}

fn validate_iox(raw: RawIox) -> Result<IoxSettings, ConfigError> {
    let ok = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    if raw.domain.is_empty() || raw.domain.len() > 32 || !raw.domain.chars().all(ok) {
        return Err(ConfigError::invalid(
            "bus.iceoryx2.domain",
            format!("{:?} is not 1..=32 of A-Z a-z 0-9 _ -", raw.domain),
        ));
    }
    let wake = match raw.wake.as_str() {
        "event" => IoxWake::Event,
        "spin" => IoxWake::Spin,
        other => {
            return Err(ConfigError::invalid(
                "bus.iceoryx2.wake",
                format!("{other:?} is neither \"event\" nor \"spin\""),
            ))
        }
    };
    for (key, v, max) in [
        ("bus.iceoryx2.buffer_size", raw.buffer_size, 1024),
        ("bus.iceoryx2.max_publishers", raw.max_publishers, 256),
        ("bus.iceoryx2.max_subscribers", raw.max_subscribers, 256),
        ("bus.iceoryx2.max_nodes", raw.max_nodes, 1024),
        (
            "bus.iceoryx2.initial_slice_len",
            raw.initial_slice_len,
            64 << 20,
        ),
    ] {
        if !(1..=max).contains(&v) {
            return Err(ConfigError::invalid(key, format!("{v} not in 1..={max}")));
        }
    }
    Ok(IoxSettings {
        domain: raw.domain,
        wake,
        buffer_size: raw.buffer_size,
        max_publishers: raw.max_publishers,
        max_subscribers: raw.max_subscribers,
        max_nodes: raw.max_nodes,
        initial_slice_len: raw.initial_slice_len,
    })
}

/// Every file named in `[bus.zenoh.tls]` must be readable now: a missing certificate is reported
/// with its key at start-up, not as a failed handshake later.
fn check_tls_files(tls: &TlsSettings) -> Result<(), ConfigError> {
    for (key, path) in [
        ("root_ca_certificate", &tls.root_ca_certificate),
        ("listen_certificate", &tls.listen_certificate),
        ("listen_private_key", &tls.listen_private_key),
        ("connect_certificate", &tls.connect_certificate),
        ("connect_private_key", &tls.connect_private_key),
    ] {
        if let Some(p) = path {
            std::fs::File::open(p).map_err(|e| {
                ConfigError::invalid(
                    format!("bus.zenoh.tls.{key}"),
                    format!("{}: {e}", p.display()),
                )
            })?;
        }
    }
    Ok(())
}

/// `tcp/HOST:PORT`, `udp/HOST:PORT` or `tls/HOST:PORT` (tls only with `[bus.zenoh.tls]`).
fn check_endpoint(ep: &str, have_tls: bool) -> Result<(), String> {
    let (proto, addr) = ep
        .split_once('/')
        .ok_or_else(|| format!("{ep:?} is not PROTO/HOST:PORT"))?;
    match proto {
        "tcp" | "udp" => {}
        "tls" if have_tls => {}
        "tls" => {
            return Err(format!(
                "{ep:?} is a tls endpoint but [bus.zenoh.tls] is not set"
            ))
        }
        other => return Err(format!("{ep:?}: protocol {other:?} is not tcp, udp or tls")),
    }
    let addr = addr.split_once('#').map_or(addr, |(a, _)| a);
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| format!("{ep:?} has no :PORT"))?;
    if host.is_empty() || host.contains('/') {
        return Err(format!("{ep:?} has no host"));
    }
    if host.starts_with('[') != host.ends_with(']') {
        return Err(format!("{ep:?}: unbalanced brackets around an IPv6 host"));
    }
    port.parse::<u16>()
        .map_err(|_| format!("{ep:?}: port {port:?} is not 0..=65535"))?;
    zenoh::config::EndPoint::try_from(ep.to_string()).map_err(|e| format!("{ep:?}: {e}"))?;
    Ok(())
}

/// Builds [`Settings`] from layers; later layers override earlier ones.
#[derive(Debug, Default)]
pub struct SettingsBuilder {
    defaults: Vec<String>,
    layers: Vec<Layer>,
    env: Option<HashMap<String, String>>,
    skip_env: bool,
}

#[derive(Debug)]
enum Layer {
    File(PathBuf),
    Toml(String),
}

impl SettingsBuilder {
    /// Adds service defaults (TOML) after the bus defaults; a service calls this for its own section.
    pub fn defaults_toml(mut self, toml: &str) -> Self {
        self.defaults.push(toml.to_string());
        self
    }

    /// Adds a deploy file (required: a missing file is an error naming it).
    pub fn file(mut self, path: impl AsRef<Path>) -> Self {
        self.layers.push(Layer::File(path.as_ref().to_path_buf()));
        self
    }

    /// Adds a TOML string layer (tests, `--set` style overrides).
    pub fn toml(mut self, toml: &str) -> Self {
        self.layers.push(Layer::Toml(toml.to_string()));
        self
    }

    /// Reads `VANTAGE_…` overrides from this map instead of the process environment (tests).
    pub fn env_vars(mut self, vars: HashMap<String, String>) -> Self {
        self.env = Some(vars);
        self
    }

    /// Ignores the environment.
    pub fn without_env(mut self) -> Self {
        self.skip_env = true;
        self
    }

    /// Merges the layers: bus defaults → service defaults → files / TOML → environment.
    pub fn build(self) -> Result<Settings, ConfigError> {
        use config::{File, FileFormat};
        let mut b = config::Config::builder()
            .add_source(File::from_str(BUS_DEFAULTS_TOML, FileFormat::Toml));
        for d in &self.defaults {
            b = b.add_source(File::from_str(d, FileFormat::Toml));
        }
        for layer in &self.layers {
            b = match layer {
                Layer::File(p) => b.add_source(
                    File::from(p.as_path())
                        .format(FileFormat::Toml)
                        .required(true),
                ),
                Layer::Toml(s) => b.add_source(File::from_str(s, FileFormat::Toml)),
            };
        }
        if !self.skip_env {
            let mut env = config::Environment::with_prefix(ENV_PREFIX)
                .prefix_separator("_")
                .separator("__")
                .list_separator(",")
                .try_parsing(true);
            for k in ENV_LIST_KEYS {
                env = env.with_list_parse_key(k);
            }
            if let Some(vars) = self.env {
                env = env.source(Some(vars.into_iter().collect()));
            }
            b = b.add_source(env);
        }
        Ok(Settings { inner: b.build()? })
    }
}

/// Merged settings of one process.
#[derive(Debug, Clone)]
pub struct Settings {
    inner: config::Config,
}

impl Settings {
    /// A builder starting from the bus defaults.
    pub fn builder() -> SettingsBuilder {
        SettingsBuilder::default()
    }

    /// Defaults → `deploy_file` (if any) → process environment.
    pub fn load(deploy_file: Option<&Path>) -> Result<Self, ConfigError> {
        let b = Self::builder();
        match deploy_file {
            Some(p) => b.file(p),
            None => b,
        }
        .build()
    }

    /// The validated `[bus]` section.
    pub fn bus(&self) -> Result<BusConfig, ConfigError> {
        BusConfig::from_raw(self.section::<RawBus>("bus")?)
    }

    /// Any other section, e.g. a service's own `[mapper]` table; errors name the full key
    /// (`mapper.snapshot_period_s: invalid type ...`).
    pub fn section<T: DeserializeOwned>(&self, key: &str) -> Result<T, ConfigError> {
        // Through a JSON value so serde_path_to_error can say which field failed; the config
        // crate alone only names the section.
        let value: serde_json::Value = self.inner.get(key)?;
        serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let key = if path == "." {
                key.to_string()
            } else {
                format!("{key}.{path}")
            };
            ConfigError::invalid(key, e.into_inner().to_string())
        })
    }
}
