//! rmw_zenoh's wire conventions (ros2/rmw_zenoh, the zenoh 1.x releases for Jazzy and Kilted:
//! `liveliness_utils.cpp`, `attachment_helpers.cpp`, `qos.cpp`), and the plain keys of
//! `zenoh-bridge-ros2dds` (Humble robots).
//!
//! * Data key: `<domain>/<topic without leading/trailing '/'>/<pkg>::msg::dds_::<Type>_/RIHS01_<hex>`
//!   ([`KeyMode::data_key`]). A subscriber declares exactly that key, so another type or hash never
//!   matches.
//! * Attachment ([`Attachment`]): 33 bytes on every sample — sequence number (i64 LE, from 1),
//!   source time (ns since the Unix epoch, i64 LE), the LEB128 length 16, the 16-byte GID.
//!   rmw_zenoh drops a sample without it.
//! * Liveliness ([`LivelinessToken`]): `@ros2_lv/<domain>/<zid>/<nid>/<eid>/<NN|MP|MS>/<enclave>/
//!   <namespace>/<node>[/<topic>/<type>/<hash>/<qos>]`, every '/' inside a field written '%'; the
//!   graph (`ros2 node list`, `ros2 topic list`, `ros2 topic info -v`) is built from these.
//! * QoS ([`Qos::keyexpr`]): `rel:dur:hist,depth:deadline:lifespan:liveliness`, each value an rmw
//!   enum number, empty where it equals rmw_zenoh's default (reliable, volatile, keep last 42,
//!   infinite durations, automatic liveliness).

use std::fmt;

use crate::typehash::TypeHash;

/// How ROS 2 topics map to Zenoh keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeyMode {
    /// rmw_zenoh (Jazzy, Kilted): domain, topic, type and hash in the key; attachment on every
    /// sample; liveliness tokens for the graph.
    RmwZenoh {
        /// `ROS_DOMAIN_ID`, 0–232 (REP-less, but what DDS and rmw_zenoh accept).
        domain_id: u32,
    },
    /// zenoh-bridge-ros2dds (Humble on DDS): the topic without its leading '/', after an optional
    /// namespace prefix; no attachment, no tokens.
    Ros2Dds {
        /// The bridge's `namespace` setting without slashes at either end (empty: none).
        namespace: String,
    },
}

/// A name that is not a valid ROS 2 name here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} `{name}`: {why}")]
pub struct NameError {
    /// Which name (topic, node, namespace).
    pub what: &'static str,
    /// The name.
    pub name: String,
    /// What is wrong.
    pub why: &'static str,
}

/// Checks a ROS 2 topic or namespace name (rcl's rules, without `~` and substitutions): tokens of
/// `[A-Za-z0-9_]` separated by single '/', not starting with a digit, no trailing '/' (except the
/// root `/`).
pub fn check_name(what: &'static str, name: &str) -> Result<(), NameError> {
    let err = |why| {
        Err(NameError {
            what,
            name: name.to_owned(),
            why,
        })
    };
    if name.is_empty() {
        return err("empty");
    }
    if name == "/" {
        return Ok(());
    }
    if name.ends_with('/') {
        return err("ends with '/'");
    }
    let body = name.strip_prefix('/').unwrap_or(name);
    for token in body.split('/') {
        if token.is_empty() {
            return err("has an empty token ('//')");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return err("a token starts with a digit");
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return err("only letters, digits, '_' and '/' are allowed");
        }
    }
    Ok(())
}

/// The fully qualified name of `topic` in `namespace` (`scan` in `/tb3` → `/tb3/scan`; an
/// absolute `/scan` stays), checked.
pub fn qualified_topic(namespace: &str, topic: &str) -> Result<String, NameError> {
    check_name("namespace", namespace)?;
    check_name("topic", topic)?;
    if topic.starts_with('/') {
        return Ok(topic.to_owned());
    }
    if !namespace.starts_with('/') {
        return Err(NameError {
            what: "namespace",
            name: namespace.to_owned(),
            why: "must be absolute (start with '/')",
        });
    }
    Ok(if namespace == "/" {
        format!("/{topic}")
    } else {
        format!("{namespace}/{topic}")
    })
}

