//! The dependency rules of docs/ARCHITECTURE.md ("Crates" table), checked against `cargo metadata`:
//! which crate of ours may depend on which, which crates may reach the training framework (burn) or
//! a transport (zenoh, iceoryx2), and that every service has its room (`services/<name>` with a
//! library, a binary and a README).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// The workspace as `cargo metadata` sees it: our packages' direct dependencies on each other, and
/// the normal (non-dev, non-build) dependency graph of every package by id.
struct Workspace {
    /// Package name → names of the workspace packages it depends on (normal dependencies).
    ours: BTreeMap<String, BTreeSet<String>>,
    /// Package id → ids of its normal dependencies.
    graph: BTreeMap<String, Vec<String>>,
    /// Package id → name.
    names: BTreeMap<String, String>,
    /// Workspace package name → id.
    ids: BTreeMap<String, String>,
}

fn workspace() -> Workspace {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // This host's platform only: the packages of other platforms need not be downloaded.
    let version = Command::new(&cargo)
        .arg("-vV")
        .output()
        .expect("cargo -vV runs");
    let host = String::from_utf8_lossy(&version.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .expect("cargo -vV names the host");
    let out = Command::new(&cargo)
        .args(["metadata", "--format-version", "1", "--offline"])
        .args(["--filter-platform", &host])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("metadata is JSON");
    let members: BTreeSet<String> = meta["workspace_members"]
        .as_array()
        .expect("members")
        .iter()
        .filter_map(|m| m.as_str().map(String::from))
        .collect();
    let mut names = BTreeMap::new();
    let mut ids = BTreeMap::new();
    for p in meta["packages"].as_array().expect("packages") {
        let id = p["id"].as_str().expect("id").to_string();
        let name = p["name"].as_str().expect("name").to_string();
        if members.contains(&id) {
            ids.insert(name.clone(), id.clone());
        }
        names.insert(id, name);
    }
    let mut graph = BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().expect("resolve") {
        let id = node["id"].as_str().expect("id").to_string();
        let normal: Vec<String> = node["deps"]
            .as_array()
            .expect("deps")
            .iter()
            .filter(|d| {
                d["dep_kinds"]
                    .as_array()
                    .is_some_and(|ks| ks.iter().any(|k| k["kind"].is_null()))
            })
            .filter_map(|d| d["pkg"].as_str().map(String::from))
            .collect();
        graph.insert(id, normal);
    }
    let ours = ids
        .iter()
        .map(|(name, id)| {
            let deps = graph[id]
                .iter()
                .filter(|d| members.contains(*d))
                .map(|d| names[d].clone())
                .collect();
            (name.clone(), deps)
        })
        .collect();
    Workspace {
        ours,
        graph,
        names,
        ids,
    }
}

impl Workspace {
    /// Names of every package `name` reaches through normal dependencies (not itself).
    fn reaches(&self, name: &str) -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut stack = vec![self.ids[name].clone()];
        while let Some(id) = stack.pop() {
            for d in &self.graph[&id] {
                if seen.insert(d.clone()) {
                    stack.push(d.clone());
                }
            }
        }
        seen.iter().map(|id| self.names[id].clone()).collect()
    }
}

use vantage_runtime::ALL_SERVICES as SERVICES;

/// Which of our crates each crate may depend on (the ARCHITECTURE.md table).
fn allowed() -> BTreeMap<String, BTreeSet<&'static str>> {
    let mut a: BTreeMap<String, BTreeSet<&'static str>> = BTreeMap::new();
    let mut set = |k: &str, v: &[&'static str]| {
        a.insert(k.to_string(), v.iter().copied().collect());
    };
    set("vantage-core", &[]);
    set("vantage-msgs", &[]);
    // ROS 2's wire (message structs, CDR, type hashes, rmw_zenoh keys, Vantage's messages as
    // ROS 2's): pure.
    set("vantage-ros2", &["vantage-msgs"]);
    // The view/record seam (MCAP, Foxglove's WebSocket server): ROS 2 messages, no transport.
    set("vantage-record", &["vantage-ros2"]);
    set("vantage-bus", &["vantage-msgs"]);
    set("vantage-learn", &["vantage-core"]);
    set("vantage-train", &["vantage-core", "vantage-learn"]);
    set(
        "vantage-runtime",
        &[
            "vantage-core",
            "vantage-msgs",
            "vantage-bus",
            "vantage-record",
            "vantage-ros2",
        ],
    );
    set(
        "vantage",
        &[
            "vantage-core",
            "vantage-learn",
            "vantage-train",
            "vantage-record",
            "vantage-ros2",
            "vantage-msgs",
        ],
    );
    // The fuzz targets' bodies: every decoder of outside data, from the map files to the runtime's
    // deploy files and the recorder's MCAP reader (so it reaches the transports through the
    // runtime; no binary links it).
    set(
        "vantage-fuzz",
        &[
            "vantage-core",
            "vantage-learn",
            "vantage-msgs",
            "vantage-bus",
            "vantage-runtime",
            "vantage-ros2",
            "vantage-record",
        ],
    );
    for s in SERVICES {
        let base: &[&'static str] = &[
            "vantage-runtime",
            "vantage-core",
            "vantage-msgs",
            "vantage-bus",
        ];
        let mut v: Vec<&'static str> = base.to_vec();
        if s == "sampler" || s == "gain" {
            v.push("vantage-learn");
        }
        if s == "ros2-bridge" {
            v.push("vantage-ros2");
        }
        set(&format!("vantage-{s}"), &v);
    }
    a
}

