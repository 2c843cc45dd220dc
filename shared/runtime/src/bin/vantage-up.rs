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
    /// Record what crosses this host's bus as an MCAP file of ROS 2 messages.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Serve the run live to Foxglove (WebSocket) on HOST:PORT (default 127.0.0.1:8765).
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = vantage_record::DEFAULT_VIEW)]
    view: Option<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    vantage_runtime::cli::init_logging();
    match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => {
            let view = match args.view.as_deref().map(vantage_record::parse_view_addr) {
                Some(Err(e)) => {
                    eprintln!("vantage up: {e}");
                    return ExitCode::from(2);
                }
                Some(Ok(v)) => Some(v),
                None => None,
            };
            let record = vantage_record::RecordOptions {
                mcap: args.record,
                view,
                queue: 0,
                lossless: false,
            };
            rt.block_on(vantage_runtime::supervisor::run(
                &args.deploy,
                args.out,
                args.resume,
                record,
            ))
        }
        Err(e) => {
            eprintln!("vantage up: cannot start the async runtime: {e}");
            ExitCode::FAILURE
        }
    }
}
