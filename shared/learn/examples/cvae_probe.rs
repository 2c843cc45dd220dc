//! Diagnoses a CVAE decoder against uniform sampling on the states of real episodes: drives a Uniform
//! N=10 episode on held-out mazes and, at every local step, compares what one feasible sample of each
//! sampler is worth (ray-cast gain, time, utility = gain / time) and how often samples are feasible.
//!
//! `cargo run --release -p vantage-learn --example cvae_probe -- MODEL.onnx [SEEDS] [paper|default] [LATENT_SCALE]`
//!
//! Then runs CVAE-driven episodes (N = 1 and 10, ray-cast gain) on the same mazes and prints their times.

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use vantage_core::builtin::generated;
use vantage_core::episode::{run_episode, EpisodeConfig, Preset};
use vantage_core::planner::{
    time_normalised_utility, RaycastGain, SamplingPlanner, UniformSampler,
};
use vantage_core::planner::{
    Candidate, LocalPlan, LocalPlanner, PlanContext, PlannerError, Sampler,
};
use vantage_learn::card::ModelKind;
use vantage_learn::model::LearnedModel;
use vantage_learn::planners::CvaeSampler;

#[derive(Default)]
struct Acc {
    n: usize,
    tries: usize,
    gain: f64,
    time: f64,
    utility: f64,
    dist: f64,
}

impl Acc {
    fn add(&mut self, ctx: &PlanContext<'_>, c: &Candidate, tries: usize, g: &mut RaycastGain) {
        let gain = g.gain_of(ctx, c) as f64;
        let t = ctx.time_to(c);
        self.n += 1;
        self.tries += tries;
        self.gain += gain;
        self.time += t;
        self.utility += time_normalised_utility(gain, t);
        self.dist += c.offset_vox.x.hypot(c.offset_vox.y);
    }
    fn line(&self, name: &str) -> String {
        let n = self.n.max(1) as f64;
        format!(
            "{name:>14}: steps {:>5}  tries/feasible {:>6.2}  gain {:>7.1}  time {:>5.2} s  dist {:>5.1} vox  utility {:>6.2}",
            self.n,
            self.tries as f64 / n,
            self.gain / n,
            self.time / n,
            self.dist / n,
            self.utility / n
        )
    }
}

/// The first feasible sample of `sampler` (and how many draws it took).
fn first_feasible(
    sampler: &mut dyn Sampler,
    ctx: &PlanContext<'_>,
    rng: &mut dyn RngCore,
) -> Option<(Candidate, usize)> {
    let mut out = Vec::new();
    for tries in 1..=1000 {
        out.clear();
        sampler.propose(ctx, 1, rng, &mut out).ok()?;
        if ctx.is_feasible(&out[0]) {
            return Some((out[0], tries));
        }
    }
    None
}

struct Probe {
    driver: SamplingPlanner,
    cvae: CvaeSampler,
    uniform: UniformSampler,
    labeller: SamplingPlanner,
    gain: RaycastGain,
    rng: ChaCha8Rng,
    uniform10: SamplingPlanner,
    acc: [Acc; 5],
}