/// `sensor_msgs/msg/LaserScan` → `sensor_msgs::msg::dds_::LaserScan_` (the DDS name rmw
/// implementations put on the wire).
pub fn dds_type_name(type_name: &str) -> String {
    match type_name.rsplit_once('/') {
        Some((ns, ty)) => format!("{}::dds_::{ty}_", ns.replace('/', "::")),
        None => format!("{type_name}_"),
    }
}

/// Every '/' as '%' (rmw_zenoh's `mangle_name`).
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

impl KeyMode {
    /// The Zenoh key of `topic` (fully qualified, e.g. `/scan`) carrying `type_name` with `hash`.
    pub fn data_key(&self, topic: &str, type_name: &str, hash: &TypeHash) -> String {
        let bare = topic.trim_matches('/');
        match self {
            Self::RmwZenoh { domain_id } => {
                format!("{domain_id}/{bare}/{}/{hash}", dds_type_name(type_name))
            }
            Self::Ros2Dds { namespace } if namespace.is_empty() => bare.to_owned(),
            Self::Ros2Dds { namespace } => format!("{namespace}/{bare}"),
        }
    }

    /// Whether samples carry the rmw_zenoh attachment and the graph needs tokens.
    pub fn is_rmw_zenoh(&self) -> bool {
        matches!(self, Self::RmwZenoh { .. })
    }
}

/// The attachment rmw_zenoh puts on (and requires of) every published sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// Per-publisher sequence number, from 1.
    pub sequence: i64,
    /// Publication time, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Length of an encoded [`Attachment`].
pub const ATTACHMENT_LEN: usize = 33;

/// Why an attachment is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// Fewer than 33 bytes.
    #[error("attachment of {0} bytes: rmw_zenoh's is {ATTACHMENT_LEN}")]
    Short(usize),
    /// The GID's length byte is not 16.
    #[error("attachment GID length {0}: rmw_zenoh's is 16")]
    GidLength(u8),
}

impl Attachment {
    /// The 33 bytes (zenoh-ext serialisation of `(i64, i64, [u8; 16])`).
    pub fn encode(&self) -> [u8; ATTACHMENT_LEN] {
        let mut out = [0u8; ATTACHMENT_LEN];
        out[..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        out[16] = 16;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// Reads an attachment; bytes after the 33 are ignored, as rmw_zenoh ignores them.
    pub fn decode(bytes: &[u8]) -> Result<Self, AttachmentError> {
        if bytes.len() < ATTACHMENT_LEN {
            return Err(AttachmentError::Short(bytes.len()));
        }
        if bytes[16] != 16 {
            return Err(AttachmentError::GidLength(bytes[16]));
        }
        let i64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[at..at + 8]);
            i64::from_le_bytes(b)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..ATTACHMENT_LEN]);
        Ok(Self {
            sequence: i64_at(0),
            source_timestamp_ns: i64_at(8),
            gid,
        })
    }
}

/// The GID rmw_zenoh gives the entity of a liveliness key: XXH3-128 of the key, low word first,
/// little endian.
pub fn gid_of(liveliness_key: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(liveliness_key.as_bytes()).to_le_bytes()
}

/// DDS reliability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Retransmit until delivered (rmw 1).
    Reliable,
    /// Drop when late (rmw 2): sensor data.
    BestEffort,
}

/// DDS durability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Late joiners get the last `depth` samples (rmw 1): `/map`.
    TransientLocal,
    /// Only live samples (rmw 2).
    Volatile,
}

/// The QoS of a topic endpoint (history keep-last; deadline, lifespan and liveliness default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// Keep-last depth (≥ 1).
    pub depth: u32,
}

/// rmw_zenoh's default depth (0 and "system default" become this).
const DEFAULT_DEPTH: u32 = 42;

