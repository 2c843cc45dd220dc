//! `vantage dataset`, `vantage dataset-merge`, `vantage train` and `vantage import-published`: thin
//! wrappers over `vantage-learn`, with progress bars and files.

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;
use vantage_train::dataset::{
    concat, generate, merge, Compression, Dataset, DatasetConfig, ModelExplorer, Shard,
};
use vantage_train::train::{train, ModelType, TrainConfig, TrainEvent};

fn bar(len: u64, template: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(template)
            .expect("static template")
            .progress_chars("=> "),
    );
    b
}

fn command_line() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("vantage {}", args.join(" "))
}

/// Arguments of `vantage dataset`.
#[derive(Args, Debug)]
pub struct DatasetArgs {
    /// Output file (.npz; numpy.load reads it).
    #[arg(long)]
    pub out: PathBuf,
    /// Maze worlds in the whole dataset (over all shards).
    #[arg(long, default_value_t = 10_000)]
    pub worlds: u32,
    /// Local maps recorded per world (each with `--label-runs` labelled views and
    /// `--negatives-per-map` negatives).
    #[arg(long, default_value_t = 1)]
    pub maps_per_world: usize,
    /// Labelling Uniform runs per recorded map, N_X (the paper's 20); each stores its chosen view.
    #[arg(long, default_value_t = 20)]
    pub label_runs: usize,
    /// Random feasible views with their ray-cast gains stored per recorded map (for the gain models).
    #[arg(long, default_value_t = 20)]
    pub negatives_per_map: usize,
    /// The recorded maps are local planning steps drawn from the first `explore_steps` steps of each
    /// world's exploration (an episode that ends earlier records fewer). Larger values include
    /// late-exploration maps (mostly known, few frontiers).
    #[arg(long, default_value_t = 100)]
    pub explore_steps: usize,
    /// N of the exploring planner (the paper's Uniform N = 25).
    #[arg(long, default_value_t = 25)]
    pub explore_samples: usize,
    /// Explore with this CVAE decoder (ONNX + card) instead of the Uniform planner; the labels still
    /// come from the Uniform labeller (DAgger-style data: the states the learned planner reaches).
    #[arg(long)]
    pub explorer_model: Option<PathBuf>,
    /// Scale of the explorer's latent draws (1 = the prior).
    #[arg(long, default_value_t = 1.0, requires = "explorer_model")]
    pub explorer_latent_scale: f32,
    /// World `i` is the maze generated with seed `base_seed + i` (keep test worlds outside this range).
    #[arg(long, default_value_t = 1_000_000)]
    pub base_seed: u32,
    /// Make only part `i/n` of the dataset (worlds i, i+n, …), e.g. one array job of n; join with
    /// `vantage dataset-merge`.
    #[arg(long, value_parser = |s: &str| Shard::parse(s).map_err(|e| e.to_string()))]
    pub shard: Option<Shard>,
}

/// Runs `vantage dataset`.
pub fn run_dataset(args: DatasetArgs) -> Result<()> {
    let explorer = match &args.explorer_model {
        Some(path) => {
            let model =
                vantage_learn::LearnedModel::load(path, vantage_learn::ModelKind::CvaeDecoder)
                    .with_context(|| format!("explorer model {}", path.display()))?;
            Some(ModelExplorer {
                model: path.display().to_string(),
                model_sha256: model.card().model_sha256.clone(),
                latent_scale: args.explorer_latent_scale,
            })
        }
        None => None,
    };
    let config = DatasetConfig {
        explorer,
        explore_samples: args.explore_samples,
        worlds: args.worlds,
        maps_per_world: args.maps_per_world,
        label_runs: args.label_runs,
        negatives_per_map: args.negatives_per_map,
        explore_steps: args.explore_steps,
        base_seed: args.base_seed,
        ..DatasetConfig::default()
    };
    config.validate()?;
    let shard = args.shard.unwrap_or(Shard::WHOLE);
    let total = shard.world_indices(config.worlds).count();
    let b = bar(
        total as u64,
        "dataset [{bar:30}] {pos}/{len} worlds, {elapsed} elapsed, eta {eta}",
    );
    let t0 = Instant::now();
    let mut ds = generate(&config, shard, &|done| b.set_position(done as u64))?;
    b.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    ds.header.command = command_line();
    ds.write(&args.out, Compression::Deflate)?;
    let c = ds.header.counts;
    println!(
        "wrote {}: {} rows ({} chosen views, {} negatives) from {} maps of {} worlds ({} skipped) in {secs:.1} s — {:.0} rows/s",
        args.out.display(),
        c.rows,
        c.chosen,
        c.negatives,
        c.maps,
        c.worlds,
        ds.header.skipped.len(),
        c.rows as f64 / secs.max(1e-9)
    );
    Ok(())
}

/// Arguments of `vantage dataset-merge`.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Output file.
    #[arg(long)]
    pub out: PathBuf,
    /// The shard files, in any order.
    #[arg(required = true)]
    pub parts: Vec<PathBuf>,
}

