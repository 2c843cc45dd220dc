//! `vantage soak`: many seeded lab episodes across mazes, cluttered worlds and map files, each
//! checked for panics (caught per episode, reported with its seed), collisions (the simulator's
//! count and an independent audit of the driven trajectory against the ground truth,
//! `vantage_core::audit`), a reported distance equal to the driven length, and an explored
//! fraction ≤ 1. Prints a summary (or JSON) and fails when any episode broke a rule.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use vantage_core::audit::audit_trajectory;
use vantage_core::builtin::generated;
use vantage_core::planner::nbvp::NbvpPlanner;
use vantage_core::planner::{LocalPlanner, SamplingPlanner};
use vantage_core::{run_episode, EndReason, EpisodeConfig, Preset, World};

/// Arguments of `vantage soak`.
#[derive(Args, Debug)]
pub struct SoakArgs {
    /// Episodes to run (worlds, planners and seeds cycle through the list in the module doc).
    #[arg(long, default_value_t = 1000)]
    pub episodes: usize,
    /// Seed from which every episode's seed is derived.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Map_server maps to include (repeatable); default: the repository's demo maze map file.
    #[arg(long = "map")]
    pub maps: Vec<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// One episode of the soak: what it ran and what went wrong (empty `problems`: clean).
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeReport {
    /// Index in the soak.
    pub index: usize,
    /// World spec (`maze:SEED`, `cluttered:SEED` or the map file).
    pub world: String,
    /// Planner and N.
    pub planner: String,
    /// The episode's RNG seed (start draw and planner).
    pub seed: u64,
    /// How it ended (`None` if it did not finish).
    pub end: Option<String>,
    /// Explored fraction at the end.
    pub explored: f64,
    /// Driven segments the audit checked.
    pub segments: usize,
    /// Everything wrong: a panic, an error, a collision, an audit violation.
    pub problems: Vec<String>,
}

/// The whole soak.
#[derive(Clone, Debug, Serialize)]
pub struct SoakSummary {
    /// Episodes run.
    pub episodes: usize,
    /// The base seed.
    pub seed: u64,
    /// Episodes per world family (maze, cluttered, map file).
    pub by_world: [usize; 3],
    /// Episodes that ended complete.
    pub complete: usize,
    /// Episodes that panicked.
    pub panics: usize,
    /// Collisions: refused moves counted by the simulator plus audit violations.
    pub collisions: usize,
    /// Driven segments audited.
    pub segments: usize,
    /// Smallest explored fraction of a completed episode, and the largest of all.
    pub explored_min_complete: f64,
    /// Largest explored fraction (must be ≤ 1).
    pub explored_max: f64,
    /// Wall-clock seconds.
    pub wall_s: f64,
    /// The episodes with a problem.
    pub failures: Vec<EpisodeReport>,
}

/// SplitMix64 of `base` and `i`: independent episode seeds from one base seed.
fn episode_seed(base: u64, i: usize) -> u64 {
    let mut z = base ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// World family and planner of episode `i`: worlds cycle maze → cluttered → map file, planners
/// uniform N = 5, 10, 20 with RH-NBVP (N = 5) every fifth episode.
fn plan_of(i: usize) -> (usize, &'static str, usize) {
    let family = i % 3;
    if i % 5 == 4 {
        (family, "nbvp", 5)
    } else {
        (family, "uniform", [5, 10, 20][(i / 3) % 3])
    }
}

fn run_one(i: usize, base: u64, maps: &[(String, World)]) -> EpisodeReport {
    let seed = episode_seed(base, i);
    let (family, planner_name, n) = plan_of(i);
    let world_seed = seed % 100_000;
    let world_name = match family {
        0 => format!("maze:{world_seed}"),
        1 => format!("cluttered:{world_seed}"),
        _ => maps[i / 3 % maps.len()].0.clone(),
    };
    let mut report = EpisodeReport {
        index: i,
        world: world_name,
        planner: format!("{planner_name} N={n}"),
        seed,
        end: None,
        explored: 0.0,
        segments: 0,
        problems: Vec::new(),
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<_> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (world, start) = match family {
            0 => generated("maze", world_seed)?,
            1 => generated("cluttered", world_seed)?,
            _ => {
                let w = maps[i / 3 % maps.len()].1.clone();
                let s = w.draw_start(&mut rng)?;
                (w, s)
            }
        };
        let cfg = EpisodeConfig::preset(Preset::Default, world.truth.resolution_m());
        let mut planner: Box<dyn LocalPlanner> = match planner_name {
            "nbvp" => Box::new(NbvpPlanner::new(n)),
            _ => Box::new(SamplingPlanner::uniform(n)),
        };
        let r = run_episode(&world, start, planner.as_mut(), &cfg, &mut rng, &mut |_| {})?;
        Ok((world, r))
    }));
    match outcome {
        Err(p) => {
            let msg = vantage_core::panic_message(&*p).unwrap_or_default();
            report.problems.push(format!("panicked: {msg}"));
        }
        Ok(Err(e)) => report.problems.push(format!("error: {e:#}")),
        Ok(Ok((world, r))) => {
            report.end = Some(format!("{:?}", r.end_reason));
            report.explored = r.explored_fraction();
            let audit = audit_trajectory(&world.truth, &r);
            report.segments = audit.segments;
            if r.collisions > 0 {
                report
                    .problems
                    .push(format!("{} moves refused as collisions", r.collisions));
            }
            for v in audit.violations.iter().take(3) {
                report
                    .problems
                    .push(format!("collision at point {}: {}", v.index, v.problem));
            }
            if (audit.driven_vox - r.distance_vox).abs() > 1e-6 * r.distance_vox.max(1.0) {
                report.problems.push(format!(
                    "reports {} vox driven, the trajectory is {} vox",
                    r.distance_vox, audit.driven_vox
                ));
            }
            if report.explored > 1.0 {
                report
                    .problems
                    .push(format!("explored fraction {} > 1", report.explored));
            }
        }
    }
    report
}

