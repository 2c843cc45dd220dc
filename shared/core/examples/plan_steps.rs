//! Runs a fixed number of Uniform planning steps at the demo maze start state (paper preset): a
//! deterministic workload for instruction counting (`valgrind --tool=callgrind`), which, unlike wall
//! time, does not depend on what else the machine is doing.
//!
//! `cargo run --release -p vantage-core --example plan_steps -- [N] [STEPS]`

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::builtin::demo_maze;
use vantage_core::encoding::LocalMap;
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::{LocalPlanner, PlanContext, SamplingPlanner};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::{Robot, SegmentCheck};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(50);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(200);
    let (world, start) = demo_maze().expect("demo maze");
    let p = RobotProfile::paper();
    let robot = Robot::start(
        &world,
        start,
        Sensor::new(p.fov_deg, p.range_m, 0.2, SensorModel::PaperSampled),
        MotionModel::for_resolution(&p, 0.2),
        SegmentCheck::PaperSampled,
        2.0,
    );
    let local = LocalMap::crop(&robot.observed, &robot.pose, 50);
    let ctx = PlanContext {
        observed: &robot.observed,
        free_space: &robot.observed,
        local: &local,
        pose: robot.pose,
        sensor: &robot.sensor,
        motion: &robot.motion,
        segment_check: SegmentCheck::PaperSampled,
        half_extent_vox: 25,
    };
    let mut planner = SamplingPlanner::uniform(n);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let t0 = std::time::Instant::now();
    let mut tries = 0;
    for _ in 0..steps {
        tries += planner
            .plan(&ctx, &mut rng)
            .expect("plan")
            .expect("feasible")
            .tries;
    }
    let per_step = t0.elapsed().as_secs_f64() / steps as f64;
    println!(
        "N={n}: {steps} steps, {:.1} tries/step, {:.3} ms/step",
        tries as f64 / steps as f64,
        per_step * 1e3
    );
}
