//! Writes the generated part of the seed corpora under `fuzz/corpus/` (encoded messages, a tiny
//! model and its card, small `.npy`/`.npz`/PGM files); the rest are copies of the repository's own
//! files (deploy files, the demo map, a published `.npz`). Run once after a format change:
//! `cargo run --release -p vantage-fuzz --example make_seeds`.

use std::io::Write;
use std::path::Path;

use vantage_msgs::fixtures as f;
use vantage_msgs::{encode, WireMessage};

fn put(target: &str, name: &str, bytes: &[u8]) {
    let dir = vantage_fuzz::corpus_root().join(target);
    std::fs::create_dir_all(&dir).expect("corpus folder");
    std::fs::write(dir.join(name), bytes).expect("writes a seed");
}

fn msg<T: WireMessage>(name: &str, m: &T) {
    put("wire", &format!("{name}.bin"), &encode(m));
}

fn copy(target: &str, from: &str) {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bytes = std::fs::read(repo.join(from)).expect(from);
    let name = Path::new(from).file_name().expect("name").to_string_lossy();
    put(target, &name, &bytes);
}

fn zip_of(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
    // A stored zip written by hand (local headers, central directory, end record), as numpy.savez
    // writes it; CRC-32 computed here so the seed needs no zip writer.
    fn crc32(data: &[u8]) -> u32 {
        let mut c = !0u32;
        for &b in data {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0xEDB8_8320
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in entries {
        let offset = out.len() as u32;
        let (crc, len, nlen) = (crc32(data), data.len() as u32, name.len() as u16);
        out.write_all(b"PK\x03\x04\x14\x00\x00\x00\x00\x00\x00\x00\x00\x00")
            .expect("vec");
        for v in [crc, len, len] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&nlen.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(data);
        central.extend_from_slice(b"PK\x01\x02\x14\x00\x14\x00\x00\x00\x00\x00\x00\x00\x00\x00");
        for v in [crc, len, len] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        central.extend_from_slice(&nlen.to_le_bytes());
        central.extend_from_slice(&[0; 12]);
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let cd_offset = out.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(b"PK\x05\x06\x00\x00\x00\x00");
    let n = entries.len() as u16;
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    out.extend_from_slice(&(central.len() as u32).to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out
}

fn main() {
    let r = "fuzz";
    msg("laser_scan", &f::laser_scan(r, 1, 16));
    msg("odometry", &f::odometry(r, 2));
    msg("pose_stamped", &f::pose_stamped(r, 3));
    msg("twist", &f::twist(r, 4));
    msg("clock", &f::clock(r, 5));
    msg("occupancy_grid", &f::occupancy_grid(r, 6));
    msg("occupancy_grid_delta", &f::occupancy_grid_delta(r, 7));
    msg("local_map", &f::local_map(r, 8, 10, 10));
    msg("pose_array", &f::pose_array(r, 9));
    msg("next_best_view", &f::next_best_view(r, 10));
    msg("path", &f::path(r, 11));
    msg("plan_request", &f::plan_request(r, 12));
    msg("plan_request_home", &f::plan_request_home(r, 17));
    msg("explore_request", &f::explore_request(r, 18));
    msg("tracker_status", &f::tracker_status(r, 13));
    msg("gain_swap_request", &f::gain_swap_request(r, 14));
    msg("gain_swap_ack", &f::gain_swap_ack(r, 15));
    msg("heartbeat", &f::heartbeat(r, 16));
    put(
        "snapshot",
        "occupancy_grid.bin",
        &encode(&f::occupancy_grid(r, 6)),
    );
    let (demo, _) = vantage_core::builtin::demo_maze().expect("the demo maze");
    let demo = vantage_runtime::convert::grid_to_msg(&demo.truth, r, 42, 3.5);
    put("snapshot", "demo_maze_grid.bin", &encode(&demo));

    copy(
        "map_yaml",
        "tests/fixtures/reference/demo_maze/demo_maze.yaml",
    );
    copy("map_yaml", "shared/core/worlds/demo_maze.yaml");
    put(
        "map_yaml",
        "map_saver.yaml",
        b"image: \"floor#2.pgm\"  # the image\nresolution: 0.050000\norigin: [-10.000000, -10.000000, 0.000000]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\nmode: scale\n",
    );
    put(
        "map_yaml",
        "block_lists.yaml",
        b"image: a.pgm\nresolution: 0.1\norigin:\n  - 1.5\n  - 2\n  - 0\nnegate: true\nmode: raw\n",
    );

    let mut g = vantage_core::OccupancyGrid::new(
        12,
        9,
        0.1,
        nalgebra::Point2::origin(),
        vantage_core::Cell::Free,
    );
    for x in 0..12 {
        g.set(x, 4, vantage_core::Cell::Occupied);
        g.set(x, 7, vantage_core::Cell::Unknown);
    }
    // The PNG and BMP seeds of map_image (grey8.png, grey_alpha.png, rgba.png, rgb24.bmp) are
    // hand-made minimal files (written with Python's zlib + struct), kept as they are.
    put(
        "map_image",
        "p5_8bit.pgm",
        &vantage_core::mapfile::pgm_bytes(&g),
    );
    put(
        "map_image",
        "p2_comment.pgm",
        b"P2\n# comment\n3 2\n255\n0 254 205\n100 0 255\n",
    );
    put(
        "map_image",
        "p5_16bit.pgm",
        b"P5\n2 2\n65535\n\xff\xff\x00\x00\x80\x00\x00\x80",
    );
    put(
        "text_grid",
        "small.txt",
        vantage_core::mapfile::text_grid(&g).as_bytes(),
    );
    put("text_grid", "mixed.txt", b"#.?\n...\n#?#\n");

    let f32s = vantage_learn::npy::encode(&[1.0f32, -2.5, 3.25, 0.0, 7.0, 1e-3], &[2, 3]);
    let u8s = vantage_learn::npy::encode(&[1u8, 2, 3, 4], &[4]);
    let u32s = vantage_learn::npy::encode(&[9u32, 70000], &[2, 1]);
    put("npy", "f4_2x3.npy", &f32s);
    put("npy", "u1_4.npy", &u8s);
    put("npy", "u4_2x1.npy", &u32s);
    put(
        "npz",
        "small.npz",
        &zip_of(&[("w.npy", f32s), ("b.npy", u8s)]),
    );
    copy(
        "npz",
        "tests/fixtures/reference/published_weights/gain_estimator.npz",
    );

    let (model, card) = vantage_fuzz::tiny_model();
    put("onnx", "tiny.onnx", model);
    copy("onnx", "models/published/gain_estimator.onnx");
    put("model_card", "tiny.card.json", card.to_json().as_bytes());
    copy("model_card", "models/published/gain_estimator.card.json");
    copy("model_card", "models/gain_cnn.card.json");

    copy("deploy_toml", "deploy/single-host.toml");
    copy("deploy_toml", "deploy/robot.toml");
    copy("deploy_toml", "deploy/laptop.toml");
    put(
        "deploy_toml",
        "defaults.toml",
        vantage_runtime::settings::RUNTIME_DEFAULTS_TOML.as_bytes(),
    );

    mcap_seeds();
}

/// Two recordings as `vantage up --record` writes them (the Foxglove SDK's MCAP writer, lz4
/// chunks): a small map, two scans and a status line; a status line alone.
fn mcap_seeds() {
    use vantage_record::{RecordOptions, Recorder};
    use vantage_ros2::msg as ros;
    let record = |name: &str, fill: &dyn Fn(&Recorder)| {
        let path = std::env::temp_dir().join(format!("vantage-seed-{}-{name}", std::process::id()));
        let r = Recorder::start(RecordOptions {
            mcap: Some(path.clone()),
            ..Default::default()
        })
        .expect("recorder");
        fill(&r);
        r.finish().expect("finish");
        put("mcap", name, &std::fs::read(&path).expect("recording"));
        std::fs::remove_file(&path).ok();
    };
    record("run.mcap", &|r| {
        let map = ros::OccupancyGrid {
            header: vantage_ros2::convert::header(0.5, "map"),
            info: ros::MapMetaData {
                resolution: 0.05,
                width: 8,
                height: 6,
                ..Default::default()
            },
            data: (0..48).map(|i| [-1i8, 0, 100][i % 3]).collect(),
        };
        r.log("/map", 0.5, &map);
        for k in 0..2 {
            let scan = ros::LaserScan {
                header: vantage_ros2::convert::header(0.6 + 0.2 * k as f64, "base_scan"),
                angle_min: 0.0,
                angle_max: 6.0,
                angle_increment: 1.0,
                range_min: 0.12,
                range_max: 3.5,
                ranges: vec![0.0, 0.5, 1.25, f32::INFINITY, 3.4, 2.0, 0.3],
                ..Default::default()
            };
            r.log("/scan", 0.6 + 0.2 * k as f64, &scan);
        }
        r.log_text("/vantage/status", 1.0, "{\"explored\":0.5}".into());
    });
    record("status.mcap", &|r| {
        r.log_text("/vantage/status", 0.0, "{}".into())
    });
}
