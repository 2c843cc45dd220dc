//! The shared `main` of every service binary: `--config FILE` (or `VANTAGE_CONFIG`), layered settings,
//! logging, the bus, signals, [`vantage_bus::run_service`]. A bad deploy file ends the process with
//! exit code 2 and a message naming the key.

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

/// The deploy file from `--config FILE` / `--config=FILE` or `VANTAGE_CONFIG`.
pub fn config_path(args: &[String]) -> Result<Option<PathBuf>, String> {
    match args {
        [] => Ok(std::env::var_os("VANTAGE_CONFIG").map(PathBuf::from)),
        [flag, path] if flag == "--config" => Ok(Some(PathBuf::from(path))),
        [a] if a.starts_with("--config=") => Ok(Some(PathBuf::from(&a["--config=".len()..]))),
        [a, ..] if a == "--help" || a == "-h" => Err(String::new()),
        [flag] if flag == "--config" => Err("--config needs a FILE".into()),
        other => Err(format!("unexpected arguments {other:?}")),
    }
}

/// Runs service `name`, built from the settings by `build`, until it ends or a signal stops it.
pub fn service_main<S, F>(name: &str, build: F) -> ExitCode
where
    S: Service,
    F: FnOnce(&Settings) -> Result<S, RuntimeError>,
{
    let bin = format!("vantage-{name}");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = match config_path(&args) {
        Ok(p) => p,
        Err(e) => {
            if !e.is_empty() {
                eprintln!("{bin}: {e}");
            }
            eprintln!("usage: {bin} [--config DEPLOY.toml]   (or VANTAGE_CONFIG=DEPLOY.toml; VANTAGE_… env overrides keys)");
            return ExitCode::from(2);
        }
    };
    init_logging();
    let prepared = crate::settings::load(path.as_deref()).and_then(|s| {
        let bus = s.bus()?;
        let svc = build(&s)?;
        Ok((bus, svc))
    });
    let (bus_cfg, service) = match prepared {
        Ok(v) => v,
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