impl Qos {
    /// `rclcpp::SensorDataQoS`: best effort, volatile, keep last 5 (what turtlebot3's LDS
    /// driver publishes `/scan` with).
    pub const SENSOR_DATA: Self = Self {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        depth: 5,
    };
    /// Reliable, volatile, keep last 10 (rclcpp's default profile).
    pub const DEFAULT: Self = Self {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        depth: 10,
    };
    /// A latched map: reliable, transient local, keep last 1 (map_server, slam_toolbox).
    pub const MAP: Self = Self {
        reliability: Reliability::Reliable,
        durability: Durability::TransientLocal,
        depth: 1,
    };

    /// The QoS field of a liveliness token.
    pub fn keyexpr(&self) -> String {
        let rel = match self.reliability {
            Reliability::Reliable => "",
            Reliability::BestEffort => "2",
        };
        let dur = match self.durability {
            Durability::Volatile => "",
            Durability::TransientLocal => "1",
        };
        let depth = match self.depth {
            0 | DEFAULT_DEPTH => String::new(),
            d => d.to_string(),
        };
        format!("{rel}:{dur}:,{depth}:,:,:,,")
    }
}

/// The kind of a graph entity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// A node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

impl EntityKind {
    fn code(self) -> &'static str {
        match self {
            Self::Node => "NN",
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// The node a set of tokens belongs to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The Zenoh session id as `ZenohId`'s `Display` writes it (lowercase hex).
    pub zid: String,
    /// The node's id within the session.
    pub node_id: u32,
    /// The node's namespace (`/` for none).
    pub namespace: String,
    /// The node's name.
    pub name: String,
}

/// A liveliness token's key expression.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LivelinessToken(pub String);

impl fmt::Display for LivelinessToken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The admin space of rmw_zenoh's graph.
pub const ADMIN_SPACE: &str = "@ros2_lv";

impl NodeIdentity {
    fn prefix(&self, entity_id: u32, kind: EntityKind) -> String {
        // The enclave is rcl's default, `/`.
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity_id}/{}/%/{}/{}",
            self.domain_id,
            self.zid,
            self.node_id,
            kind.code(),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }

    /// The node's own token (`NN`, entity id = node id).
    pub fn node_token(&self) -> LivelinessToken {
        LivelinessToken(self.prefix(self.node_id, EntityKind::Node))
    }

