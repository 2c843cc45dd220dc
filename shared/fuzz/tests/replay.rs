//! The CI short run of every fuzz target: each seed of `fuzz/corpus/<target>/` and a few thousand
//! deterministic mutations of them through the same function the cargo-fuzz binary calls. A
//! failure names the target, the seed file and the mutation index, and leaves the input in
//! `target/fuzz-replay-failures/` (run it with `cargo fuzz run <target> <file>` to debug).

use std::path::Path;

use vantage_fuzz::{replay, seeds, target, TARGETS};

/// Mutations per target; the slow ones (a model load per input) get fewer.
fn mutations(name: &str) -> usize {
    match name {
        "onnx" | "model_card" => 1_500,
        "npz" => 2_000,
        _ => 4_000,
    }
}

fn failures() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-replay-failures")
}

#[test]
fn every_target_survives_its_seeds_and_their_mutations() {
    let mut problems = Vec::new();
    for t in TARGETS {
        let corpus = seeds(t.name).unwrap_or_else(|e| panic!("fuzz/corpus/{}: {e}", t.name));
        assert!(
            corpus.len() >= 2,
            "fuzz/corpus/{} has {} seeds, want ≥ 2",
            t.name,
            corpus.len()
        );
        match replay(*t, &corpus, mutations(t.name), 9, Some(&failures())) {
            Ok(stats) => eprintln!("{}: {stats:?}", t.name),
            Err(e) => problems.push(e),
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn each_cargo_fuzz_binary_calls_its_target_and_nothing_else() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).expect("fuzz/Cargo.toml");
    for t in TARGETS {
        let src = std::fs::read_to_string(root.join(format!("fuzz_targets/{}.rs", t.name)))
            .unwrap_or_else(|e| panic!("fuzz/fuzz_targets/{}.rs: {e}", t.name));
        assert!(
            src.contains(&format!("vantage_fuzz::{}(data)", t.name)),
            "fuzz_targets/{}.rs must call vantage_fuzz::{}",
            t.name,
            t.name
        );
        assert!(
            manifest.contains(&format!("name = \"{}\"", t.name)),
            "fuzz/Cargo.toml lacks the [[bin]] {}",
            t.name
        );
    }
    let bins = std::fs::read_dir(root.join("fuzz_targets"))
        .expect("dir")
        .count();
    assert_eq!(
        bins,
        TARGETS.len(),
        "a fuzz binary without a target in TARGETS"
    );
}

#[test]
fn the_replay_reports_a_panicking_decoder_with_its_input() {
    fn picky(bytes: &[u8]) {
        assert!(!bytes.starts_with(b"P5\n0"), "found it");
    }
    let t = vantage_fuzz::Target {
        name: "picky",
        run: picky,
    };
    let corpus = vec![("seed-a".to_string(), b"P5\n4 4\n255\n".to_vec())];
    let dir = tempfile_dir();
    let e = replay(t, &corpus, 20_000, 1, Some(&dir)).expect_err("a mutation hits the panic");
    assert!(
        e.contains("picky") && e.contains("found it") && e.contains("seed-a"),
        "{e}"
    );
    let written = std::fs::read(dir.join("crash-picky-1")).expect("the input is kept");
    assert!(written.starts_with(b"P5\n0"));
    std::fs::remove_dir_all(&dir).ok();
    assert!(target("wire").is_some() && target("nope").is_none());
}

fn tempfile_dir() -> std::path::PathBuf {
    std::env::temp_dir().join(format!("vantage-fuzz-replay-{}", std::process::id()))
}
