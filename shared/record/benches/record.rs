//! What recording costs the thread that produces the messages: one `Recorder::log` (CDR encode and
//! a queue hand-off) of a 0.05 m building map (400 × 400 cells), a 0.2 m maze map (100 × 100) and
//! an odometry message, with the recorder thread writing an lz4-chunked MCAP file behind it.
//!
//! `cargo bench -p vantage-record --bench record`
#![allow(missing_docs)] // criterion_group! makes an undocumented function

use criterion::{criterion_group, criterion_main, Criterion};
use vantage_record::{RecordOptions, Recorder};
use vantage_ros2::msg as ros;

fn grid(n: u32) -> ros::OccupancyGrid {
    ros::OccupancyGrid {
        header: vantage_ros2::convert::header(1.0, "map"),
        info: ros::MapMetaData {
            resolution: 0.05,
            width: n,
            height: n,
            ..Default::default()
        },
        data: (0..n * n)
            .map(|i| {
                if i % 7 == 0 {
                    100
                } else if i % 3 == 0 {
                    -1
                } else {
                    0
                }
            })
            .collect(),
    }
}

fn bench(c: &mut Criterion) {
    let path = std::env::temp_dir().join(format!("vantage-bench-{}.mcap", std::process::id()));
    // Lossless: every iteration is measured with the writer keeping up (the lab's mode); the
    // runtime's mode only differs when the queue is full, and then returns at once.
    let recorder = Recorder::start(RecordOptions {
        mcap: Some(path.clone()),
        lossless: true,
        ..Default::default()
    })
    .expect("recorder");
    let (building, maze) = (grid(400), grid(100));
    let odom = ros::Odometry::default();
    let mut t = 0.0;
    let mut g = c.benchmark_group("recorder_log");
    g.bench_function("map_400x400", |b| {
        b.iter(|| {
            t += 0.1;
            recorder.log("/map", t, &building)
        })
    });
    g.bench_function("map_100x100", |b| {
        b.iter(|| {
            t += 0.1;
            recorder.log("/map", t, &maze)
        })
    });
    g.bench_function("odometry", |b| {
        b.iter(|| {
            t += 0.1;
            recorder.log("/odom", t, &odom)
        })
    });
    g.finish();
    let stats = recorder.finish().expect("finish");
    eprintln!(
        "wrote {} messages ({:.0} MB CDR), {} dropped",
        stats.messages,
        stats.bytes as f64 / 1e6,
        stats.dropped
    );
    std::fs::remove_file(&path).ok();
}

criterion_group!(benches, bench);
criterion_main!(benches);
