//! `vantage-ctl`: control a running deployment.
//!
//! * `vantage-ctl swap-gain DEPLOY.toml EVALUATOR` — `raycast`, `gain_mlp:PATH`, `gain_cnn:PATH`;
//!   prints the acknowledgement; exit 0 accepted, 3 refused, 1 no answer.
//! * `vantage-ctl inject DEPLOY.toml [ROUNDS]` — malformed bytes on every topic.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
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
    let usage = "usage: vantage-ctl swap-gain DEPLOY.toml EVALUATOR | vantage-ctl inject DEPLOY.toml [ROUNDS]";
    let result: anyhow::Result<ExitCode> = rt.block_on(async {
        match args
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>()
            .as_slice()
        {
            ["swap-gain", deploy, evaluator] => {
                let bus = vantage_runtime::ctl::client_bus(&PathBuf::from(deploy), "ctl").await?;
                let ack = vantage_runtime::ctl::swap_gain(&bus, evaluator, Duration::from_secs(30))
                    .await?;
                println!("{:?} (active {:?})", ack.outcome, ack.active);
                Ok(if vantage_runtime::ctl::accepted(&ack) {
                    ExitCode::SUCCESS
                } else {
                    ExitCode::from(3)
                })
            }
            ["inject", deploy, rest @ ..] => {
                let rounds = rest.first().and_then(|r| r.parse().ok()).unwrap_or(3);
                let bus = vantage_runtime::ctl::client_bus(&PathBuf::from(deploy), "ctl").await?;
                tokio::time::sleep(Duration::from_secs(1)).await;
                for line in vantage_runtime::ctl::inject(&bus, rounds, 7).await? {
                    println!("{line}");
                }
                Ok(ExitCode::SUCCESS)
            }
            _ => {
                eprintln!("{usage}");
                Ok(ExitCode::from(2))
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
