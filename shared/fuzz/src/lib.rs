//! vantage-fuzz: the bodies of the fuzz targets, one per decoder of data from outside the process,
//! and what CI replays through them.
//!
//! Each target takes arbitrary bytes and feeds them to the project's own byte-level entry point
//! (never a copy of its logic): a target fails only by panicking (a decoder that panics, aborts on
//! an allocation or breaks a round-trip property it checks). Two callers share these functions:
//!
//! * `fuzz/fuzz_targets/<name>.rs` — cargo-fuzz / libFuzzer binaries, one line each (`fuzz/` is its
//!   own workspace, every target; `fuzz/core/` the map-file targets, built without the `full`
//!   feature, `fuzz/wire/` the wire targets, with the `wire` feature alone, and `fuzz/learn/` the
//!   learned models' files, with `learn` alone, for instrumented builds that skip the heavy
//!   dependencies they do not need; see docs/reliability.md for how to run them);
//! * [`replay`] — the seed corpus `fuzz/corpus/<name>/` plus deterministic [`mutate`]d variants of
//!   it, which `shared/fuzz/tests/replay.rs` runs in `cargo test` (the CI short run).
//!
//! | target | decoder |
//! |---|---|
//! | `wire` | `vantage_msgs::decode` of every message type; what decodes re-encodes to the same bytes' message |
//! | `map_yaml` | `vantage_core::mapfile::parse_map_yaml` |
//! | `map_image` | `vantage_core::mapfile::parse_map_image` + `grid_from_image` (PGM, PNG, BMP through the `image` crate) |
//! | `text_grid` | `vantage_core::mapfile::parse_text_grid` |
//! | `npy` | `vantage_learn::npy::parse_npy` and `decode::<f32/u8/u32>` |
//! | `npz` | `vantage_learn::npz::Npz::from_bytes` |
//! | `model_card` | `vantage_learn::model::parse_card` + `LearnedModel::from_parts` with a tiny valid graph |
//! | `onnx` | `LearnedModel::from_parts` of the bytes with a card stamped for them |
//! | `deploy_toml` | settings layering + `[bus]`, `[up]`, `[robot]`, `[sim_bridge]` world keys, `[gain]` evaluator |
//! | `snapshot` | the mapper snapshot body: `decode::<OccupancyGrid>` + `convert::grid_from_msg` |
//! | `ros2` | `vantage_ros2::decode` (CDR) of every ROS 2 message type the bridge speaks, and the rmw_zenoh attachment; what decodes re-encodes stably |
//! | `mcap` | `vantage_record::replay::read_messages_from` (a recording, as `vantage replay` reads it), maps and scans decoded |

use std::path::Path;
use std::sync::OnceLock;

#[cfg(feature = "learn")]
mod learn_targets;
mod map_targets;
mod mutate;
#[cfg(feature = "full")]
mod runtime_targets;
#[cfg(feature = "wire")]
mod wire_targets;

#[cfg(feature = "learn")]
pub use learn_targets::*;
pub use map_targets::*;
pub use mutate::{mutate, Rng};
#[cfg(feature = "full")]
pub use runtime_targets::*;
#[cfg(feature = "wire")]
pub use wire_targets::*;

/// One fuzz target: its name (the folder of its corpus) and its body.
#[derive(Clone, Copy)]
pub struct Target {
    /// Name: `fuzz/fuzz_targets/<name>.rs`, `fuzz/corpus/<name>/`.
    pub name: &'static str,
    /// The body: feeds the bytes to the decoder; panics only on a bug.
    pub run: fn(&[u8]),
}