/// Runs the soak (in parallel; the result does not depend on the thread count).
pub fn soak(episodes: usize, seed: u64, maps: &[PathBuf]) -> Result<SoakSummary> {
    let maps: Vec<(String, World)> = maps
        .iter()
        .map(|p| {
            World::from_map_file(p)
                .with_context(|| format!("soak map {}", p.display()))
                .map(|w| (p.display().to_string(), w))
        })
        .collect::<Result<_>>()?;
    if maps.is_empty() {
        bail!("the soak needs at least one map file (--map FILE.yaml)");
    }
    let t0 = Instant::now();
    let reports: Vec<EpisodeReport> = (0..episodes)
        .into_par_iter()
        .map(|i| run_one(i, seed, &maps))
        .collect();
    let mut by_world = [0; 3];
    for i in 0..episodes {
        by_world[plan_of(i).0] += 1;
    }
    let complete: Vec<&EpisodeReport> = reports
        .iter()
        .filter(|r| r.end.as_deref() == Some(&format!("{:?}", EndReason::Complete)))
        .collect();
    Ok(SoakSummary {
        episodes,
        seed,
        by_world,
        complete: complete.len(),
        panics: reports
            .iter()
            .filter(|r| r.problems.iter().any(|p| p.starts_with("panicked")))
            .count(),
        collisions: reports
            .iter()
            .flat_map(|r| &r.problems)
            .filter(|p| p.starts_with("collision") || p.contains("refused as collisions"))
            .count(),
        segments: reports.iter().map(|r| r.segments).sum(),
        explored_min_complete: complete.iter().map(|r| r.explored).fold(1.0, f64::min),
        explored_max: reports.iter().map(|r| r.explored).fold(0.0, f64::max),
        wall_s: t0.elapsed().as_secs_f64(),
        failures: reports
            .into_iter()
            .filter(|r| !r.problems.is_empty())
            .collect(),
    })
}

/// Runs `vantage soak`.
pub fn run(args: SoakArgs) -> Result<()> {
    let maps = if args.maps.is_empty() {
        vec![PathBuf::from("shared/core/worlds/demo_maze.yaml")]
    } else {
        args.maps
    };
    let s = soak(args.episodes, args.seed, &maps)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "soak: {} episodes (seed {}) — {} maze, {} cluttered, {} on map files",
            s.episodes, s.seed, s.by_world[0], s.by_world[1], s.by_world[2]
        );
        println!(
            "  complete     {} of {}; explored ≥ {:.4} when complete, ≤ {:.4} always",
            s.complete, s.episodes, s.explored_min_complete, s.explored_max
        );
        println!(
            "  panics       {}\n  collisions   {} ({} driven segments audited against the ground truth)",
            s.panics, s.collisions, s.segments
        );
        println!("  wall         {:.1} s", s.wall_s);
        for f in &s.failures {
            println!(
                "  FAILED #{} {} {} seed {}: {}",
                f.index,
                f.world,
                f.planner,
                f.seed,
                f.problems.join("; ")
            );
        }
    }
    if !s.failures.is_empty() {
        bail!(
            "{} of {} soak episodes broke a rule (first: #{} seed {})",
            s.failures.len(),
            s.episodes,
            s.failures[0].index,
            s.failures[0].seed
        );
    }
    Ok(())
}
