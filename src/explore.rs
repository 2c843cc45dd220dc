//! `vantage explore`: one episode, a printed summary (or one JSON object), and a result folder with
//! `metrics.json` and `map.png`.

use crate::methods::{self, MethodOptions};
use crate::{record, render, worlds};
use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use vantage_core::motion::RobotProfile;
use vantage_core::{run_episode, EpisodeConfig, EpisodeResult, Preset};

/// Simulated seconds per wall-clock second of a live-viewed episode (`--view` without `--pace`).
const DEFAULT_VIEW_PACE: f64 = 10.0;

/// Arguments of `vantage explore`.
#[derive(Args, Debug)]
pub struct ExploreArgs {
    /// World: demo_maze (the authors' world), maze[:SEED], cluttered[:SEED], building[:SEED] (a 20 m
    /// office floor at 0.05 m) or a map_server FILE.yaml.
    #[arg(long, default_value = "demo_maze")]
    pub world: String,
    /// Local planner: uniform, nbvp, cvae, cvae-g, cvae-gj, cvae-gcnn, uniform-g, uniform-gcnn, imitation.
    #[arg(long, default_value = "uniform")]
    pub planner: String,
    /// Samples per planning step (N).
    #[arg(long, default_value_t = 10)]
    pub samples: usize,
    /// Seed of every random draw (and of generated worlds without their own seed).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// `paper` reproduces the authors' code (teleporting global moves, voxel distances); `default`
    /// drives every path.
    #[arg(long, default_value = "default")]
    pub preset: Preset,
    /// Robot profile: paper (a point, 1 m/s, 90°, 5 m), turtlebot3 (the paper's real robot: a
    /// point, 0.08 m/s, 87°, 2.5 m), turtlebot3-burger (r 0.105 m, 0.22 m/s, 360° lidar 3.5 m) or
    /// turtlebot3-waffle (r 0.22 m, 0.26 m/s, 360° lidar 3.5 m).
    #[arg(long, default_value = "paper")]
    pub robot: String,
    /// Planning resolution of a map-file world, metres a cell: a whole multiple of the map's own
    /// (e.g. 0.2 for a 0.05 m SLAM map); each planning cell is occupied if any of its map cells is.
    /// Default: the map's own resolution.
    #[arg(long, allow_negative_numbers = true)]
    pub resolution: Option<f64>,
    /// Start pose X,Y,YAW in the map frame (metres, metres, radians).
    #[arg(long, value_parser = worlds::parse_start, allow_hyphen_values = true)]
    pub start: Option<[f64; 3]>,
    /// Yaws tried per sampled position (orientation optimisation; 1 = off, as in the paper's evaluation).
    #[arg(long, default_value_t = 1)]
    pub orientations: usize,
    /// Override the preset's time limit (seconds of simulated time).
    #[arg(long, allow_negative_numbers = true)]
    pub time_limit_s: Option<f64>,
    /// Folder with the learned models (default: models/).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Scale of the CVAE samplers' latent draws, z ~ N(0, scale² I) (1 = the prior; > 1 spreads the
    /// samples).
    #[arg(long, default_value_t = 1.0)]
    pub latent_scale: f32,
    /// Folder for metrics.json and map.png.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Record the episode as an MCAP file of ROS 2 messages (map, odometry, scans, TF,
    /// candidates, next-best view, global path, status), stamped with simulated time; `ros2 bag
    /// play`, Foxglove and `vantage replay` open it.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the episode live to Foxglove (WebSocket) on HOST:PORT (default 127.0.0.1:8765,
    /// loopback only; port 0 picks one). Paces the episode (see --pace).
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = vantage_record::DEFAULT_VIEW)]
    pub view: Option<String>,
    /// Run at most this many simulated seconds per wall-clock second (default: 10 with --view,
    /// as fast as it goes without).
    #[arg(long, value_name = "FACTOR")]
    pub pace: Option<f64>,
}

