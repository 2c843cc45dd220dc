//! The `vantage` command: explore a world with one planner, evaluate protocols of many runs, and (as the
//! other crates land) generate datasets, train models and bring up the runtime services.
//!
//! Everything here is thin: argument parsing, files, progress bars and pictures. The work is done by
//! `vantage-core`.

mod eval;
mod explore;
mod methods;
mod plot;
mod render;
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
    Up(up::UpArgs),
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
        Command::Up(args) => up::run(args),
    }
}
