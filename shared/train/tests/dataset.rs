//! Dataset generation and files: round trip, header validation, shard + merge = single run,
//! determinism per seed.

use std::io::Write;
use vantage_train::dataset::{
    concat, generate, merge, Compression, Dataset, DatasetConfig, DatasetError, ModelExplorer,
    Shard, COND_LEN, MAP25_LEN,
};

fn tiny() -> DatasetConfig {
    DatasetConfig {
        worlds: 3,
        base_seed: 7_000,
        label_samples: 6,
        label_runs: 3,
        yaws_per_position: 2,
        negatives_per_map: 2,
        maps_per_world: 2,
        explore_steps: 6,
        ..DatasetConfig::default()
    }
}

fn make(config: &DatasetConfig, shard: Shard) -> Dataset {
    generate(config, shard, &|_| {}).expect("generates")
}

#[test]
fn generated_rows_are_consistent() {
    let config = tiny();
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let ds = generate(&config, Shard::WHOLE, &|_| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .expect("generates");
    assert_eq!(calls.into_inner(), 3, "one progress call per world");
    let c = ds.header.counts;
    assert!(ds.header.skipped.is_empty(), "{:?}", ds.header.skipped);
    // 3 worlds × 2 maps × (3 chosen + 2 negatives), unless an episode ended first.
    assert_eq!(c.maps, 6);
    assert_eq!(c.rows, 30);
    assert_eq!((c.chosen, c.negatives), (18, 12));
    assert_eq!(ds.cond.len(), c.rows * COND_LEN);
    assert_eq!(ds.map25.len(), c.rows * MAP25_LEN);
    for r in 0..ds.len() {
        let [dx, dy, yaw] = ds.action_row(r);
        assert!(
            dx.abs() <= 25.0 && dy.abs() <= 25.0,
            "offset in the sampling square"
        );
        assert!((0.0..std::f32::consts::TAU).contains(&yaw));
        assert!(ds.gain[r] >= 0.0 && ds.time_s[r] >= 0.0);
        // One-hot: a block is never both free and occupied.
        let cond = ds.cond_row(r);
        assert!((0..100).all(|k| cond[k] + cond[100 + k] <= 1.0));
        assert!(ds.map25_row(r).iter().all(|&v| v <= 2));
        assert!((7_000..7_003).contains(&ds.world_seed[r]));
    }
    // Chosen views are the best of their run, so on average they see more than random views.
    let mean = |k: u8| {
        let g: Vec<f32> = (0..ds.len())
            .filter(|&r| ds.kind[r] == k)
            .map(|r| ds.gain[r])
            .collect();
        g.iter().sum::<f32>() / g.len() as f32
    };
    assert!(
        mean(0) > mean(1),
        "chosen {} vs negative {}",
        mean(0),
        mean(1)
    );
}

#[test]
fn round_trip_stored_and_deflated() {
    let mut ds = make(&tiny(), Shard::WHOLE);
    ds.header.command = "vantage dataset --worlds 3".into();
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, c) in [
        ("a.npz", Compression::Stored),
        ("b.npz", Compression::Deflate),
    ] {
        let path = dir.path().join(name);
        ds.write(&path, c).expect("writes");
        let back = Dataset::read(&path).expect("reads");
        assert_eq!(back, ds);
    }
}

#[test]
fn bad_files_are_clear_errors() {
    let ds = make(&tiny(), Shard::WHOLE);
    let dir = tempfile::tempdir().expect("tempdir");

    // Not a zip at all.
    let junk = dir.path().join("junk.npz");
    std::fs::write(&junk, b"not a zip").expect("write");
    let e = Dataset::read(&junk).expect_err("junk");
    assert!(matches!(e, DatasetError::Zip { .. }), "{e}");

    // A header from another encoding version.
    let mut other = ds.clone();
    other.header.encoding_version = "vantage-enc-0".into();
    let p = dir.path().join("enc.npz");
    other.write(&p, Compression::Stored).expect("writes");
    let e = Dataset::read(&p)
        .expect_err("encoding mismatch")
        .to_string();
    assert!(e.contains("regenerate the dataset"), "{e}");

    // Counts that do not match the arrays.
    let mut other = ds.clone();
    other.header.counts.chosen += 1;
    let p = dir.path().join("counts.npz");
    other.write(&p, Compression::Stored).expect("writes");
    let e = Dataset::read(&p).expect_err("counts").to_string();
    assert!(e.contains("do not match the arrays"), "{e}");

    // A missing array (a zip with only the header of a valid file).
    let p = dir.path().join("missing.npz");
    {
        let good = dir.path().join("good.npz");
        ds.write(&good, Compression::Stored).expect("writes");
        let mut src = zip::ZipArchive::new(std::fs::File::open(&good).expect("open")).expect("zip");
        let mut out = zip::ZipWriter::new(std::fs::File::create(&p).expect("create"));
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut src.by_name("header.npy").expect("header"), &mut bytes)
            .expect("read");
        out.start_file("header.npy", zip::write::SimpleFileOptions::default())
            .expect("start");
        out.write_all(&bytes).expect("write");
        out.finish().expect("finish");
    }
    let e = Dataset::read(&p).expect_err("missing").to_string();
    assert!(e.contains("array `cond`: missing"), "{e}");
}

