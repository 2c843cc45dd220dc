//! `vantage up`: starts the services a deploy file assigns to this host as child processes (the
//! `vantage-<service>` binaries next to this executable), prefixes and streams their output,
//! restarts a crashed one with exponential backoff (and gives up, saying so, when one keeps
//! failing), and stops them all on SIGINT/SIGTERM, when the exploration is complete (exit 0, result
//! folder written), when the time budget runs out (exit 3, saying so) or when the progress
//! watchdog finds that nothing progressed for `up.watchdog_s` (exit 5, naming the stage that
//! stopped answering; the robot is commanded to rest first).
//!
//! Every run has an id ([`crate::run`]): fresh, or with `--resume` the one in `<out>/run.json`;
//! each service gets it as `VANTAGE_RUN_ID`, so persisted state is restored only into its own run.
//!
//! Children run in their own process group, so a Ctrl-C reaches only the supervisor, which then
//! sends each child SIGTERM and, after `bus.stop_grace_s` + 1 s, SIGKILL.

use std::path::{Path, PathBuf};
use std::process::{ExitCode, Stdio};
use std::time::{Duration, Instant};

use tokio::io::{AsyncBufReadExt, BufReader};
use tokio::sync::{mpsc, watch};

use crate::deploy::{client_settings, UpSpec};
use crate::monitor::Monitor;
use crate::run::RunRecord;
use crate::world::WorldSpec;
use crate::RuntimeError;

/// Node name of `vantage up`'s monitor on the bus (it follows the map: docs/security.md).
pub const MONITOR_NODE: &str = "up-monitor";

/// Node name of `vantage up`'s recorder and live view on the bus (it follows the map).
pub const RECORDER_NODE: &str = "up-recorder";

/// Exit code: the time budget ran out.
pub const EXIT_BUDGET: u8 = 3;
/// Exit code: a service kept failing.
pub const EXIT_FAILED: u8 = 4;
/// Exit code: the deploy file was refused.
pub const EXIT_CONFIG: u8 = 2;
/// Exit code: the watchdog found no progress for `up.watchdog_s`.
pub const EXIT_STALLED: u8 = 5;

fn say(msg: &str) {
    emit_line(&format!("[up] {msg}"), false);
}

/// Writes `line` and its newline to stdout (or stderr) in one write: the supervisor's own lines
/// and every service's forwarded ones go to the same log, and `eprintln!`'s unbuffered pieces
/// (`[`, the name, `] `, the text) interleaved with other lines there (`[[up] started …`).
fn emit_line(line: &str, to_stderr: bool) {
    use std::io::Write;
    let mut bytes = Vec::with_capacity(line.len() + 1);
    bytes.extend_from_slice(line.as_bytes());
    bytes.push(b'\n');
    // A closed stdout/stderr (the log's reader gone) loses the line, never the service.
    let _ = if to_stderr {
        std::io::stderr().lock().write_all(&bytes)
    } else {
        std::io::stdout().lock().write_all(&bytes)
    };
}

enum Event {
    Died { service: String, exit: String },
    Respawned { service: String },
    GaveUp { service: String, why: String },
}

fn describe(status: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(9)) => "signal 9 (killed)".into(),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown status".into(),
    }
}

/// Resolves once `rx` holds `true` (the guard of `wait_for` is not `Send`; it is dropped here).
async fn stopped(rx: &mut watch::Receiver<bool>) {
    let _ = rx.wait_for(|s| *s).await;
}

/// How long the services get to hear the end of the exploration before they are stopped.
const END_SETTLE: Duration = Duration::from_millis(500);

/// Sends `sig` to child `pid`; never to pid 0 or below (which would signal a process group).
fn signal_child(pid: u32, sig: nix::sys::signal::Signal) {
    match i32::try_from(pid) {
        Ok(p) if p > 0 => {
            let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(p), sig);
        }
        _ => {}
    }
}

