//! `vantage eval`: a protocol (methods × N × worlds × runs) from a TOML file, run in parallel on all
//! cores, deterministic per (world, method, N, run). Writes `runs.csv` (every run), `table.md` (mean ±
//! std per method and N, like the paper's Table II) and `progress_N<n>.svg` (explored % over time).

use crate::explore::{episode_config, Summary};
use crate::methods::{self, MethodOptions, ModelStore};
use crate::plot::{Chart, Series, Style};
use crate::worlds;
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use vantage_core::{run_episode, EpisodeResult, Preset};

/// Arguments of `vantage eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Protocol file (TOML): methods, samples, worlds, runs, preset, seed.
    pub protocol: PathBuf,
    /// Output folder for runs.csv, table.md and the plots.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// An evaluation protocol.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    /// Title for the reports.
    #[serde(default = "default_name")]
    pub name: String,
    /// Preset of every episode.
    #[serde(default = "default_preset")]
    pub preset: Preset,
    /// Robot profile (`paper`, `turtlebot3`, `turtlebot3-burger`, `turtlebot3-waffle`).
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Method names.
    pub methods: Vec<String>,
    /// Values of N.
    pub samples: Vec<usize>,
    /// World specs (`demo_maze`, `maze:3`, `cluttered:7`, `file.yaml`).
    pub worlds: Vec<String>,
    /// Runs per (world, method, N).
    pub runs: usize,
    /// Base seed; each run's seed is derived from it and (world, method, N, run).
    #[serde(default)]
    pub seed: u64,
    /// Override of the preset's time limit (s).
    pub time_limit_s: Option<f64>,
    /// Yaws per sampled position (orientation optimisation).
    #[serde(default = "one")]
    pub orientations: usize,
    /// Folder with the learned models (default: models/).
    pub models: Option<PathBuf>,
    /// Scale of the CVAE samplers' latent draws (1 = the prior N(0, I)).
    #[serde(default = "unit_scale")]
    pub latent_scale: f32,
}

fn unit_scale() -> f32 {
    1.0
}

fn default_name() -> String {
    "evaluation".into()
}
fn default_preset() -> Preset {
    Preset::Paper
}
fn default_robot() -> String {
    "paper".into()
}
fn one() -> usize {
    1
}

impl Protocol {
    /// Reads and checks a protocol file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read protocol {}", path.display()))?;
        let p: Protocol = toml::from_str(&text)
            .with_context(|| format!("protocol {} is not valid", path.display()))?;
        p.validate()
            .with_context(|| format!("protocol {}", path.display()))?;
        Ok(p)
    }

    fn validate(&self) -> Result<()> {
        if self.methods.is_empty()
            || self.samples.is_empty()
            || self.worlds.is_empty()
            || self.runs == 0
        {
            bail!("`methods`, `samples` and `worlds` must be non-empty and `runs` ≥ 1");
        }
        let store = ModelStore::default();
        for m in &self.methods {
            for &n in &self.samples {
                methods::build(m, n, &self.method_options(), &store)
                    .with_context(|| format!("method `{m}` with N = {n}"))?;
            }
        }
        Ok(())
    }

    fn method_options(&self) -> MethodOptions {
        MethodOptions {
            orientations: self.orientations,
            models_dir: self
                .models
                .clone()
                .unwrap_or_else(methods::default_models_dir),
            latent_scale: self.latent_scale,
        }
    }
}

/// One job of a protocol.
#[derive(Clone, Debug)]
struct Job {
    world: String,
    method: String,
    n: usize,
    run: usize,
    seed: u64,
}

/// Stable 64-bit FNV-1a, so run seeds never depend on the platform or the Rust version.
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