/// The headline numbers of one episode (the `--json` object, a CSV row, the top of metrics.json).
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// World name.
    pub world: String,
    /// Method name.
    pub method: String,
    /// Samples per step (N).
    pub samples: usize,
    /// Seed.
    pub seed: u64,
    /// Preset.
    pub preset: Preset,
    /// Why the episode ended.
    pub end_reason: vantage_core::EndReason,
    /// Known / explorable cells at the end.
    pub explored_fraction: f64,
    /// Explorable cells from the start.
    pub explorable_cells: usize,
    /// Time to 90 % explored (s).
    pub time_to_90_s: Option<f64>,
    /// Time to 95 % explored (s).
    pub time_to_95_s: Option<f64>,
    /// Time to 99 % explored (s).
    pub time_to_99_s: Option<f64>,
    /// Time to complete exploration (s), null if not complete.
    pub time_to_complete_s: Option<f64>,
    /// Simulated time at the end (s).
    pub end_time_s: f64,
    /// Travelled distance (m).
    pub distance_m: f64,
    /// Travelled distance (voxels, the authors' unit).
    pub distance_vox: f64,
    /// Executed local moves.
    pub local_steps: usize,
    /// Global planner calls by reason.
    pub global_calls: vantage_core::episode::GlobalCalls,
    /// Mean wall-clock compute per local planning step (ms).
    pub mean_plan_ms: f64,
    /// Mean true utility of the chosen actions (ray-cast cells / s).
    pub mean_true_utility: f64,
    /// Moves refused for crossing an obstacle (0 expected).
    pub collisions: usize,
    /// Wall-clock time of the whole episode (s).
    pub wall_s: f64,
}

impl Summary {
    /// The summary of `r`.
    pub fn of(r: &EpisodeResult, samples: usize, seed: u64, wall_s: f64) -> Self {
        Self {
            world: r.world.clone(),
            method: r.method.clone(),
            samples,
            seed,
            preset: r.config.preset,
            end_reason: r.end_reason,
            explored_fraction: r.explored_fraction(),
            explorable_cells: r.explorable_cells,
            time_to_90_s: r.time_to_fraction(0.90),
            time_to_95_s: r.time_to_fraction(0.95),
            time_to_99_s: r.time_to_fraction(0.99),
            time_to_complete_s: r.time_to_complete_s(),
            end_time_s: r.end_time_s,
            distance_m: r.distance_m(),
            distance_vox: r.distance_vox,
            local_steps: r.local_steps,
            global_calls: r.global_calls,
            mean_plan_ms: r.mean_plan_ms(),
            mean_true_utility: r.mean_true_utility(),
            collisions: r.collisions,
            wall_s,
        }
    }
}

