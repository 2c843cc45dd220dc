//! The `vantage` command: explore a world with one planner, evaluate protocols of many runs, generate
//! datasets and train models, bring up the runtime services of this host (`vantage up`) and make
//! the certificates for mutual TLS between hosts (`vantage certs`).
//!
//! Everything here is thin: argument parsing, files, progress bars and pictures. The work is done by
//! `vantage-core` and `vantage-learn`.

mod certs;
mod eval;
mod explore;
mod learning;
mod methods;
mod plot;
mod record;
mod render;
mod replay;
mod soak;
mod up;
mod worlds;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Learned sampling-based local exploration for ground robots.
#[derive(Parser, Debug)]
#[command(name = "vantage", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one exploration episode and report it (summary, metrics.json, a picture).
    Explore(explore::ExploreArgs),
    /// Run an evaluation protocol (methods × N × worlds × runs) in parallel; write CSV, tables, plots.
    Eval(eval::EvalArgs),
    /// Generate a training dataset (the paper's §III-C) from Maze worlds, in parallel, optionally a shard.
    Dataset(learning::DatasetArgs),
    /// Join dataset shards made with `vantage dataset --shard i/n`.
    DatasetMerge(learning::MergeArgs),
    /// Train a model (cvae, cvae-joint, gain-mlp, gain-cnn, imitation) and export it as ONNX + card.
    Train(learning::TrainArgs),
    /// Import the authors' published weights (*.npz) as ONNX + card.
    ImportPublished(learning::ImportArgs),
    /// Run many seeded episodes over mazes, cluttered worlds and map files; fail on any panic,
    /// collision (audited against the ground truth) or inconsistent metric.
    Soak(soak::SoakArgs),
    /// Start the runtime services that a deploy file assigns to this host, and supervise them.
    Up(up::UpArgs),
    /// Turn a recording (`--record`, or a rosbag2 MCAP of a robot) into metrics.json and map.png.
    Replay(replay::ReplayArgs),
    /// Make the CA and host certificates for mutual TLS between a robot and a laptop.
    Certs(certs::CertsArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line with the whole cause chain; no backtrace for errors that are the user's input.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Explore(args) => explore::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Dataset(args) => learning::run_dataset(args),
        Command::DatasetMerge(args) => learning::run_merge(args),
        Command::Train(args) => learning::run_train(args),
        Command::ImportPublished(args) => learning::run_import(args),
        Command::Soak(args) => soak::run(args),
        Command::Up(args) => up::run(args),
        Command::Certs(args) => certs::run(args),
        Command::Replay(args) => replay::run(args),
    }
}
