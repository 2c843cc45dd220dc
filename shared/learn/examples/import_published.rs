//! Imports the authors' published weights into ONNX + card files.
//!
//! `cargo run -p vantage-learn --example import_published -- <npz_dir> <out_dir>`
//! (from the workspace root: `tests/fixtures/reference/published_weights models/published`).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [npz_dir, out_dir] = args.as_slice() else {
        eprintln!("usage: import_published <npz_dir> <out_dir>");
        return ExitCode::from(2);
    };
    match vantage_learn::import_published(&PathBuf::from(npz_dir), &PathBuf::from(out_dir)) {
        Ok(models) => {
            for m in models {
                println!(
                    "{} {} ({} bytes) + {}",
                    m.kind,
                    m.onnx_path.display(),
                    m.onnx_bytes,
                    m.card_path.display()
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("import failed: {e}");
            ExitCode::FAILURE
        }
    }
}
