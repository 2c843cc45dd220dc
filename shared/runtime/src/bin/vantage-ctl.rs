//! `vantage-ctl`: control a running deployment.
//!
//! * `vantage-ctl swap-gain DEPLOY.toml EVALUATOR` — `raycast`, `gain_mlp:PATH`, `gain_cnn:PATH`;
//!   prints the acknowledgement; exit 0 accepted, 3 refused, 1 no answer.
//! * `vantage-ctl explore DEPLOY.toml start|stop|resume` — asks the tracker; prints its status
//!   once it has acted on the request; exit 0 acknowledged, 1 no answer.
//! * `vantage-ctl status DEPLOY.toml` — where the exploration stands and the robot's pose.
//! * `vantage-ctl inject DEPLOY.toml [ROUNDS]` — malformed bytes on every topic.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};

/// Control a running Vantage deployment as one more bus peer (it dials every service the deploy
/// file lists).
#[derive(Debug, Parser)]
#[command(name = "vantage-ctl")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Ask the gain service to switch evaluators; exit 0 accepted, 3 refused, 1 no answer in 30 s.
    SwapGain {
        /// The deployment's deploy file.
        deploy: PathBuf,
        /// `raycast`, `gain_mlp:PATH` or `gain_cnn:PATH`.
        evaluator: String,
    },
    /// Start, stop or resume the exploration; prints the tracker's status once it has acted on
    /// the request (exit 0), exit 1 when it does not answer in 10 s. Taken only from the robot's
    /// own host.
    Explore {
        /// The deployment's deploy file.
        deploy: PathBuf,
        /// `start` (with `tracker.autostart = false`), `stop` (hold the robot still) or `resume`.
        #[arg(value_parser = parse_command)]
        command: vantage_msgs::ExploreCommand,
    },
    /// Print where the exploration stands (`waiting`, `exploring`, `global`, `stopped`,
    /// `halted`, `returning`, `complete`) and the robot's pose; exit 1 when the tracker does not
    /// answer in 5 s.
    Status {
        /// The deployment's deploy file.
        deploy: PathBuf,
    },
    /// Publish malformed bytes on every topic (fault injection); prints what was sent.
    Inject {
        /// The deployment's deploy file.
        deploy: PathBuf,
        /// Rounds of malformed payloads per topic.
        #[arg(default_value_t = 3)]
        rounds: usize,
    },
}

fn parse_command(word: &str) -> Result<vantage_msgs::ExploreCommand, String> {
    vantage_msgs::ExploreCommand::parse(word)
        .ok_or_else(|| format!("{word:?} is not start, stop or resume"))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    vantage_runtime::cli::init_logging();
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("vantage-ctl: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result: anyhow::Result<ExitCode> = rt.block_on(async {
        match cli.command {
            Command::SwapGain { deploy, evaluator } => {
                let bus = vantage_runtime::ctl::client_bus(&deploy, "ctl").await?;
                let ack =
                    vantage_runtime::ctl::swap_gain(&bus, &evaluator, Duration::from_secs(30))
                        .await?;
                println!("{:?} (active {:?})", ack.outcome, ack.active);
                Ok(if vantage_runtime::ctl::accepted(&ack) {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::from(3)
                })
            }
            Command::Explore { deploy, command } => {
                let bus = vantage_runtime::ctl::client_bus(&deploy, "ctl").await?;
                let st =
                    vantage_runtime::ctl::explore(&bus, command, Duration::from_secs(10)).await?;
                println!("{}", vantage_runtime::ctl::status_line(&st, None));
                Ok(ExitCode::SUCCESS)
            }
            Command::Status { deploy } => {
                let bus = vantage_runtime::ctl::client_bus(&deploy, "ctl").await?;
                let (st, odom) = vantage_runtime::ctl::status(&bus, Duration::from_secs(5)).await?;
                println!("{}", vantage_runtime::ctl::status_line(&st, odom.as_ref()));
                Ok(ExitCode::SUCCESS)
            }
            Command::Inject { deploy, rounds } => {
                let bus = vantage_runtime::ctl::client_bus(&deploy, "ctl").await?;
                tokio::time::sleep(Duration::from_secs(1)).await;
                for line in vantage_runtime::ctl::inject(&bus, rounds, 7).await? {
                    println!("{line}");
                }
                Ok(ExitCode::SUCCESS)
            }
        }
    });
    match result {
        Ok(c) => c,
        Err(e) => {
            eprintln!("vantage-ctl: {e:#}");
            ExitCode::FAILURE
        }
    }
}
