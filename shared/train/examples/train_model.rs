//! Trains one model on a dataset file, exports it as ONNX + card, and prints one line per epoch; the
//! `vantage train` command wraps the same library calls.
//!
//! `cargo run --release -p vantage-train --example train_model -- DATA.npz MODEL OUT_DIR [EPOCHS] [HIDDEN]`
//! (MODEL: cvae, cvae-joint, gain-mlp, gain-cnn, imitation; checkpoints in OUT_DIR/MODEL.ckpt)

use std::time::Instant;
use vantage_train::dataset::Dataset;
use vantage_train::train::{train, ModelType, TrainConfig, TrainEvent};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: train_model DATA.npz MODEL OUT_DIR [EPOCHS] [HIDDEN]";
    let (data, model, out) = match &args[..] {
        [d, m, o, ..] => (d, m.parse::<ModelType>()?, o),
        _ => return Err(usage.into()),
    };
    let mut config = TrainConfig::for_model(model);
    if let Some(e) = args.get(3) {
        config.max_epochs = e.parse()?;
    }
    if let Some(h) = args.get(4) {
        config.hidden = h.parse()?;
    }
    let t0 = Instant::now();
    let ds = Dataset::read(data.as_ref())?;
    eprintln!(
        "read {} rows in {:.1} s",
        ds.len(),
        t0.elapsed().as_secs_f64()
    );
    let ckpt = std::path::Path::new(out).join(format!("{}.ckpt", model.as_str()));
    let t1 = Instant::now();
    let trained = train(&ds, &config, Some(&ckpt), &mut |e| {
        if let TrainEvent::Epoch(r) = e {
            println!(
                "epoch {:3}  train {:.4}  val {:.4}  {:?}  {:.0} samples/s  {:.1} s",
                r.epoch, r.train_loss, r.val_loss, r.val_metrics, r.samples_per_s, r.wall_s
            );
        }
    })?;
    let (onnx, card) = trained.export(
        out.as_ref(),
        model.as_str(),
        &format!("train_model {}", args.join(" ")),
    )?;
    println!(
        "{}: best epoch {} val {:.4}, split {:?}, {:.1} s; wrote {} and {}",
        model.as_str(),
        trained.best_epoch,
        trained.best_val_loss(),
        trained.split,
        t1.elapsed().as_secs_f64(),
        onnx.display(),
        card.display()
    );
    Ok(())
}
