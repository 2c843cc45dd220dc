//! `vantage-up DEPLOY.toml [--out DIR] [--resume]`: the supervisor behind `vantage up` (which execs it).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

/// Start the services a deploy file assigns to this host, supervise them, stop them on Ctrl-C.
#[derive(Debug, Parser)]
#[command(name = "vantage up")]
struct Args {
    /// Deploy file: deploy/single-host.toml, deploy/robot.toml, deploy/laptop.toml, ...
    deploy: PathBuf,
    /// Result folder (metrics.json, map.yaml/.pgm); default: the deploy file's `up.out`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run recorded in the result folder's run.json instead of starting a new one.
    #[arg(long)]
    resume: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    vantage_runtime::cli::init_logging();
    match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt.block_on(vantage_runtime::supervisor::run(
            &args.deploy,
            args.out,
            args.resume,
        )),
        Err(e) => {
            eprintln!("vantage up: cannot start the async runtime: {e}");
            ExitCode::FAILURE
        }
    }
}