fn jobs(p: &Protocol) -> Vec<Job> {
    let mut out = Vec::new();
    for world in &p.worlds {
        for method in &p.methods {
            // Imitation has no N (one forward pass per step): it runs once, as N = 1.
            let mut ns: Vec<usize> = p
                .samples
                .iter()
                .map(|&n| methods::effective_n(method, n))
                .collect();
            ns.dedup();
            for n in ns {
                for run in 0..p.runs {
                    let seed = fnv1a(&format!("{}/{world}/{method}/{n}/{run}", p.seed));
                    out.push(Job {
                        world: world.clone(),
                        method: method.clone(),
                        n,
                        run,
                        seed,
                    });
                }
            }
        }
    }
    out
}

/// What a finished run keeps for the reports.
struct RunRecord {
    job: Job,
    summary: Summary,
    /// Explored fraction resampled every [`DT_S`] seconds.
    curve: Vec<f64>,
}

const DT_S: f64 = 15.0;

fn run_job(p: &Protocol, job: &Job, store: &ModelStore) -> Result<(EpisodeResult, f64)> {
    // Generated worlds in a protocol are named with their seed; the world seed never depends on the run.
    let (world, start) = worlds::resolve(&job.world, 0, None, None)?;
    let cfg = episode_config(
        p.preset,
        &p.robot,
        world.truth.resolution_m(),
        p.time_limit_s,
    )?;
    let mut planner = methods::build(&job.method, job.n, &p.method_options(), store)?;
    let t0 = Instant::now();
    let r = run_episode(
        &world,
        start,
        planner.as_mut(),
        &cfg,
        &mut ChaCha8Rng::seed_from_u64(job.seed),
        &mut |_| {},
    )?;
    Ok((r, t0.elapsed().as_secs_f64()))
}

/// Runs `vantage eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let protocol = Protocol::load(&args.protocol)?;
    let jobs = jobs(&protocol);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    let bar = ProgressBar::new(jobs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar.set_message(protocol.name.clone());
    let store = ModelStore::default();
    let results: Vec<Result<RunRecord>> = pool.install(|| {
        jobs.par_iter()
            .map(|job| {
                let (r, wall) = run_job(&protocol, job, &store).with_context(|| {
                    format!("{} / {} N={} run {}", job.world, job.method, job.n, job.run)
                })?;
                bar.inc(1);
                let horizon = protocol_horizon_s(&r);
                let curve = (0..=(horizon / DT_S) as usize)
                    .map(|k| r.fraction_at(k as f64 * DT_S))
                    .collect();
                Ok(RunRecord {
                    job: job.clone(),
                    summary: Summary::of(&r, job.n, job.seed, wall),
                    curve,
                })
            })
            .collect()
    });
    bar.finish_and_clear();
    let records: Vec<RunRecord> = results.into_iter().collect::<Result<_>>()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    write(&args.out.join("runs.csv"), &runs_csv(&records)?)?;
    let table = table_md(&protocol, &records);
    write(&args.out.join("table.md"), &table)?;
    for &n in &protocol.samples {
        write(
            &args.out.join(format!("progress_N{n}.svg")),
            &progress_chart(&protocol, &records, n).to_svg(),
        )?;
    }
    write(
        &args.out.join("pareto.svg"),
        &pareto_chart(&protocol, &records).to_svg(),
    )?;
    println!("{table}");
    println!(
        "wrote {}/runs.csv, table.md, progress_N*.svg, pareto.svg",
        args.out.display()
    );
    Ok(())
}

fn protocol_horizon_s(r: &EpisodeResult) -> f64 {
    r.config.time_limit_s.max(r.end_time_s)
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |x| format!("{x:.3}"))
}

/// The columns of `runs.csv`, one row per run.
const RUNS_CSV_COLUMNS: [&str; 22] = [
    "world",
    "method",
    "samples",
    "run",
    "seed",
    "end_reason",
    "explored_fraction",
    "time_to_90_s",
    "time_to_95_s",
    "time_to_99_s",
    "time_to_complete_s",
    "end_time_s",
    "distance_m",
    "distance_vox",
    "local_steps",
    "global_minimum",
    "global_stuck",
    "global_failed",
    "mean_plan_ms",
    "mean_true_utility",
    "collisions",
    "wall_s",
];

