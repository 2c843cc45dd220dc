//! `vantage up DEPLOY.toml [--out DIR] [--resume] [--record FILE.mcap] [--view [HOST:PORT]]`: brings up this host's runtime services.
//!
//! The supervisor lives in `vantage-runtime` (the `vantage-up` binary next to this one, which needs
//! the bus and an async runtime); this command replaces itself with it (`exec`), so signals sent to
//! `vantage up` reach the supervisor directly and it stops the services.

use anyhow::{bail, Result};
use clap::Args;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;

/// Start the services a deploy file assigns to this host, supervise them, stop them on Ctrl-C; on a
/// single host, end when the exploration is complete (exit 0), the time budget runs out (exit 3) or
/// nothing progresses for `up.watchdog_s` (exit 5). Every run starts afresh unless `--resume`.
#[derive(Args, Debug)]
pub struct UpArgs {
    /// Deploy file: deploy/single-host.toml, deploy/robot.toml, deploy/laptop.toml, ...
    pub deploy: PathBuf,
    /// Result folder (metrics.json, map.yaml/.pgm); default: the deploy file's `up.out`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the run recorded in the result folder's run.json (the mapper restores that run's
    /// map snapshot) instead of starting a new one.
    #[arg(long)]
    pub resume: bool,
    /// Record what crosses this host's bus (map, odometry, scans, TF, candidates, next-best view,
    /// global path, cmd_vel, status, metrics) as an MCAP file of ROS 2 messages.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Serve the run live to Foxglove (WebSocket) on HOST:PORT (default 127.0.0.1:8765, loopback
    /// only; port 0 picks one).
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = vantage_record::DEFAULT_VIEW)]
    pub view: Option<String>,
}

/// Runs `vantage up`: execs `vantage-up` from the folder of this executable.
pub fn run(args: UpArgs) -> Result<()> {
    let exe = std::env::current_exe()?;
    let supervisor = exe.with_file_name("vantage-up");
    if !supervisor.is_file() {
        bail!(
            "{} not found next to {}: build the whole workspace (cargo build --workspace)",
            supervisor.display(),
            exe.display()
        );
    }
    let mut cmd = std::process::Command::new(&supervisor);
    cmd.arg(&args.deploy);
    if let Some(out) = &args.out {
        cmd.arg("--out").arg(out);
    }
    if args.resume {
        cmd.arg("--resume");
    }
    if let Some(file) = &args.record {
        cmd.arg("--record").arg(file);
    }
    if let Some(view) = &args.view {
        cmd.arg(format!("--view={view}"));
    }
    let err = cmd.exec();
    bail!("cannot run {}: {err}", supervisor.display())
}