#[allow(clippy::too_many_arguments)]
async fn supervise(
    service: String,
    exe: PathBuf,
    deploy: PathBuf,
    env: Vec<(String, String)>,
    spec: UpSpec,
    grace: Duration,
    mut stop: watch::Receiver<bool>,
    events: mpsc::Sender<Event>,
    restart_env: Option<crate::monitor::RestartEnv>,
) {
    let mut crashes: Vec<Instant> = Vec::new();
    let mut backoff = spec.restart_backoff_s;
    let mut first = true;
    loop {
        let mut cmd = tokio::process::Command::new(&exe);
        cmd.arg("--config")
            .arg(&deploy)
            .envs(env.iter().cloned())
            .env("VANTAGE_CONFIG", &deploy)
            .env(
                vantage_bus::SUPERVISOR_PID_ENV,
                std::process::id().to_string(),
            )
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0)
            .kill_on_drop(true);
        if let (false, Some(extra)) = (first, &restart_env) {
            for (k, v) in extra() {
                say(&format!("restarting {service} with {k}={v}"));
                cmd.env(k, v);
            }
        }
        let mut child = match cmd.spawn() {
            Ok(c) => c,
            Err(e) => {
                let _ = events
                    .send(Event::GaveUp {
                        service: service.clone(),
                        why: format!("cannot start {}: {e}", exe.display()),
                    })
                    .await;
                return;
            }
        };
        // `id()` is None only once the child has been reaped; then there is nothing to signal.
        let pid = child.id();
        say(&format!(
            "started {service} (pid {})",
            pid.map_or("gone".into(), |p| p.to_string())
        ));
        if !first {
            let _ = events
                .send(Event::Respawned {
                    service: service.clone(),
                })
                .await;
        }
        first = false;
        for (stream, is_err) in [
            (
                child
                    .stdout
                    .take()
                    .map(|s| Box::new(s) as Box<dyn tokio::io::AsyncRead + Unpin + Send>),
                false,
            ),
            (
                child
                    .stderr
                    .take()
                    .map(|s| Box::new(s) as Box<dyn tokio::io::AsyncRead + Unpin + Send>),
                true,
            ),
        ] {
            if let Some(s) = stream {
                let name = service.clone();
                tokio::spawn(async move {
                    let mut lines = BufReader::new(s).lines();
                    while let Ok(Some(line)) = lines.next_line().await {
                        emit_line(&format!("[{name}] {line}"), is_err);
                    }
                });
            }
        }
        let started = Instant::now();
        let status = tokio::select! {
            s = child.wait() => s,
            _ = stopped(&mut stop) => {
                if let Some(pid) = pid {
                    signal_child(pid, nix::sys::signal::Signal::SIGTERM);
                }
                match tokio::time::timeout(grace, child.wait()).await {
                    Ok(_) => {}
                    Err(_) => {
                        say(&format!("{service} did not stop within {:.1} s: killing it", grace.as_secs_f64()));
                        let _ = child.kill().await;
                    }
                }
                return;
            }
        };
        if *stop.borrow() {
            return;
        }
        let exit = match &status {
            Ok(s) => describe(s),
            Err(e) => format!("wait failed: {e}"),
        };
        if matches!(&status, Ok(s) if s.code() == Some(i32::from(EXIT_CONFIG))) {
            let _ = events
                .send(Event::GaveUp {
                    service: service.clone(),
                    why: format!("{service} refused its settings ({exit}); see its log above"),
                })
                .await;
            return;
        }
        let window = Duration::from_secs_f64(spec.restart_window_s);
        if started.elapsed() > window {
            backoff = spec.restart_backoff_s;
        }
        crashes.retain(|t| t.elapsed() < window);
        crashes.push(Instant::now());
        if crashes.len() as u32 > spec.max_restarts {
            let _ = events
                .send(Event::GaveUp {
                    service: service.clone(),
                    why: format!(
                        "{service} keeps failing: {} crashes within {:.0} s (last: {exit})",
                        crashes.len(),
                        spec.restart_window_s
                    ),
                })
                .await;
            return;
        }
        say(&format!("{service} ended unexpectedly ({exit}); restarting in {backoff:.1} s (crash {} of at most {} within {:.0} s)", crashes.len(), spec.max_restarts, spec.restart_window_s));
        let _ = events
            .send(Event::Died {
                service: service.clone(),
                exit,
            })
            .await;
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_secs_f64(backoff)) => {}
            _ = stopped(&mut stop) => return,
        }
        backoff = (backoff * 2.0).min(spec.max_backoff_s);
    }
}

/// Starts service `name`'s own settings check ([`crate::cli::check_service_binary`]) on a blocking
/// thread, so that all services check at once; [`check_verdict`] turns its answer into an error
/// that carries the service's own message (which names the key at fault).
fn start_check(
    exe: &Path,
    deploy: &Path,
    env: Vec<(String, String)>,
) -> tokio::task::JoinHandle<Result<(), crate::cli::CheckRefusal>> {
    let (exe, deploy) = (exe.to_path_buf(), deploy.to_path_buf());
    tokio::task::spawn_blocking(move || crate::cli::check_service_binary(&exe, Some(&deploy), &env))
}