/// Builds the episode config of a preset, robot profile and optional time limit.
pub fn episode_config(
    preset: Preset,
    robot: &str,
    resolution_m: f64,
    time_limit_s: Option<f64>,
) -> Result<EpisodeConfig> {
    let profile = RobotProfile::by_name(robot)
        .with_context(|| format!("unknown robot profile `{robot}` ({})", RobotProfile::NAMES))?;
    let mut cfg = EpisodeConfig::preset(preset, resolution_m).with_robot(profile, resolution_m);
    if let Some(t) = time_limit_s {
        cfg.time_limit_s = t;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Runs `vantage explore`.
pub fn run(args: ExploreArgs) -> Result<()> {
    let (world, start) = worlds::resolve(&args.world, args.seed, args.start, args.resolution)?;
    let cfg = episode_config(
        args.preset,
        &args.robot,
        world.truth.resolution_m(),
        args.time_limit_s,
    )?;
    let options = MethodOptions {
        orientations: args.orientations,
        models_dir: args
            .models
            .clone()
            .unwrap_or_else(methods::default_models_dir),
        latent_scale: args.latent_scale,
    };
    let samples = methods::effective_n(&args.planner, args.samples);
    let mut planner = methods::build(
        &args.planner,
        samples,
        &options,
        &methods::ModelStore::default(),
    )?;
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {percent:>3}% explored")
            .expect("static template")
            .progress_chars("=> "),
    );
    if args.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_message(format!("{} N={samples} on {}", planner.name(), world.name));
    let pace = match (args.pace, &args.view) {
        (Some(p), _) if !(p.is_finite() && p > 0.0) => {
            anyhow::bail!("--pace {p}: expected a positive factor (simulated seconds per second)")
        }
        (Some(p), _) => Some(p),
        (None, Some(_)) => Some(DEFAULT_VIEW_PACE),
        (None, None) => None,
    };
    let recorder = record::start(args.record.clone(), args.view.as_deref())?;
    let run_info = serde_json::json!({
        "world": world.name, "method": planner.name(), "samples": samples, "seed": args.seed,
        "preset": args.preset, "robot": args.robot, "resolution_m": world.truth.resolution_m(),
    });
    let mut lab = recorder
        .as_ref()
        .map(|r| record::LabRecorder::new(r, &world, &cfg, run_info));
    let t0 = Instant::now();
    let result = run_episode(
        &world,
        start,
        planner.as_mut(),
        &cfg,
        &mut ChaCha8Rng::seed_from_u64(args.seed),
        &mut |p| {
            bar.set_position((p.fraction.min(1.0) * 1000.0) as u64);
            if let Some(lab) = lab.as_mut() {
                lab.observe(&p);
            }
            if let Some(pace) = pace {
                record::pace(t0, p.time_s, pace);
            }
        },
    )?;
    bar.finish_and_clear();
    let summary = Summary::of(&result, samples, args.seed, t0.elapsed().as_secs_f64());
    if let Some(lab) = &lab {
        lab.finish(result.end_time_s, &summary);
    }
    drop(lab);
    if let Some(dir) = &args.out {
        write_result_folder(dir, &summary, &result, &world)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print_summary(&summary);
        if let Some(dir) = &args.out {
            println!(
                "  wrote        {}/metrics.json, {}/map.png",
                dir.display(),
                dir.display()
            );
        }
    }
    // Closed after the result folder is written: a recording that fails to close loses nothing
    // else.
    if let Some(r) = recorder {
        let stats = r.finish()?;
        eprintln!("{}", record::describe(&stats, args.record.as_deref()));
    }
    Ok(())
}

fn minutes(t: Option<f64>) -> String {
    t.map_or_else(|| "–".to_string(), |s| format!("{:.1} min", s / 60.0))
}

fn print_summary(s: &Summary) {
    println!(
        "{} N={} on {} ({:?} preset, seed {})",
        s.method, s.samples, s.world, s.preset, s.seed
    );
    println!(
        "  end          {:?} at {:.1} min simulated ({:.2} s wall)",
        s.end_reason,
        s.end_time_s / 60.0,
        s.wall_s
    );
    println!(
        "  explored     {:.1} % of {} cells",
        100.0 * s.explored_fraction,
        s.explorable_cells
    );
    println!(
        "  time to      90 %: {}, 95 %: {}, 99 %: {}, complete: {}",
        minutes(s.time_to_90_s),
        minutes(s.time_to_95_s),
        minutes(s.time_to_99_s),
        minutes(s.time_to_complete_s)
    );
    println!(
        "  distance     {:.1} m ({:.0} voxels)",
        s.distance_m, s.distance_vox
    );
    println!(
        "  steps        {} local, global calls: {} minimum / {} stuck / {} failed",
        s.local_steps, s.global_calls.minimum, s.global_calls.stuck, s.global_calls.failed
    );
    println!(
        "  compute      {:.3} ms per local step (mean)",
        s.mean_plan_ms
    );
    println!("  collisions   {}", s.collisions);
}

#[derive(Serialize)]
struct Metrics<'a> {
    summary: &'a Summary,
    /// (simulated time s, explored fraction) per loop iteration.
    progress: Vec<(f64, f64)>,
    plan_ms: &'a [f64],
    true_utility: &'a [f64],
    trajectory_m: Vec<(f64, f64, f64, bool)>,
    config: &'a EpisodeConfig,
}

/// Writes `metrics.json` and `map.png` into `dir` (created if needed).
pub fn write_result_folder(
    dir: &std::path::Path,
    summary: &Summary,
    r: &EpisodeResult,
    world: &vantage_core::World,
) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let total = r.explorable_cells.max(1) as f64;
    let metrics = Metrics {
        summary,
        progress: r
            .series
            .iter()
            .map(|p| (p.time_s, p.known_cells as f64 / total))
            .collect(),
        plan_ms: &r.plan_ms,
        true_utility: &r.true_utility,
        trajectory_m: r
            .trajectory
            .iter()
            .map(|t| {
                let iso = r.final_map.map_pose_from_grid(&t.pose);
                (
                    iso.translation.x,
                    iso.translation.y,
                    iso.rotation.angle(),
                    t.teleported,
                )
            })
            .collect(),
        config: &r.config,
    };
    let path = dir.join("metrics.json");
    std::fs::write(&path, serde_json::to_string_pretty(&metrics)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let png = render::render_episode(r, &world.truth);
    let path = dir.join("map.png");
    png.save(&path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
