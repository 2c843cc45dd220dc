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
        let bus = crate::access::host_bus(&s)?;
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

/// A service binary's refusal of its settings: how it exited and what it said.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckRefusal {
    /// Its exit code (2 when it refused a key or a file; `None` when killed by a signal or not run).
    pub exit_code: Option<i32>,
    /// Its standard error (which names the key or the file at fault), or why it could not run.
    pub message: String,
}

impl std::fmt::Display for CheckRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.exit_code {
            Some(c) => write!(f, "exit code {c}: {}", self.message),
            None => write!(f, "{}", self.message),
        }
    }
}

/// Runs a service binary's settings check (`EXE --check [--config DEPLOY]`, with `env` added to its
/// environment and `VANTAGE_CONFIG` removed) and waits for it: `Ok` when it accepts, else how it
/// ended and its own message. The supervisor runs this for every service before it starts any;
/// each service's tests run it too.
pub fn check_service_binary(
    exe: &std::path::Path,
    deploy: Option<&std::path::Path>,
    env: &[(String, String)],
) -> Result<(), CheckRefusal> {
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("--check")
        .env_remove("VANTAGE_CONFIG")
        .envs(env.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .stdin(std::process::Stdio::null());
    if let Some(d) = deploy {
        cmd.arg("--config").arg(d);
    }
    let out = cmd.output().map_err(|e| CheckRefusal {
        exit_code: None,
        message: format!("cannot run {}: {e}", exe.display()),
    })?;
    if out.status.success() {
        return Ok(());
    }
    let why = String::from_utf8_lossy(&out.stderr).trim().to_string();
    Err(CheckRefusal {
        exit_code: out.status.code(),
        message: if why.is_empty() {
            format!("{} --check failed ({})", exe.display(), out.status)
        } else {
            why
        },
    })
}

/// [`check_service_binary`] on deploy-file text (written to a temporary file first): what a
/// service's own tests use to show that it refuses a bad value of its section, naming the key.
pub fn check_service_toml(exe: &std::path::Path, deploy_toml: &str) -> Result<(), CheckRefusal> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let path = std::env::temp_dir().join(format!(
        "vantage-check-{}-{}.toml",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&path, deploy_toml).map_err(|e| CheckRefusal {
        exit_code: None,
        message: format!("{}: {e}", path.display()),
    })?;
    let verdict = check_service_binary(exe, Some(&path), &[]);
    let _ = std::fs::remove_file(&path);
    verdict
}