    /// The token of a publisher or subscription `entity_id` on `topic` (fully qualified).
    pub fn endpoint_token(
        &self,
        kind: EntityKind,
        entity_id: u32,
        topic: &str,
        type_name: &str,
        hash: &TypeHash,
        qos: &Qos,
    ) -> LivelinessToken {
        LivelinessToken(format!(
            "{}/{}/{}/{hash}/{}",
            self.prefix(entity_id, kind),
            mangle(topic),
            mangle(&dds_type_name(type_name)),
            qos.keyexpr()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::type_hash;

    fn scan_hash() -> TypeHash {
        type_hash("sensor_msgs/msg/LaserScan").unwrap()
    }

    #[test]
    fn data_keys_follow_rmw_zenoh_and_the_ros2dds_bridge() {
        let rmw = KeyMode::RmwZenoh { domain_id: 0 };
        assert_eq!(
            rmw.data_key("/scan", "sensor_msgs/msg/LaserScan", &scan_hash()),
            "0/scan/sensor_msgs::msg::dds_::LaserScan_/\
             RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
        );
        let key = KeyMode::RmwZenoh { domain_id: 30 }.data_key(
            "/tb3/cmd_vel",
            "geometry_msgs/msg/TwistStamped",
            &type_hash("geometry_msgs/msg/TwistStamped").unwrap(),
        );
        assert!(
            key.starts_with("30/tb3/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_5f0f"),
            "{key}"
        );
        let dds = KeyMode::Ros2Dds {
            namespace: String::new(),
        };
        assert_eq!(
            dds.data_key("/scan", "sensor_msgs/msg/LaserScan", &scan_hash()),
            "scan"
        );
        let dds = KeyMode::Ros2Dds {
            namespace: "bot1".into(),
        };
        assert_eq!(
            dds.data_key("/scan", "sensor_msgs/msg/LaserScan", &scan_hash()),
            "bot1/scan"
        );
        assert!(!dds.is_rmw_zenoh());
    }

    #[test]
    fn tokens_mangle_slashes_and_write_default_qos_as_empty() {
        let node = NodeIdentity {
            domain_id: 0,
            zid: "22363ddafe5dc19901b95b42cce0393b".into(),
            node_id: 0,
            namespace: "/".into(),
            name: "vantage_bridge".into(),
        };
        assert_eq!(
            node.node_token().0,
            "@ros2_lv/0/22363ddafe5dc19901b95b42cce0393b/0/0/NN/%/%/vantage_bridge"
        );
        let t = node.endpoint_token(
            EntityKind::Publisher,
            3,
            "/scan",
            "sensor_msgs/msg/LaserScan",
            &scan_hash(),
            &Qos::SENSOR_DATA,
        );
        assert_eq!(
            t.0,
            "@ros2_lv/0/22363ddafe5dc19901b95b42cce0393b/0/3/MP/%/%/vantage_bridge/%scan/\
             sensor_msgs::msg::dds_::LaserScan_/\
             RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828/2::,5:,:,:,,"
        );
        assert_eq!(Qos::MAP.keyexpr(), ":1:,1:,:,:,,");
        assert_eq!(Qos::DEFAULT.keyexpr(), "::,10:,:,:,,");
        assert_eq!(
            Qos {
                depth: 42,
                ..Qos::DEFAULT
            }
            .keyexpr(),
            "::,:,:,:,,"
        );
        let ns = NodeIdentity {
            namespace: "/a/b".into(),
            ..node
        };
        assert!(ns.node_token().0.ends_with("/NN/%/%a%b/vantage_bridge"));
    }

    #[test]
    fn the_attachment_is_33_bytes_and_reads_back() {
        let a = Attachment {
            sequence: 1,
            source_timestamp_ns: 1_700_000_000_123_456_789,
            gid: [7; 16],
        };
        let bytes = a.encode();
        assert_eq!(bytes.len(), 33);
        assert_eq!(&bytes[..8], &[1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(bytes[16], 0x10);
        assert_eq!(Attachment::decode(&bytes), Ok(a));
        assert_eq!(
            Attachment::decode(&bytes[..32]),
            Err(AttachmentError::Short(32))
        );
        let mut bad = bytes;
        bad[16] = 15;
        assert_eq!(
            Attachment::decode(&bad),
            Err(AttachmentError::GidLength(15))
        );
        let mut longer = bytes.to_vec();
        longer.push(0);
        assert_eq!(Attachment::decode(&longer), Ok(a));
    }

    #[test]
    fn gids_are_xxh3_of_the_token_and_differ_per_entity() {
        // XXH3-128 of the empty input (the reference test vector), low word first.
        let empty = xxhash_rust::xxh3::xxh3_128(b"");
        assert_eq!(empty, 0x99aa06d3014798d86001c324468d497f);
        assert_eq!(gid_of("")[..8], 0x6001c324468d497fu64.to_le_bytes());
        assert_ne!(gid_of("@ros2_lv/0/a/0/1/MP"), gid_of("@ros2_lv/0/a/0/2/MP"));
    }

    #[test]
    fn names_are_checked_and_qualified() {
        assert_eq!(qualified_topic("/", "scan").unwrap(), "/scan");
        assert_eq!(qualified_topic("/tb3", "scan").unwrap(), "/tb3/scan");
        assert_eq!(qualified_topic("/tb3", "/odom").unwrap(), "/odom");
        for bad in ["", "scan/", "/a//b", "/9lives", "/a b", "/a-b", "/é"] {
            assert!(check_name("topic", bad).is_err(), "{bad}");
        }
        assert!(qualified_topic("tb3", "scan").is_err());
        assert_eq!(
            dds_type_name("nav_msgs/msg/OccupancyGrid"),
            "nav_msgs::msg::dds_::OccupancyGrid_"
        );
    }
}