/// `runs.csv` (RFC 4180 quoting by the `csv` crate: a world given as a file path may hold commas).
fn runs_csv(records: &[RunRecord]) -> Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(RUNS_CSV_COLUMNS)?;
    for r in records {
        let m = &r.summary;
        w.write_record([
            r.job.world.clone(),
            r.job.method.clone(),
            r.job.n.to_string(),
            r.job.run.to_string(),
            r.job.seed.to_string(),
            format!("{:?}", m.end_reason),
            format!("{:.5}", m.explored_fraction),
            opt(m.time_to_90_s),
            opt(m.time_to_95_s),
            opt(m.time_to_99_s),
            opt(m.time_to_complete_s),
            format!("{:.3}", m.end_time_s),
            format!("{:.3}", m.distance_m),
            format!("{:.1}", m.distance_vox),
            m.local_steps.to_string(),
            m.global_calls.minimum.to_string(),
            m.global_calls.stuck.to_string(),
            m.global_calls.failed.to_string(),
            format!("{:.5}", m.mean_plan_ms),
            format!("{:.4}", m.mean_true_utility),
            m.collisions.to_string(),
            format!("{:.4}", m.wall_s),
        ])?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| anyhow::anyhow!("runs.csv: {e}"))?;
    Ok(String::from_utf8(bytes)?)
}

/// Mean and sample standard deviation.
pub fn mean_std(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    Some((mean, var.sqrt()))
}

fn pm(v: &[f64], scale: f64, digits: usize) -> String {
    mean_std(v).map_or_else(
        || "–".into(),
        |(m, s)| format!("{:.*} ± {:.*}", digits, m * scale, digits, s * scale),
    )
}

fn table_md(p: &Protocol, records: &[RunRecord]) -> String {
    let mut groups: BTreeMap<(usize, usize), Vec<&RunRecord>> = BTreeMap::new();
    for r in records {
        let mi = p
            .methods
            .iter()
            .position(|m| *m == r.job.method)
            .unwrap_or(0);
        groups.entry((r.job.n, mi)).or_default().push(r);
    }
    let mut s = format!(
        "## {}\n\nPreset `{:?}`, robot `{}`, worlds: {}, {} runs each. Time and distance over completed runs; true utility = mean over steps of the chosen view's ray-cast gain / time to reach it (the paper's Table I).\n\n",
        p.name,
        p.preset,
        p.robot,
        p.worlds.join(", "),
        p.runs
    );
    s.push_str("| method | N | complete | time to complete [min] | distance [m] | distance [vox] | t90 [min] | explored [%] | compute / step [ms] | true utility [cells/s] |\n");
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for ((n, mi), rs) in &groups {
        let done: Vec<&&RunRecord> = rs
            .iter()
            .filter(|r| r.summary.time_to_complete_s.is_some())
            .collect();
        let ttc: Vec<f64> = done
            .iter()
            .filter_map(|r| r.summary.time_to_complete_s)
            .collect();
        let dist: Vec<f64> = done.iter().map(|r| r.summary.distance_m).collect();
        let vox: Vec<f64> = done.iter().map(|r| r.summary.distance_vox).collect();
        let t90: Vec<f64> = rs.iter().filter_map(|r| r.summary.time_to_90_s).collect();
        let expl: Vec<f64> = rs.iter().map(|r| r.summary.explored_fraction).collect();
        let plan: Vec<f64> = rs.iter().map(|r| r.summary.mean_plan_ms).collect();
        let utility: Vec<f64> = rs.iter().map(|r| r.summary.mean_true_utility).collect();
        let _ = writeln!(
            s,
            "| {} | {} | {}/{} | {} | {} | {} | {} | {} | {} | {} |",
            p.methods[*mi],
            n,
            done.len(),
            rs.len(),
            pm(&ttc, 1.0 / 60.0, 1),
            pm(&dist, 1.0, 0),
            pm(&vox, 1.0, 0),
            pm(&t90, 1.0 / 60.0, 1),
            pm(&expl, 100.0, 1),
            pm(&plan, 1.0, 3),
            pm(&utility, 1.0, 1)
        );
    }
    s
}