/// The verdict of service `name`'s check: its refusal, stripped to the service's last line and
/// without its own "refusing to start" prefix.
async fn check_verdict(
    name: &str,
    check: tokio::task::JoinHandle<Result<(), crate::cli::CheckRefusal>>,
) -> Result<(), RuntimeError> {
    let verdict = check.await.unwrap_or_else(|e| {
        Err(crate::cli::CheckRefusal {
            exit_code: None,
            message: format!("the check did not finish: {e}"),
        })
    });
    verdict.map_err(|refusal| {
        // A service's own refusal is one line, `vantage-X: refusing to start: FILE: <reason>`;
        // keep just the reason (the file is the deploy file `vantage up` names already). Anything
        // else (a crash) is passed on whole.
        let why = &refusal.message;
        let reason = why
            .lines()
            .rev()
            .find_map(|l| l.split_once(": refusing to start: ").map(|(_, r)| r))
            .map(|r| {
                r.split_once(": settings key ")
                    .map_or(r.to_string(), |(_, k)| format!("settings key {k}"))
            })
            .unwrap_or_else(|| why.clone());
        RuntimeError::ServiceRefused {
            service: name.to_string(),
            reason,
        }
    })
}

/// Why `vantage up` ended.
#[derive(Debug, Clone, PartialEq)]
enum End {
    Complete,
    Budget,
    Signal,
    Failed,
    Stalled(crate::watchdog::Stall),
}

/// The run record of this start: a fresh run, or with `resume` the one recorded in `out` (written
/// back by the caller once every service accepted its settings).
fn start_run(out: &Path, deploy: &Path, resume: bool) -> Result<RunRecord, RuntimeError> {
    Ok(if resume {
        let mut rec = RunRecord::read(out)?;
        rec.resumed += 1;
        say(&format!(
            "resuming run {} (resumed {} times)",
            rec.run_id, rec.resumed
        ));
        rec
    } else {
        RunRecord {
            run_id: crate::run::new_run_id(),
            deploy: deploy.display().to_string(),
            resumed: 0,
        }
    })
}

/// How long the watchdog waits for the first progress: the tracker's own wait for the services
/// (`tracker.wait_for_timeout_s` + `tracker.startup_grace_s`) plus one watchdog period, so that a
/// slow start is reported by the tracker, which names the missing service.
fn startup_allowance_s(settings: &vantage_bus::Settings, watchdog_s: f64) -> f64 {
    #[derive(serde::Deserialize)]
    struct Waits {
        wait_for_timeout_s: f64,
        startup_grace_s: f64,
    }
    settings
        .section::<Waits>("tracker")
        .map_or(60.0, |w| w.wait_for_timeout_s + w.startup_grace_s)
        .max(0.0)
        + watchdog_s
}

/// What every service of run `run` gets besides its endpoints.
fn run_env(run: &RunRecord) -> Vec<(String, String)> {
    vec![
        (crate::run::RUN_ID_ENV.to_string(), run.run_id.clone()),
        (
            crate::run::RUN_RESUMED_ENV.to_string(),
            if run.resumed > 0 { "1" } else { "0" }.to_string(),
        ),
    ]
}

/// Runs `vantage up DEPLOY [--out DIR] [--resume]`.
pub async fn run(
    deploy: &Path,
    out: Option<PathBuf>,
    resume: bool,
    record: vantage_record::RecordOptions,
) -> ExitCode {
    match run_inner(deploy, out, resume, record).await {
        Ok(code) => code,
        Err(e) => {
            eprintln!("vantage up: refusing to start: {}: {e}", deploy.display());
            ExitCode::from(EXIT_CONFIG)
        }
    }
}

