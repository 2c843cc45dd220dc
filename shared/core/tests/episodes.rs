//! Whole episodes in the lab runner: both presets, both planners, on the demo maze and generated worlds.
//! Assert completion, zero collisions, metric consistency and determinism per seed.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vantage_core::audit::audit_trajectory;
use vantage_core::builtin::{demo_maze, generated};
use vantage_core::planner::nbvp::NbvpPlanner;
use vantage_core::planner::{LocalPlanner, SamplingPlanner};
use vantage_core::{run_episode, EndReason, EpisodeConfig, EpisodeResult, Preset};

fn run(
    world_start: (vantage_core::World, vantage_core::GridPose),
    planner: &mut dyn LocalPlanner,
    preset: Preset,
    seed: u64,
) -> EpisodeResult {
    let (world, start) = world_start;
    let cfg = EpisodeConfig::preset(preset, world.truth.resolution_m());
    let r = run_episode(
        &world,
        start,
        planner,
        &cfg,
        &mut ChaCha8Rng::seed_from_u64(seed),
        &mut |_| {},
    )
    .expect("episode runs");
    check_consistent(&r, &world.truth);
    r
}

/// The run's own bookkeeping, and an audit of the driven trajectory against the ground truth that
/// shares no code with the simulator's move checks (`vantage_core::audit`): a collision the
/// simulator let through would show here.
fn check_consistent(r: &EpisodeResult, truth: &vantage_core::OccupancyGrid) {
    let audit = audit_trajectory(truth, r);
    assert!(
        audit.violations.is_empty(),
        "{}: the driven trajectory hits the ground truth: {:?}",
        r.method,
        &audit.violations[..audit.violations.len().min(5)]
    );
    assert!(audit.segments > 0, "nothing was driven");
    assert!(
        (audit.driven_vox - r.distance_vox).abs() <= 1e-6 * r.distance_vox.max(1.0),
        "reported distance {} vox, the trajectory is {} vox long",
        r.distance_vox,
        audit.driven_vox
    );
    assert!(
        r.explored_fraction() <= 1.0,
        "explored {} of the explorable area",
        r.explored_fraction()
    );
    assert_eq!(r.collisions, 0, "{}: no collision in any episode", r.method);
    assert_eq!(
        r.plan_ms.len(),
        r.local_steps + r.global_calls.failed,
        "one timing per planning call"
    );
    assert!(r
        .series
        .windows(2)
        .all(|w| w[1].time_s >= w[0].time_s && w[1].known_cells >= w[0].known_cells));
    let t90 = r.time_to_fraction(0.9);
    if r.explored_fraction() >= 0.9 {
        assert!(t90.is_some_and(|t| t <= r.end_time_s));
    }
}

#[test]
fn uniform_explores_the_demo_maze_in_the_paper_preset() {
    let r = run(
        demo_maze().unwrap(),
        &mut SamplingPlanner::uniform(10),
        Preset::Paper,
        1,
    );
    eprintln!(
        "paper uniform N=10: {:?} at {:.1} min, {:.3} explored, {} steps, dist {:.0} vox, globals {:?}, plan {:.3} ms",
        r.end_reason,
        r.end_time_s / 60.0,
        r.explored_fraction(),
        r.local_steps,
        r.distance_vox,
        r.global_calls,
        r.mean_plan_ms()
    );
    assert_eq!(r.end_reason, EndReason::Complete);
    assert!(r.explored_fraction() > 0.99, "{}", r.explored_fraction());
    // Teleports: the global moves add no distance, so distance ≤ v_max · t.
    assert!(r.distance_vox <= 5.0 * r.end_time_s);
    let again = run(
        demo_maze().unwrap(),
        &mut SamplingPlanner::uniform(10),
        Preset::Paper,
        1,
    );
    assert_eq!(again.series, r.series, "same seed, same run");
}

#[test]
fn default_preset_drives_its_global_paths() {
    let r = run(
        demo_maze().unwrap(),
        &mut SamplingPlanner::uniform(10),
        Preset::Default,
        2,
    );
    eprintln!(
        "default uniform N=10: {:?} at {:.1} min, {:.3} explored, {} steps, dist {:.0} m, globals {:?}",
        r.end_reason,
        r.end_time_s / 60.0,
        r.explored_fraction(),
        r.local_steps,
        r.distance_m(),
        r.global_calls
    );
    assert_eq!(r.end_reason, EndReason::Complete);
    assert!(r.explored_fraction() > 0.98);
    assert!(
        r.trajectory.iter().all(|p| !p.teleported),
        "default never teleports"
    );
}

#[test]
fn nbvp_completes_a_generated_maze() {
    let r = run(
        generated("maze", 11).unwrap(),
        &mut NbvpPlanner::new(5),
        Preset::Paper,
        3,
    );
    eprintln!(
        "nbvp N=5 maze-11: {:?} at {:.1} min, {:.3}",
        r.end_reason,
        r.end_time_s / 60.0,
        r.explored_fraction()
    );
    // RH-NBVP completes this maze like the Uniform planner does (the paper's Table II has it
    // complete every world, slower): the whole explorable area, not half of it.
    assert_eq!(r.end_reason, EndReason::Complete);
    assert!(r.explored_fraction() > 0.99, "{}", r.explored_fraction());
}
