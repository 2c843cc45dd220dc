//! Runs the corpus replay of `vantage-fuzz` (seeds + deterministic mutations, no coverage
//! feedback) for many inputs per target and prints executions and seconds per target:
//! `cargo run --release --example replay_many -- [MUTATIONS] [target...]`.

use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args
        .first()
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let names: Vec<&str> = args.iter().skip(1).map(String::as_str).collect();
    for t in vantage_fuzz::TARGETS {
        if !names.is_empty() && !names.contains(&t.name) {
            continue;
        }
        let seeds = vantage_fuzz::seeds(t.name).expect("seed corpus");
        let t0 = Instant::now();
        let r = vantage_fuzz::replay(*t, &seeds, n, 1, None);
        let s = t0.elapsed().as_secs_f64();
        match r {
            Ok(stats) => println!(
                "{} seeds={} executions={} secs={s:.1}",
                t.name,
                stats.seeds,
                stats.seeds + stats.mutations
            ),
            Err(e) => println!("{} FAILED after {s:.1} s: {e}", t.name),
        }
    }
}