async fn run_inner(
    deploy: &Path,
    out: Option<PathBuf>,
    resume: bool,
    record: vantage_record::RecordOptions,
) -> Result<ExitCode, RuntimeError> {
    let t0 = Instant::now();
    let settings = crate::settings::load(Some(deploy))?;
    let spec = UpSpec::from_settings(&settings)?;
    // The [bus] section as a child sees it (endpoints from [up]).
    let (client, _) = client_settings(deploy)?;
    let bus_cfg = crate::access::host_bus(&client)?;
    let bin_dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."));
    let mut exes = Vec::new();
    for s in &spec.services {
        let exe = bin_dir.join(format!("vantage-{s}"));
        if !exe.is_file() {
            return Err(RuntimeError::config(
                "up.services",
                format!(
                    "service binary {} not found (build the workspace: cargo build --workspace)",
                    exe.display()
                ),
            ));
        }
        exes.push(exe);
    }
    let dir = out.unwrap_or_else(|| PathBuf::from(&spec.out));
    let run = start_run(&dir, deploy, resume)?;
    // Every service checks its own settings (and, resuming, that its state is this run's), all at
    // once; the first refusal in the deploy file's order is reported.
    let env_of = |s: &str| -> Vec<(String, String)> {
        spec.env_for(s).into_iter().chain(run_env(&run)).collect()
    };
    let checks: Vec<_> = spec
        .services
        .iter()
        .zip(&exes)
        .map(|(s, exe)| start_check(exe, deploy, env_of(s)))
        .collect();
    for (s, check) in spec.services.iter().zip(checks) {
        check_verdict(s, check).await?;
    }
    run.write(&dir)?;
    let deploy_abs = std::fs::canonicalize(deploy).unwrap_or_else(|_| deploy.to_path_buf());
    say(&format!(
        "run {} (record {})",
        run.run_id,
        crate::run::record_path(&dir).display()
    ));
    say(&format!(
        "host {} ({}): starting {} from {}",
        spec.host,
        bus_cfg.robot_id,
        spec.services.join(", "),
        deploy.display()
    ));
    for s in &spec.services {
        say(&format!(
            "{s} listens on {}",
            spec.listen_endpoints(s).join(", ")
        ));
    }

    // The monitor (and the world it explores) on the host that ends the run.
    let mut monitor = None;
    let mut world_info = None;
    if spec.end_on_complete {
        // A simulated robot has a ground truth to measure against; a real one (the ROS 2 bridge
        // without the sim bridge) does not.
        world_info = Some(
            if spec.services.iter().any(|s| s == "ros2-bridge")
                && !spec.services.iter().any(|s| s == "sim-bridge")
            {
                ("ROS 2 robot (no ground truth)".to_string(), None)
            } else {
                let (world, start) = WorldSpec::from_settings(&settings)?.load()?;
                (world.name.clone(), Some(world.explorable_area(&start)))
            },
        );
        let bus = vantage_bus::Bus::open(bus_cfg.clone(), MONITOR_NODE)
            .await
            .map_err(|e| RuntimeError::BadMessage(e.to_string()))?;
        monitor = Some(
            Monitor::start(
                bus,
                spec.watchdog_s,
                startup_allowance_s(&settings, spec.watchdog_s),
                crate::settings::section(&settings, "tracker.return_to_start")?,
            )
            .await
            .map_err(|e| RuntimeError::BadMessage(e.to_string()))?,
        );
    }

    let recorder = start_recorder(
        record,
        &bus_cfg,
        serde_json::json!({
            "source": "vantage up",
            "host": spec.host,
            "deploy": deploy.display().to_string(),
            "run_id": run.run_id,
            "world": world_info.as_ref().map(|(w, _)| w.clone()),
            "explorable_cells": world_info.as_ref().and_then(|(_, e)| *e),
        }),
    )
    .await?;

    let grace = Duration::from_secs_f64(bus_cfg.stop_grace_s + 1.0);
    let (stop_tx, stop_rx) = watch::channel(false);
    let (ev_tx, mut ev_rx) = mpsc::channel(64);
    let mut tasks = Vec::new();
    for (s, exe) in spec.services.iter().zip(exes) {
        tasks.push(tokio::spawn(supervise(
            s.clone(),
            exe,
            deploy_abs.clone(),
            env_of(s),
            spec.clone(),
            grace,
            stop_rx.clone(),
            ev_tx.clone(),
            monitor
                .as_ref()
                .filter(|_| s == "tracker")
                .map(|m| m.tracker_restart_env()),
        )));
    }
    drop(ev_tx);

    use tokio::signal::unix::{signal, SignalKind};
    let mut sigint = signal(SignalKind::interrupt()).map_err(|source| RuntimeError::Io {
        path: "SIGINT handler".into(),
        source,
    })?;
    let mut sigterm = signal(SignalKind::terminate()).map_err(|source| RuntimeError::Io {
        path: "SIGTERM handler".into(),
        source,
    })?;
    let budget = if spec.time_budget_s > 0.0 {
        Duration::from_secs_f64(spec.time_budget_s)
    } else {
        Duration::from_secs(u64::MAX / 4)
    };
    let deadline = tokio::time::sleep(budget);
    tokio::pin!(deadline);
    let mut watchdog_tick = tokio::time::interval(Duration::from_millis(500));
    let end = loop {
        let complete = async {
            match monitor.as_mut() {
                Some(m) => m.wait_complete().await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = complete => {
                say("exploration complete: stopping the services");
                // Let every service hear the end first (the robot bridge says `complete` on the
                // robot's side; the last global path crosses from the laptop to more than one
                // session).
                tokio::time::sleep(END_SETTLE).await;
                break End::Complete;
            }
            _ = &mut deadline => {
                say(&format!("time budget of {:.0} s ran out before the exploration completed: stopping", spec.time_budget_s));
                break End::Budget;
            }
            _ = watchdog_tick.tick() => {
                if let Some(stall) = monitor.as_ref().and_then(Monitor::stalled) {
                    say(&format!(
                        "watchdog: no progress for {:.0} s: {} stopped answering ({}); stopping the robot and the services",
                        stall.quiet_s, stall.stage, stall.why
                    ));
                    if let Some(m) = &monitor {
                        m.stop_robot();
                    }
                    break End::Stalled(stall);
                }
            }
            _ = sigint.recv() => { say("SIGINT: stopping the services"); break End::Signal; }
            _ = sigterm.recv() => { say("SIGTERM: stopping the services"); break End::Signal; }
            e = ev_rx.recv() => match e {
                Some(Event::Died { service, exit }) => if let Some(m) = &monitor { m.died(&service, exit) },
                Some(Event::Respawned { service }) => if let Some(m) = &monitor { m.respawned(&service) },
                Some(Event::GaveUp { service, why }) => {
                    say(&format!("giving up on {service}: {why}; stopping everything"));
                    break End::Failed;
                }
                None => break End::Failed,
            },
        }
    };
    let _ = stop_tx.send(true);
    for t in tasks {
        let _ = t.await;
    }
    say("all services stopped");
    let mut summary_of_run = None;
    if let (Some(m), Some((world, explorable))) = (&monitor, &world_info) {
        let reason = match end {
            End::Complete => "complete",
            End::Budget => "time_budget",
            End::Signal => "stopped",
            End::Failed => "failed",
            End::Stalled(_) => "stalled",
        };
        let stall = match &end {
            End::Stalled(s) => {
                serde_json::json!({ "stage": s.stage, "why": s.why, "quiet_s": s.quiet_s })
            }
            _ => serde_json::Value::Null,
        };
        let extra = serde_json::json!({ "host": spec.host, "services": spec.services, "deploy": deploy.display().to_string(), "up_wall_s": t0.elapsed().as_secs_f64(), "run_id": run.run_id, "resumed": run.resumed, "stall": stall });
        match m.write_results(&dir, world, *explorable, reason, extra) {
            Ok(summary) => {
                say(&format!(
                    "wrote {}/metrics.json: {}",
                    dir.display(),
                    summary
                ));
                summary_of_run = Some(summary);
            }
            Err(e) => say(&format!("cannot write the result folder: {e}")),
        }
    }
    if let Some(r) = recorder {
        let end_s = summary_of_run
            .as_ref()
            .and_then(|s| s.get("end_time_s"))
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(0.0);
        match r.finish(end_s, summary_of_run.as_ref()).await {
            Ok(stats) => say(&format!("recorded {stats}")),
            Err(e) => say(&format!("the recording did not close cleanly: {e}")),
        }
    }
    Ok(match end {
        End::Complete | End::Signal => ExitCode::SUCCESS,
        End::Budget => ExitCode::from(EXIT_BUDGET),
        End::Failed => ExitCode::from(EXIT_FAILED),
        End::Stalled(_) => ExitCode::from(EXIT_STALLED),
    })
}

/// The recorder of `--record` / `--view`, subscribed to this host's bus, if either was given.
async fn start_recorder(
    options: vantage_record::RecordOptions,
    bus_cfg: &vantage_bus::BusConfig,
    run_info: serde_json::Value,
) -> Result<Option<crate::record::UpRecorder>, RuntimeError> {
    if !options.is_active() {
        return Ok(None);
    }
    let view = options.view.clone();
    let recorder = vantage_record::Recorder::start(options)
        .map_err(|e| RuntimeError::config("--record/--view", e.to_string()))?;
    if let (Some((host, _)), Some(port)) = (view, recorder.view_port()) {
        say(&format!(
            "live view: ws://{host}:{port} (Foxglove: Open connection → Foxglove WebSocket; layout docs/foxglove-layout.json)"
        ));
    }
    let bus = vantage_bus::Bus::open(bus_cfg.clone(), RECORDER_NODE)
        .await
        .map_err(|e| RuntimeError::BadMessage(e.to_string()))?;
    let up = crate::record::UpRecorder::start(bus, recorder, run_info)
        .await
        .map_err(|e| RuntimeError::BadMessage(e.to_string()))?;
    Ok(Some(up))
}