#[test]
fn every_crate_depends_only_on_the_crates_its_layer_allows() {
    let ws = workspace();
    let allowed = allowed();
    let mut problems = Vec::new();
    for (name, deps) in &ws.ours {
        let Some(ok) = allowed.get(name) else {
            problems.push(format!(
                "{name} is not in the layer table (tests/layers.rs, docs/ARCHITECTURE.md)"
            ));
            continue;
        };
        for d in deps {
            if !ok.contains(d.as_str()) {
                problems.push(format!(
                    "{name} depends on {d}, which its layer does not allow"
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert_eq!(
        ws.ours.len(),
        allowed.len(),
        "the table lists crates the workspace does not have"
    );
}

#[test]
fn only_training_reaches_burn_and_only_the_runtime_reaches_a_transport() {
    let ws = workspace();
    for name in ws.ours.keys() {
        let reached = ws.reaches(name);
        let has = |krate: &str| reached.contains(krate);
        let trains = name == "vantage-train" || name == "vantage";
        assert_eq!(
            has("burn"),
            trains,
            "{name} {} burn",
            if trains {
                "should reach"
            } else {
                "must not reach"
            }
        );
        let transports = name == "vantage-bus"
            || name == "vantage-runtime"
            || name == "vantage-fuzz"
            || name
                .strip_prefix("vantage-")
                .is_some_and(|s| SERVICES.contains(&s));
        for t in ["zenoh", "iceoryx2"] {
            assert_eq!(
                has(t),
                transports,
                "{name} {} {t}",
                if transports {
                    "should reach"
                } else {
                    "must not reach"
                }
            );
        }
    }
    // The pure layers reach no async runtime either (the `vantage` command may: burn's optional
    // remote backend brings tokio along in the workspace's feature set).
    for pure in ["vantage-core", "vantage-learn"] {
        assert!(!ws.reaches(pure).contains("tokio"), "{pure} reaches tokio");
    }
    // The message types are plain data: no transport, no async runtime, no inference engine.
    let msgs = ws.reaches("vantage-msgs");
    for banned in ["zenoh", "iceoryx2", "tokio", "tract-onnx"] {
        assert!(!msgs.contains(banned), "vantage-msgs reaches {banned}");
    }
    // ROS 2's wire types are pure too: the bridge moves them, the recorder reuses them.
    let ros2 = ws.reaches("vantage-ros2");
    for banned in ["zenoh", "iceoryx2", "tokio"] {
        assert!(!ros2.contains(banned), "vantage-ros2 reaches {banned}");
    }
    // The recorder serves Foxglove (tokio, WebSocket) but reaches no transport of the bus.
    let record = ws.reaches("vantage-record");
    for banned in ["zenoh", "iceoryx2", "burn", "tract-onnx"] {
        assert!(!record.contains(banned), "vantage-record reaches {banned}");
    }
}

#[test]
fn every_service_has_its_room() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("services");
    for s in SERVICES {
        let dir = root.join(s);
        for f in ["Cargo.toml", "README.md", "src/lib.rs", "src/main.rs"] {
            assert!(dir.join(f).is_file(), "services/{s}/{f} is missing");
        }
        let main = std::fs::read_to_string(dir.join("src/main.rs")).expect("main.rs");
        assert!(
            main.lines().filter(|l| !l.trim_start().starts_with("//")).count() < 20,
            "services/{s}/src/main.rs should only start the service; its behaviour belongs in lib.rs"
        );
    }
}