/// Runs `vantage dataset-merge`.
pub fn run_merge(args: MergeArgs) -> Result<()> {
    let parts = args
        .parts
        .iter()
        .map(|p| Dataset::read(p).with_context(|| format!("cannot read shard {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let mut ds = merge(parts)?;
    ds.header.command = command_line();
    ds.write(&args.out, Compression::Deflate)?;
    println!("wrote {}: {} rows", args.out.display(), ds.len());
    Ok(())
}

/// Arguments of `vantage train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Model: cvae, cvae-joint, gain-mlp, gain-cnn or imitation.
    pub model: String,
    /// Dataset file from `vantage dataset`; repeat to train on several (rows joined in order, the
    /// split by world over all of them).
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Folder for the model (.onnx + .card.json) and its checkpoint; `vantage explore` looks in
    /// `models/` by default.
    #[arg(long, default_value = "models")]
    pub out: PathBuf,
    /// Epoch cap.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Stop after this many epochs without a better validation loss.
    #[arg(long)]
    pub patience: Option<usize>,
    /// Hidden units of the dense layers.
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Weight of the (textbook) KL term of the CVAE.
    #[arg(long)]
    pub kl_weight: Option<f64>,
    /// Dropout probability after the first two hidden layers (CVAE, imitation: 0.5; G: 0.1).
    #[arg(long)]
    pub dropout: Option<f64>,
    /// Adam learning rate (CVAE, imitation: 1e-4; G, CNN: 1e-3).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// Mini-batch size.
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Seed of initialisation, shuffling, dropout and the split.
    #[arg(long)]
    pub seed: Option<u64>,
}

/// The file stem `vantage explore` looks for, per model.
fn model_file_stem(m: ModelType) -> &'static str {
    match m {
        ModelType::Cvae => "cvae",
        ModelType::CvaeJoint => "cvae_joint",
        ModelType::GainMlp => "gain_mlp",
        ModelType::GainCnn => "gain_cnn",
        ModelType::Imitation => "imitation",
    }
}

/// Runs `vantage train`.
pub fn run_train(args: TrainArgs) -> Result<()> {
    let model: ModelType = args
        .model
        .parse()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| {
            format!(
                "unknown model `{}` (cvae, cvae-joint, gain-mlp, gain-cnn, imitation)",
                args.model
            )
        })?;
    let mut config = TrainConfig::for_model(model);
    if let Some(v) = args.epochs {
        config.max_epochs = v;
    }
    if let Some(v) = args.patience {
        config.patience = v;
    }
    if let Some(v) = args.hidden {
        config.hidden = v;
    }
    if let Some(v) = args.kl_weight {
        config.kl_weight = v;
    }
    if let Some(v) = args.dropout {
        config.dropout = v;
    }
    if let Some(v) = args.learning_rate {
        config.learning_rate = v;
    }
    if let Some(v) = args.batch_size {
        config.batch_size = v;
    }
    if let Some(v) = args.seed {
        config.seed = v;
    }
    config.validate()?;
    let parts = args
        .data
        .iter()
        .map(|p| Dataset::read(p).with_context(|| format!("cannot read dataset {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let ds = concat(parts)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let stem = model_file_stem(model);
    let checkpoint = args.out.join(format!("{stem}.ckpt"));
    let b = bar(
        config.max_epochs as u64,
        "{msg} [{bar:30}] epoch {pos}/{len}, {elapsed} elapsed",
    );
    b.set_message(format!("train {}", model.as_str()));
    let t0 = Instant::now();
    let trained = train(&ds, &config, Some(&checkpoint), &mut |e| {
        if let TrainEvent::Epoch(r) = e {
            b.set_position(r.epoch as u64);
            let line = format!(
                "epoch {:3}  train {:.4}  val {:.4}  {:.0} samples/s  {:.1} s",
                r.epoch, r.train_loss, r.val_loss, r.samples_per_s, r.wall_s
            );
            // A hidden bar (output not a terminal) prints nothing, so the log goes to stderr then.
            if b.is_hidden() {
                eprintln!("{line}");
            } else {
                b.println(line);
            }
        }
    })?;
    b.finish_and_clear();
    let (onnx, card) = trained.export(&args.out, stem, &command_line())?;
    println!(
        "{}: best epoch {} (validation loss {:.4}) after {:.1} s; wrote {} and {}",
        model.as_str(),
        trained.best_epoch,
        trained.best_val_loss(),
        t0.elapsed().as_secs_f64(),
        onnx.display(),
        card.display()
    );
    Ok(())
}

/// Arguments of `vantage import-published`.
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// Folder with the authors' `*.npz` weights.
    #[arg(long, default_value = "tests/fixtures/reference/published_weights")]
    pub from: PathBuf,
    /// Output folder for the ONNX models and cards.
    #[arg(long, default_value = "models/published")]
    pub out: PathBuf,
}

/// Runs `vantage import-published`.
pub fn run_import(args: ImportArgs) -> Result<()> {
    if !args.from.is_dir() {
        bail!(
            "{} is not a folder with the published *.npz weights",
            args.from.display()
        );
    }
    let models = vantage_learn::import_published(&args.from, &args.out)?;
    for m in models {
        println!("{m:?}");
    }
    Ok(())
}