impl LocalPlanner for Probe {
    fn name(&self) -> String {
        "probe".into()
    }
    fn plan(
        &mut self,
        ctx: &PlanContext<'_>,
        rng: &mut dyn RngCore,
    ) -> Result<Option<LocalPlan>, PlannerError> {
        if let Some((c, t)) = first_feasible(&mut self.uniform, ctx, &mut self.rng) {
            self.acc[0].add(ctx, &c, t, &mut self.gain);
        }
        if let Some((c, t)) = first_feasible(&mut self.cvae, ctx, &mut self.rng) {
            self.acc[1].add(ctx, &c, t, &mut self.gain);
        }
        // Best of 10 CVAE samples.
        let mut best: Option<(f64, Candidate)> = None;
        for _ in 0..10 {
            if let Some((c, _)) = first_feasible(&mut self.cvae, ctx, &mut self.rng) {
                let u = time_normalised_utility(self.gain.gain_of(ctx, &c) as f64, ctx.time_to(&c));
                if best.is_none_or(|(b, _)| u > b) {
                    best = Some((u, c));
                }
            }
        }
        if let Some((_, c)) = best {
            self.acc[2].add(ctx, &c, 0, &mut self.gain);
        }
        if let Ok(Some(p)) = self.labeller.plan(ctx, &mut self.rng) {
            self.acc[3].add(ctx, &p.chosen.candidate, p.tries, &mut self.gain);
        }
        if let Ok(Some(p)) = self.uniform10.plan(ctx, &mut self.rng) {
            self.acc[4].add(ctx, &p.chosen.candidate, p.tries, &mut self.gain);
        }
        self.driver.plan(ctx, rng)
    }
    fn after_move(&mut self, ctx: &PlanContext<'_>, plan: &LocalPlan) {
        self.driver.after_move(ctx, plan);
    }
    fn reset(&mut self) {
        self.driver.reset();
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let model = Arc::new(LearnedModel::load(
        args.first()
            .ok_or("usage: cvae_probe MODEL.onnx [SEEDS]")?
            .as_ref(),
        ModelKind::CvaeDecoder,
    )?);
    let seeds: u64 = args.get(1).map_or(Ok(3), |s| s.parse())?;
    let preset = match args.get(2).map(String::as_str) {
        None | Some("paper") => Preset::Paper,
        Some("default") => Preset::Default,
        Some(other) => return Err(format!("preset `{other}`: expected paper or default").into()),
    };
    let scale: f32 = args.get(3).map_or(Ok(1.0), |s| s.parse())?;
    let mut probe = Probe {
        driver: SamplingPlanner::uniform(10),
        cvae: CvaeSampler::new("cvae", model.clone())?.with_latent_scale(scale)?,
        uniform: UniformSampler,
        labeller: SamplingPlanner::uniform(25).with_orientation_optimisation(4),
        uniform10: SamplingPlanner::uniform(10),
        gain: RaycastGain::default(),
        rng: ChaCha8Rng::seed_from_u64(7),
        acc: Default::default(),
    };
    for seed in 1..=seeds {
        let (world, start) = generated("maze", seed)?;
        let config = EpisodeConfig::preset(preset, world.truth.resolution_m());
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
        let r = run_episode(&world, start, &mut probe, &config, &mut rng, &mut |_| {})?;
        eprintln!(
            "maze:{seed}: {:.1} % explored",
            100.0 * r.explored_fraction()
        );
        let _ = rng.gen::<u8>();
    }
    for (acc, name) in probe.acc.iter().zip([
        "uniform N=1",
        "cvae N=1",
        "cvae best/10",
        "label (U25,4yaw)",
        "uniform N=10",
    ]) {
        println!("{}", acc.line(name));
    }
    for n in [1usize, 10] {
        let (mut done, mut t, mut steps, mut util) = (0, 0.0, 0, 0.0);
        for seed in 1..=seeds {
            let (world, start) = generated("maze", seed)?;
            let config = EpisodeConfig::preset(preset, world.truth.resolution_m());
            let mut planner = SamplingPlanner::new(
                "cvae",
                Box::new(CvaeSampler::new("cvae", model.clone())?.with_latent_scale(scale)?),
                Box::new(RaycastGain::default()),
                n,
                1000,
            );
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let r = run_episode(&world, start, &mut planner, &config, &mut rng, &mut |_| {})?;
            if let Some(c) = r.time_to_complete_s() {
                done += 1;
                t += c;
            }
            steps += r.local_steps;
            util += r.mean_true_utility();
        }
        println!(
            "cvae-driven N={n:>2} (scale {scale}): complete {done}/{seeds}, mean time to complete {:.1} min, {:.0} local steps/run, true utility {:.1}",
            t / 60.0 / done.max(1) as f64,
            steps as f64 / seeds as f64,
            util / seeds as f64
        );
    }
    Ok(())
}