/// The targets this build has, in the order docs/reliability.md lists them: the map-file targets
/// always (vantage-core alone: `fuzz/core/`), the wire targets with the `wire` feature
/// (vantage-msgs, vantage-ros2: `fuzz/wire/`), the learned models' files with `learn`
/// (vantage-learn, tract: `fuzz/learn/`), the runtime's and the recorder's with `full` (every
/// target: `fuzz/`).
pub const TARGETS: &[Target] = &[
    #[cfg(feature = "wire")]
    Target {
        name: "wire",
        run: wire,
    },
    #[cfg(feature = "full")]
    Target {
        name: "snapshot",
        run: snapshot,
    },
    Target {
        name: "map_yaml",
        run: map_yaml,
    },
    Target {
        name: "map_image",
        run: map_image,
    },
    Target {
        name: "text_grid",
        run: text_grid,
    },
    #[cfg(feature = "learn")]
    Target {
        name: "npy",
        run: npy,
    },
    #[cfg(feature = "learn")]
    Target {
        name: "npz",
        run: npz,
    },
    #[cfg(feature = "learn")]
    Target {
        name: "model_card",
        run: model_card,
    },
    #[cfg(feature = "learn")]
    Target {
        name: "onnx",
        run: onnx,
    },
    #[cfg(feature = "full")]
    Target {
        name: "deploy_toml",
        run: deploy_toml,
    },
    #[cfg(feature = "wire")]
    Target {
        name: "ros2",
        run: ros2,
    },
    #[cfg(feature = "full")]
    Target {
        name: "mcap",
        run: mcap,
    },
];

/// The target called `name`.
pub fn target(name: &str) -> Option<Target> {
    TARGETS.iter().copied().find(|t| t.name == name)
}

/// The repository's `fuzz/corpus` folder.
pub fn corpus_root() -> &'static Path {
    static ROOT: OnceLock<std::path::PathBuf> = OnceLock::new();
    ROOT.get_or_init(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus"))
}

/// The seed files of a target's corpus, sorted by name.
pub fn seeds(name: &str) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let dir = corpus_root().join(name);
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir)? {
        let entry = entry?;
        if entry.file_type()?.is_file() {
            out.push((
                entry.file_name().to_string_lossy().into_owned(),
                std::fs::read(entry.path())?,
            ));
        }
    }
    out.sort();
    Ok(out)
}

/// What a replay ran.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReplayStats {
    /// Seed files run as they are.
    pub seeds: usize,
    /// Mutated inputs run.
    pub mutations: usize,
}

/// Runs every seed of `target`, then `mutations` inputs made by [`mutate`] from the seeds (seeded
/// by `seed`, so a failure names an input that can be made again). A panic in the target is
/// caught, and reported with the seed file and mutation index that produced it, written to
/// `failure_dir` when one is given.
pub fn replay(
    target: Target,
    seeds: &[(String, Vec<u8>)],
    mutations: usize,
    seed: u64,
    failure_dir: Option<&Path>,
) -> Result<ReplayStats, String> {
    let run = |input: &[u8], what: &dyn Fn() -> String| -> Result<(), String> {
        match std::panic::catch_unwind(|| (target.run)(input)) {
            Ok(()) => Ok(()),
            Err(p) => {
                let msg = vantage_core::panic_message(&*p).unwrap_or_default();
                let mut report = format!("{}: {} panicked: {msg}", target.name, what());
                if let Some(dir) = failure_dir {
                    let file = dir.join(format!("crash-{}-{seed}", target.name));
                    if std::fs::create_dir_all(dir)
                        .and_then(|()| std::fs::write(&file, input))
                        .is_ok()
                    {
                        report.push_str(&format!(" (input written to {})", file.display()));
                    }
                }
                Err(report)
            }
        }
    };
    for (name, bytes) in seeds {
        run(bytes, &|| format!("seed {name}"))?;
    }
    if seeds.is_empty() {
        return Ok(ReplayStats::default());
    }
    let mut rng = Rng::new(seed);
    let mut buf = Vec::new();
    for i in 0..mutations {
        let a = rng.below(seeds.len());
        let b = rng.below(seeds.len());
        mutate(&seeds[a].1, &seeds[b].1, &mut rng, &mut buf);
        run(&buf, &|| {
            format!("mutation {i} of seed {} (replay seed {seed})", seeds[a].0)
        })?;
    }
    Ok(ReplayStats {
        seeds: seeds.len(),
        mutations,
    })
}
