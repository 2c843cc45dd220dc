//! The Zenoh transport: one peer-mode session per process with explicit endpoints, codec bytes on
//! every key, liveliness tokens per service.
//!
//! Every async call into Zenoh is boxed here ([`BoxFuture`]): an async function's state machine is
//! compiled where it is polled, so an unboxed `zenoh::open` would be compiled again into every
//! binary and test that opens a bus (≈ 100 k lines of LLVM IR each, most of a service binary's build
//! time). Boxed in this crate, it is compiled once, here.

use std::time::Duration;

use zenoh::Wait;

use crate::config::{AccessPolicy, TlsSettings, ZenohSettings};
use crate::error::BusError;
use crate::memory::ByteCallback;

/// A future compiled in this crate, polled through its vtable wherever it is awaited.
pub(crate) type BoxFuture<'a, T> =
    std::pin::Pin<Box<dyn std::future::Future<Output = T> + Send + 'a>>;

fn zerr<'a>(what: &'static str, key: &'a str) -> impl FnOnce(zenoh::Error) -> BusError + 'a {
    move |e| BusError::Zenoh {
        what,
        key: key.to_string(),
        reason: e.to_string(),
    }
}

/// The Zenoh configuration this bus opens: peer mode, the given endpoints, scouting as set.
pub fn zenoh_config(s: &ZenohSettings) -> Result<zenoh::Config, BusError> {
    let mut c = zenoh::Config::default();
    let json = |v: &serde_json::Value| v.to_string();
    let mut set = |key: &'static str, value: String| {
        c.insert_json5(key, &value).map_err(zerr("setting", key))
    };
    set("mode", json(&"peer".into()))?;
    set("listen/endpoints", json(&s.listen.clone().into()))?;
    set("connect/endpoints", json(&s.connect.clone().into()))?;
    set(
        "scouting/multicast/enabled",
        json(&s.multicast_scouting.into()),
    )?;
    set("scouting/gossip/enabled", json(&s.gossip_scouting.into()))?;
    set(
        "transport/link/tx/lease",
        json(&((s.lease_s * 1000.0).round() as u64).into()),
    )?;
    set(
        "transport/unicast/compression/enabled",
        json(&s.compression.into()),
    )?;
    if let Some(TlsSettings {
        root_ca_certificate,
        listen_certificate,
        listen_private_key,
        connect_certificate,
        connect_private_key,
        enable_mtls,
    }) = &s.tls
    {
        let path = |p: &Option<std::path::PathBuf>| {
            p.as_ref().map(|p| json(&p.display().to_string().into()))
        };
        for (key, value) in [
            (
                "transport/link/tls/root_ca_certificate",
                path(root_ca_certificate),
            ),
            (
                "transport/link/tls/listen_certificate",
                path(listen_certificate),
            ),
            (
                "transport/link/tls/listen_private_key",
                path(listen_private_key),
            ),
            (
                "transport/link/tls/connect_certificate",
                path(connect_certificate),
            ),
            (
                "transport/link/tls/connect_private_key",
                path(connect_private_key),
            ),
        ] {
            if let Some(v) = value {
                set(key, v)?;
            }
        }
        set(
            "transport/link/tls/enable_mtls",
            json(&(*enable_mtls).into()),
        )?;
    }
    if let Some(access) = &s.access {
        set("access_control", access_control(access).to_string())?;
    }
    Ok(c)
}

