//! Makes a dataset (or one shard) and reports the throughput; the `vantage dataset` command wraps the
//! same library call.
//!
//! `cargo run --release -p vantage-train --example make_dataset -- OUT.npz WORLDS [MAPS_PER_WORLD] [SHARD i/n]`

use std::time::Instant;
use vantage_train::dataset::{generate, Compression, DatasetConfig, Shard};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args
        .first()
        .ok_or("usage: make_dataset OUT.npz WORLDS [MAPS_PER_WORLD] [i/n]")?;
    let worlds: u32 = args.get(1).map_or(Ok(100), |s| s.parse())?;
    let maps: usize = args.get(2).map_or(Ok(1), |s| s.parse())?;
    let shard = args.get(3).map_or(Ok(Shard::WHOLE), |s| Shard::parse(s))?;
    let config = DatasetConfig {
        worlds,
        maps_per_world: maps,
        ..DatasetConfig::default()
    };
    let total = shard.world_indices(worlds).count();
    let t0 = Instant::now();
    let mut ds = generate(&config, shard, &|done| {
        if done % 50 == 0 || done == total {
            eprintln!("{done}/{total} worlds");
        }
    })?;
    let gen_s = t0.elapsed().as_secs_f64();
    ds.header.command = format!("make_dataset {}", args.join(" "));
    let t1 = Instant::now();
    ds.write(out.as_ref(), Compression::Deflate)?;
    let write_s = t1.elapsed().as_secs_f64();
    let c = ds.header.counts;
    println!(
        "{} rows ({} chosen, {} negatives, {} maps, {} worlds, {} skipped) in {gen_s:.1} s: {:.0} rows/s, {:.0} chosen/s, {:.2} worlds/s on {} threads; written in {write_s:.1} s",
        c.rows,
        c.chosen,
        c.negatives,
        c.maps,
        c.worlds,
        ds.header.skipped.len(),
        c.rows as f64 / gen_s,
        c.chosen as f64 / gen_s,
        total as f64 / gen_s,
        rayon::current_num_threads()
    );
    Ok(())
}
