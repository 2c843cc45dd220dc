//! `vantage-up DEPLOY.toml [--out DIR]`: the supervisor behind `vantage up` (which execs it).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut deploy = None;
    let mut out = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = it.next().map(PathBuf::from),
            "-h" | "--help" => {
                println!("usage: vantage up DEPLOY.toml [--out DIR]");
                return ExitCode::SUCCESS;
            }
            other if deploy.is_none() => deploy = Some(PathBuf::from(other)),
            other => {
                eprintln!("vantage up: unexpected argument {other:?}");
                return ExitCode::from(2);
            }
        }
    }
    let Some(deploy) = deploy else {
        eprintln!("usage: vantage up DEPLOY.toml [--out DIR]");
        return ExitCode::from(2);
    };
    vantage_runtime::cli::init_logging();
    match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt.block_on(vantage_runtime::supervisor::run(&deploy, out)),
        Err(e) => {
            eprintln!("vantage up: cannot start the async runtime: {e}");
            ExitCode::FAILURE
        }
    }
}