#[test]
fn shards_merge_to_the_single_run_and_runs_are_deterministic() {
    let config = tiny();
    let whole = make(&config, Shard::WHOLE);
    let again = make(&config, Shard::WHOLE);
    assert_eq!(whole, again, "same seed, same dataset");

    let s0 = make(&config, Shard::parse("0/2").expect("parses"));
    let s1 = make(&config, Shard::parse("1/2").expect("parses"));
    assert!(!s0.is_empty() && !s1.is_empty());
    // Any order of the parts.
    let merged = merge(vec![s1.clone(), s0.clone()]).expect("merges");
    assert_eq!(merged.header.shards, vec![0, 1]);
    assert_eq!(merged.header.counts, whole.header.counts);
    assert_eq!(merged.cond, whole.cond);
    assert_eq!(merged.map25, whole.map25);
    assert_eq!(merged.action, whole.action);
    assert_eq!(merged.gain, whole.gain);
    assert_eq!(merged.time_s, whole.time_s);
    assert_eq!(merged.kind, whole.kind);
    assert_eq!(merged.map_id, whole.map_id);
    assert_eq!(merged.world_seed, whole.world_seed);
    assert_eq!(merged.robot_yaw, whole.robot_yaw);

    let e = merge(vec![s0.clone(), s0.clone()])
        .expect_err("twice")
        .to_string();
    assert!(e.contains("given twice"), "{e}");
    let other = make(
        &DatasetConfig {
            label_runs: 2,
            ..config.clone()
        },
        Shard::parse("1/2").expect("parses"),
    );
    let e = merge(vec![s0, other])
        .expect_err("other settings")
        .to_string();
    assert!(e.contains("other settings"), "{e}");

    // A different base seed gives different worlds.
    let shifted = make(
        &DatasetConfig {
            base_seed: 7_001,
            ..config
        },
        Shard::WHOLE,
    );
    assert_ne!(shifted.cond, whole.cond);
}

#[test]
fn config_and_shard_errors_name_the_field() {
    assert!(Shard::parse("2/2").is_err());
    assert!(Shard::parse("a/2").is_err());
    assert_eq!(
        Shard::parse(" 1/3")
            .expect("parses")
            .world_indices(8)
            .collect::<Vec<_>>(),
        vec![1, 4, 7]
    );
    let e = generate(
        &DatasetConfig {
            maps_per_world: 0,
            ..tiny()
        },
        Shard::WHOLE,
        &|_| {},
    )
    .expect_err("invalid")
    .to_string();
    assert!(e.contains("maps_per_world"), "{e}");
}

fn shipped_cvae() -> (String, String) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/cvae.onnx");
    let model = vantage_learn::LearnedModel::load(&path, vantage_learn::ModelKind::CvaeDecoder)
        .expect("the shipped CVAE loads");
    (
        path.display().to_string(),
        model.card().model_sha256.clone(),
    )
}

#[test]
fn a_model_explorer_visits_other_states_and_is_recorded() {
    let (model, sha) = shipped_cvae();
    let uniform = make(&tiny(), Shard::WHOLE);
    let config = DatasetConfig {
        explore_samples: 3,
        explorer: Some(ModelExplorer {
            model: model.clone(),
            model_sha256: sha.clone(),
            latent_scale: 1.0,
        }),
        ..tiny()
    };
    let learned = make(&config, Shard::WHOLE);
    assert!(learned.header.counts.chosen > 0);
    assert_eq!(learned.header.config.explorer, config.explorer);
    // Recorded steps past the start-up differ: the CVAE drove elsewhere.
    assert_ne!(learned.cond, uniform.cond);
    // Deterministic per seed like the Uniform explorer.
    assert_eq!(make(&config, Shard::WHOLE), learned);

    // The header (with the explorer) survives the file round trip.
    let dir = tempfile::tempdir().expect("tmp");
    let f = dir.path().join("learned.npz");
    learned.write(&f, Compression::Stored).expect("write");
    assert_eq!(Dataset::read(&f).expect("read").header, learned.header);

    let wrong = DatasetConfig {
        explorer: Some(ModelExplorer {
            model_sha256: "0".repeat(64),
            ..config.explorer.clone().expect("set")
        }),
        ..config.clone()
    };
    let e = generate(&wrong, Shard::WHOLE, &|_| {})
        .expect_err("card mismatch")
        .to_string();
    assert!(e.contains("explorer.model") && e.contains("SHA-256"), "{e}");
    let missing = DatasetConfig {
        explorer: Some(ModelExplorer {
            model: "/nonexistent/cvae.onnx".into(),
            model_sha256: sha,
            latent_scale: 1.0,
        }),
        ..config
    };
    let e = generate(&missing, Shard::WHOLE, &|_| {})
        .expect_err("no file")
        .to_string();
    assert!(e.contains("/nonexistent/cvae.onnx"), "{e}");
}

#[test]
fn concat_joins_whole_datasets_with_distinct_maps() {
    let a = make(&tiny(), Shard::WHOLE);
    let b = make(
        &DatasetConfig {
            base_seed: 9_000,
            ..tiny()
        },
        Shard::WHOLE,
    );
    let joined = concat(vec![a.clone(), b.clone()]).expect("joins");
    assert_eq!(joined.len(), a.len() + b.len());
    assert_eq!(
        joined.header.counts.maps,
        a.header.counts.maps + b.header.counts.maps,
        "map ids stay distinct"
    );
    assert_eq!(joined.header.appended, vec![b.header.clone()]);
    assert_eq!(joined.cond[..a.cond.len()], a.cond[..]);
    assert_eq!(joined.cond[a.cond.len()..], b.cond[..]);
    // Nested joins flatten.
    let three = concat(vec![a.clone(), joined.clone()]).expect("joins");
    assert_eq!(three.header.appended.len(), 2);
    let dir = tempfile::tempdir().expect("tmp");
    let f = dir.path().join("joined.npz");
    joined.write(&f, Compression::Stored).expect("write");
    assert_eq!(Dataset::read(&f).expect("read"), joined);
    assert!(concat(Vec::new()).is_err());
}
