//! The `vantage` command as a user runs it: real processes, real files.

use std::path::PathBuf;
use std::process::{Command, Output};

fn vantage(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vantage"))
        .args(args)
        .output()
        .expect("vantage runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vantage-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn explore_json_reports_the_required_fields_and_writes_the_result_folder() {
    let out = tmp("explore");
    let o = vantage(&[
        "explore",
        "--world",
        "maze:2",
        "--samples",
        "5",
        "--seed",
        "3",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).expect("stdout is one JSON object");
    for key in [
        "explored_fraction",
        "time_to_90_s",
        "time_to_complete_s",
        "distance_m",
        "local_steps",
        "mean_plan_ms",
        "end_reason",
    ] {
        assert!(v.get(key).is_some(), "missing `{key}` in {v}");
    }
    assert_eq!(v["collisions"], 0);
    assert!(v["explored_fraction"].as_f64().unwrap() > 0.9);
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["summary"]["local_steps"], v["local_steps"]);
    assert!(metrics["progress"].as_array().unwrap().len() > 10);
    let png = std::fs::read(out.join("map.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Same seed, same run.
    let again = vantage(&[
        "explore",
        "--world",
        "maze:2",
        "--samples",
        "5",
        "--seed",
        "3",
        "--json",
    ]);
    let w: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(v["end_time_s"], w["end_time_s"]);
    assert_eq!(v["distance_vox"], w["distance_vox"]);
}

#[test]
fn a_map_file_world_with_a_metric_start_explores() {
    let dir = tmp("mapfile");
    // A 40 × 30 cell room with a wall in the middle, 0.1 m cells.
    let (w, h) = (40usize, 30usize);
    let mut pgm = format!("P5\n{w} {h}\n255\n").into_bytes();
    for row in 0..h {
        for col in 0..w {
            let wall =
                row == 0 || col == 0 || row == h - 1 || col == w - 1 || (col == 20 && row > 8);
            pgm.push(if wall { 0 } else { 254 });
        }
    }
    std::fs::write(dir.join("room.pgm"), pgm).unwrap();
    std::fs::write(dir.join("room.yaml"), "image: room.pgm\nresolution: 0.1\norigin: [-1.0, -1.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let yaml = dir.join("room.yaml");
    let o = vantage(&[
        "explore",
        "--world",
        yaml.to_str().unwrap(),
        "--start",
        "0.0,0.5,0.0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["end_reason"], "complete");
    assert_eq!(v["world"], "room");
    // The same room as a grey + alpha PNG (what map editors save), read in scale mode: the same
    // grid, so the same run.
    let pgm = image::load_from_memory(&std::fs::read(dir.join("room.pgm")).unwrap()).unwrap();
    image::DynamicImage::ImageLumaA8(pgm.to_luma_alpha8())
        .save_with_format(dir.join("room.png"), image::ImageFormat::Png)
        .unwrap();
    std::fs::write(dir.join("room_png.yaml"), "image: room.png\nmode: scale\nresolution: 0.1\norigin: [-1.0, -1.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n").unwrap();
    let png_yaml = dir.join("room_png.yaml");
    let o = vantage(&[
        "explore",
        "--world",
        png_yaml.to_str().unwrap(),
        "--start",
        "0.0,0.5,0.0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(p["world"], "room_png");
    for key in [
        "end_reason",
        "distance_vox",
        "end_time_s",
        "explored_fraction",
    ] {
        assert_eq!(p[key], v[key], "`{key}`: PNG run vs PGM run");
    }
    // Planned at 0.2 m (2 × 2 map cells a planning cell): still explores, on a quarter of the cells.
    let coarse = vantage(&[
        "explore",
        "--world",
        yaml.to_str().unwrap(),
        "--resolution",
        "0.2",
        "--start",
        "0.0,0.5,0.0",
        "--json",
    ]);
    assert!(coarse.status.success(), "{}", stderr(&coarse));
    let c: serde_json::Value = serde_json::from_slice(&coarse.stdout).unwrap();
    assert_eq!(c["end_reason"], "complete", "{c}");
    assert!(
        c["explorable_cells"].as_u64().unwrap() * 3 < v["explorable_cells"].as_u64().unwrap(),
        "{} planning cells at 0.2 m vs {} at 0.1 m",
        c["explorable_cells"],
        v["explorable_cells"]
    );
    let bad = vantage(&[
        "explore",
        "--world",
        yaml.to_str().unwrap(),
        "--resolution",
        "0.15",
    ]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("whole multiple"), "{}", stderr(&bad));
}

#[test]
fn bad_input_ends_in_a_clear_error_not_a_panic() {
    let dir = tmp("bad");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["explore".into(), "--samples".into(), "0".into()],
            "at least 1",
        ),
        (
            vec!["explore".into(), "--planner".into(), "magic".into()],
            "unknown planner",
        ),
        (
            vec!["explore".into(), "--world".into(), "nowhere.yaml".into()],
            "nowhere.yaml",
        ),
        (
            vec!["explore".into(), "--start".into(), "1,2".into()],
            "X,Y,YAW",
        ),
        (
            vec!["explore".into(), "--start".into(), "0.1,0.1,0".into()],
            "not free",
        ),
        (
            vec!["explore".into(), "--time-limit-s".into(), "-5".into()],
            "time_limit_s",
        ),
        (
            vec!["explore".into(), "--robot".into(), "roomba".into()],
            "unknown robot profile",
        ),
    ];
    std::fs::write(
        dir.join("broken.yaml"),
        "image: broken.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n",
    )
    .unwrap();
    std::fs::write(dir.join("broken.pgm"), b"P5\n10 10\n255\n\x00\x01").unwrap();
    std::fs::write(
        dir.join("walls.yaml"),
        "image: walls.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n",
    )
    .unwrap();
    let mut walls = b"P5\n10 10\n255\n".to_vec();
    walls.extend(std::iter::repeat_n(0u8, 100));
    std::fs::write(dir.join("walls.pgm"), walls).unwrap();
    let mut all = cases;
    all.push((
        vec![
            "explore".into(),
            "--world".into(),
            dir.join("broken.yaml").to_string_lossy().into_owned(),
        ],
        "truncated",
    ));
    all.push((
        vec![
            "explore".into(),
            "--world".into(),
            dir.join("walls.yaml").to_string_lossy().into_owned(),
        ],
        "no free cell",
    ));
    for (args, needle) in all {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = vantage(&refs);
        let err = stderr(&o);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(
            err.contains(needle),
            "{args:?}: expected `{needle}` in: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

#[test]
fn eval_writes_csv_table_and_plots() {
    let dir = tmp("eval");
    let protocol = dir.join("p.toml");
    std::fs::write(&protocol, "name = 't'\npreset = 'paper'\nmethods = ['uniform', 'nbvp']\nsamples = [5]\nworlds = ['maze:1']\nruns = 2\ntime_limit_s = 300\n").unwrap();
    let out = dir.join("out");
    let o = vantage(&[
        "eval",
        protocol.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 4,
        "header + 2 methods × 2 runs:\n{csv}"
    );
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(
        table.contains("| uniform | 5 |") && table.contains("| nbvp | 5 |"),
        "{table}"
    );
    assert!(std::fs::read_to_string(out.join("progress_N5.svg"))
        .unwrap()
        .contains("<polyline"));
    // Deterministic per (world, method, N, run): a second evaluation gives the same rows.
    let out2 = dir.join("out2");
    let o = vantage(&[
        "eval",
        protocol.to_str().unwrap(),
        "--out",
        out2.to_str().unwrap(),
        "--threads",
        "1",
    ]);
    assert!(o.status.success());
    // Every column but the wall-clock ones (mean_plan_ms, wall_s) must match.
    let strip = |s: &str| -> Vec<String> {
        s.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != 18 && *i != 21)
                    .map(|(_, c)| c)
                    .collect::<Vec<_>>()
                    .join(",")
            })
            .collect()
    };
    assert_eq!(
        strip(&csv),
        strip(&std::fs::read_to_string(out2.join("runs.csv")).unwrap())
    );
}
