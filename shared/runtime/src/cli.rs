//! The shared `main` of every service binary: `--config FILE` (or `VANTAGE_CONFIG`) and `--check`
//! (clap), layered settings, logging, the bus, signals, [`vantage_bus::run_service`]. A bad deploy
//! file ends the process with exit code 2 and a message naming the key.

use std::path::PathBuf;
use std::process::ExitCode;

use vantage_bus::{run_service, shutdown_on_signals, Bus, Service, Settings};

use crate::RuntimeError;

/// Installs the log subscriber (`RUST_LOG`, default `info`) on stderr.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_target(false)
        .try_init();
}

/// The command line of every service binary.
#[derive(Debug, clap::Parser)]
struct ServiceArgs {
    /// Deploy file (TOML), layered over the built-in defaults and under `VANTAGE_…` environment
    /// overrides of single keys (`VANTAGE_MAPPER__RESOLUTION_M=0.1`).
    #[arg(long, env = "VANTAGE_CONFIG", value_name = "DEPLOY.toml")]
    config: Option<PathBuf>,
    /// Only check the settings: build the service as it would start, then exit (0: fine, 2: refused,
    /// naming the key). `vantage up` runs this for every service before it starts any.
    #[arg(long)]
    check: bool,
}

/// Runs service `name`, built from the settings by `build`, until it ends or a signal stops it.
pub fn service_main<S, F>(name: &str, build: F) -> ExitCode
where
    S: Service,
    F: FnOnce(&Settings) -> Result<S, RuntimeError>,
{
    use clap::{CommandFactory, FromArgMatches};
    let bin = format!("vantage-{name}");
    let command = ServiceArgs::command()
        .name(bin.clone())
        .bin_name(bin.clone())
        .about(format!(
            "The Vantage {name} service (see services/{name}/README.md)"
        ));
    let args = match ServiceArgs::from_arg_matches(&command.get_matches()) {
        Ok(a) => a,
        Err(e) => e.exit(),
    };
    let path = args.config;
    init_logging();
    let prepared = crate::settings::load(path.as_deref()).and_then(|s| {
        let bus = s.bus()?;
        let svc = build(&s)?;
        Ok((bus, svc))
    });
    let (bus_cfg, service) = match prepared {
        Ok(v) if !args.check => v,
        Ok(_) => return ExitCode::SUCCESS,
        Err(e) => {
            let file = path
                .as_ref()
                .map_or("(no deploy file)".to_string(), |p| p.display().to_string());
            eprintln!("{bin}: refusing to start: {file}: {e}");
            return ExitCode::from(2);
        }
    };
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("{bin}: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result = rt.block_on(async move {
        let shutdown = shutdown_on_signals().map_err(|e| format!("signal handlers: {e}"))?;
        let bus = Bus::open(bus_cfg, name).await.map_err(|e| e.to_string())?;
        run_service(service, bus, shutdown)
            .await
            .map_err(|e| e.to_string())
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{bin}: {e}");
            ExitCode::FAILURE
        }
    }
}