/// Every message kind of Zenoh's access control.
const ALL_ACL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// The `access_control` section of the Zenoh config for `a` (Zenoh 1.x: rules, subjects,
/// policies; default deny, a deny never needed: what is not allowed is refused).
pub fn access_control(a: &AccessPolicy) -> serde_json::Value {
    use serde_json::json;
    let mut rules = vec![
        json!({"id": "local-all", "permission": "allow", "flows": ["ingress", "egress"],
               "messages": ALL_ACL_MESSAGES, "key_exprs": ["**"]}),
        // The other host receives whatever it subscribed to, and answers to its queries.
        json!({"id": "remote-out", "permission": "allow", "flows": ["egress"],
               "messages": ALL_ACL_MESSAGES, "key_exprs": [a.key_space]}),
        // It may subscribe and ask who is alive.
        json!({"id": "remote-in-interest", "permission": "allow", "flows": ["ingress"],
               "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
               "key_exprs": [a.key_space]}),
    ];
    let mut remote_rules = vec!["remote-out", "remote-in-interest"];
    if !a.remote_put_keys.is_empty() {
        rules.push(
            json!({"id": "remote-in-put", "permission": "allow", "flows": ["ingress"],
                          "messages": ["put"], "key_exprs": a.remote_put_keys}),
        );
        remote_rules.push("remote-in-put");
    }
    if !a.remote_token_keys.is_empty() {
        rules.push(json!({"id": "remote-in-alive", "permission": "allow", "flows": ["ingress"],
                          "messages": ["liveliness_token", "reply"], "key_exprs": a.remote_token_keys}));
        remote_rules.push("remote-in-alive");
    }
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    if !a.local_interfaces.is_empty() {
        subjects.push(json!({"id": "this-host", "interfaces": a.local_interfaces}));
        policies
            .push(json!({"id": "this-host", "rules": ["local-all"], "subjects": ["this-host"]}));
    }
    if !a.remote_common_names.is_empty() {
        subjects.push(json!({"id": "other-host", "cert_common_names": a.remote_common_names}));
        policies
            .push(json!({"id": "other-host", "rules": remote_rules, "subjects": ["other-host"]}));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

pub(crate) fn open(s: &ZenohSettings) -> BoxFuture<'_, Result<zenoh::Session, BusError>> {
    Box::pin(async move {
        let endpoints = format!("listen {:?} connect {:?}", s.listen, s.connect);
        zenoh::open(zenoh_config(s)?)
            .await
            .map_err(|e| BusError::Zenoh {
                what: "opening a peer session on",
                key: endpoints,
                reason: e.to_string(),
            })
    })
}

pub(crate) struct ZenohSink {
    publisher: zenoh::pubsub::Publisher<'static>,
}

impl ZenohSink {
    pub(crate) fn new(
        session: &zenoh::Session,
        key: String,
    ) -> BoxFuture<'_, Result<Self, BusError>> {
        Box::pin(async move {
            let publisher = session
                .declare_publisher(key.clone())
                .await
                .map_err(zerr("declaring a publisher on", &key))?;
            Ok(Self { publisher })
        })
    }

    pub(crate) fn send(&self, bytes: Vec<u8>) -> Result<(), String> {
        self.publisher.put(bytes).wait().map_err(|e| e.to_string())
    }
}

pub(crate) fn subscribe(
    session: &zenoh::Session,
    key: String,
    deliver: ByteCallback,
) -> BoxFuture<'_, Result<zenoh::pubsub::Subscriber<()>, BusError>> {
    Box::pin(async move {
        session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                deliver(sample.key_expr().as_str(), &sample.payload().to_bytes())
            })
            .await
            .map_err(zerr("declaring a subscriber on", &key))
    })
}

pub(crate) fn declare_token(
    session: &zenoh::Session,
    key: String,
) -> BoxFuture<'_, Result<zenoh::liveliness::LivelinessToken, BusError>> {
    Box::pin(async move {
        session
            .liveliness()
            .declare_token(key.clone())
            .await
            .map_err(zerr("declaring the liveliness token", &key))
    })
}

/// Calls `changed(key, alive)` for every liveliness token matching `selector` that comes or goes
/// from now on (tokens already there are not reported), while the subscriber is held.
pub(crate) fn watch_tokens(
    session: &zenoh::Session,
    selector: String,
    changed: crate::memory::AliveCallback,
) -> BoxFuture<'_, Result<zenoh::pubsub::Subscriber<()>, BusError>> {
    Box::pin(async move {
        session
            .liveliness()
            .declare_subscriber(selector.clone())
            .callback(move |sample| {
                let alive = sample.kind() == zenoh::sample::SampleKind::Put;
                changed(sample.key_expr().as_str(), alive)
            })
            .await
            .map_err(zerr("watching the liveliness of", &selector))
    })
}

/// Keys of the live tokens matching `selector`, sorted.
pub(crate) fn live_tokens(
    session: &zenoh::Session,
    selector: String,
    timeout: Duration,
) -> BoxFuture<'_, Result<Vec<String>, BusError>> {
    Box::pin(live_tokens_unboxed(session, selector, timeout))
}

async fn live_tokens_unboxed(
    session: &zenoh::Session,
    selector: String,
    timeout: Duration,
) -> Result<Vec<String>, BusError> {
    let replies = session
        .liveliness()
        .get(selector.clone())
        .timeout(timeout)
        .await
        .map_err(zerr("querying liveliness of", &selector))?;
    let mut keys = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            keys.push(sample.key_expr().as_str().to_string());
        }
    }
    keys.sort();
    keys.dedup();
    Ok(keys)
}
