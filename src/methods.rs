//! The planners `vantage` knows by name, and how to build one for a given N.
//!
//! One registry for `explore` and `eval`, so a method name means the same everywhere.

use anyhow::{bail, Result};
use vantage_core::planner::nbvp::NbvpPlanner;
use vantage_core::planner::{LocalPlanner, SamplingPlanner};

/// Method names accepted by `--planner` and in protocol files.
pub const METHODS: &[&str] = &["uniform", "nbvp"];

/// Options that shape a planner beyond its name and N.
#[derive(Clone, Copy, Debug)]
pub struct MethodOptions {
    /// Yaws tried per feasible position (orientation optimisation); 1 = off.
    pub orientations: usize,
}

impl Default for MethodOptions {
    fn default() -> Self {
        Self { orientations: 1 }
    }
}

/// Builds the planner `name` with `n` samples.
pub fn build(name: &str, n: usize, options: MethodOptions) -> Result<Box<dyn LocalPlanner>> {
    if n == 0 {
        bail!("the number of samples N must be at least 1 (got 0)");
    }
    if options.orientations == 0 {
        bail!("--orientations must be at least 1 (got 0)");
    }
    Ok(match name {
        "uniform" => Box::new(SamplingPlanner::uniform(n).with_orientation_optimisation(options.orientations)),
        "nbvp" => Box::new(NbvpPlanner::new(n)),
        other => bail!("unknown planner `{other}`; known planners: {}", METHODS.join(", ")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_methods_build_and_bad_ones_are_refused() {
        for m in METHODS {
            assert_eq!(build(m, 5, MethodOptions::default()).unwrap().name(), *m);
        }
        let e = build("uniform", 0, MethodOptions::default()).err().expect("N = 0 is refused").to_string();
        assert!(e.contains("at least 1"), "{e}");
        let e = build("magic", 5, MethodOptions::default()).err().expect("unknown name is refused").to_string();
        assert!(e.contains("unknown planner `magic`") && e.contains("uniform"), "{e}");
    }
}