fn progress_chart(p: &Protocol, records: &[RunRecord], n: usize) -> Chart {
    let series = p
        .methods
        .iter()
        .filter_map(|m| {
            let n = methods::effective_n(m, n);
            let curves: Vec<&Vec<f64>> = records
                .iter()
                .filter(|r| r.job.method == *m && r.job.n == n)
                .map(|r| &r.curve)
                .collect();
            let len = curves.iter().map(|c| c.len()).max()?;
            let mut points = Vec::with_capacity(len);
            let mut band = Vec::with_capacity(len);
            for k in 0..len {
                // Runs that ended earlier hold their last value (the authors' `continue_completed_runs`).
                let vals: Vec<f64> = curves
                    .iter()
                    .map(|c| 100.0 * c.get(k).or(c.last()).copied().unwrap_or(0.0))
                    .collect();
                let (mean, std) = mean_std(&vals)?;
                let t = k as f64 * DT_S / 60.0;
                points.push((t, mean));
                band.push((t, mean - std, mean + std));
            }
            Some(Series {
                name: m.clone(),
                points,
                band,
                style: Style::Line,
            })
        })
        .collect();
    Chart {
        title: format!("{} — N = {n}", p.name),
        x_label: "time [min]".into(),
        y_label: "explored [%]".into(),
        series,
    }
}

/// Compute against performance: one point per (method, N) at (mean compute per step, mean time to 90 %).
fn pareto_chart(p: &Protocol, records: &[RunRecord]) -> Chart {
    let series = p
        .methods
        .iter()
        .map(|m| {
            let points = p
                .samples
                .iter()
                .filter_map(|&n| {
                    let rs: Vec<&RunRecord> = records
                        .iter()
                        .filter(|r| r.job.method == *m && r.job.n == n)
                        .collect();
                    let plan: Vec<f64> = rs.iter().map(|r| r.summary.mean_plan_ms).collect();
                    let t90: Vec<f64> = rs.iter().filter_map(|r| r.summary.time_to_90_s).collect();
                    Some((mean_std(&plan)?.0, mean_std(&t90)?.0 / 60.0))
                })
                .collect();
            Series {
                name: m.clone(),
                points,
                band: Vec::new(),
                style: Style::Points,
            }
        })
        .collect();
    Chart {
        title: format!("{} — compute vs. time to 90 % (one point per N)", p.name),
        x_label: "mean compute per local step [ms]".into(),
        y_label: "time to 90 % explored [min]".into(),
        series,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_stable_and_distinct_per_job() {
        let p: Protocol = toml::from_str(
            "methods=['uniform','nbvp']\nsamples=[1,5]\nworlds=['demo_maze']\nruns=3\n",
        )
        .unwrap();
        let a = jobs(&p);
        assert_eq!(a.len(), 12);
        let mut seeds: Vec<u64> = a.iter().map(|j| j.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        assert_eq!(seeds.len(), 12);
        assert_eq!(fnv1a("a"), 0xaf63_dc4c_8601_ec8c, "FNV-1a reference value");
    }

    #[test]
    fn bad_protocols_are_refused_with_the_reason() {
        let p: Protocol =
            toml::from_str("methods=['uniform']\nsamples=[0]\nworlds=['demo_maze']\nruns=1\n")
                .unwrap();
        assert!(format!("{:#}", p.validate().unwrap_err()).contains("at least 1"));
        let e = toml::from_str::<Protocol>(
            "methods=['uniform']\nsamples=[1]\nworlds=['demo_maze']\nruns=1\nbogus=3\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("bogus"), "{e}");
    }

    #[test]
    fn mean_std_is_the_sample_std() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]).unwrap();
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert!(mean_std(&[]).is_none());
    }
}
