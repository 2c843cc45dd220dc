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

/// Two rooms of a 0.05 m scan map, 8 × 6 m, split by a wall (x = 80..=81 cells) with one real
/// door 1 m wide (y = 20..40) and two one-cell holes (y = 70 and y = 100) like the gaps a lidar
/// map leaves in walls. A point robot fits through the holes; a TurtleBot3 Burger does not.
fn scan_map_rooms() -> vantage_core::World {
    use vantage_core::{Cell, OccupancyGrid};
    let (nx, ny) = (160usize, 120usize);
    let mut g = OccupancyGrid::new(nx, ny, 0.05, nalgebra::Point2::origin(), Cell::Free);
    for x in 0..nx {
        for y in 0..ny {
            let border = x < 2 || y < 2 || x >= nx - 2 || y >= ny - 2;
            let wall = (80..=81).contains(&x) && !(20..40).contains(&y) && y != 70 && y != 100;
            if border || wall {
                g.set(x, y, Cell::Occupied);
            }
        }
    }
    vantage_core::World {
        name: "scan-map-rooms".into(),
        truth: g,
    }
}

#[test]
fn a_burger_explores_a_scan_map_through_the_door_never_the_holes() {
    use vantage_core::motion::RobotProfile;
    let world = scan_map_rooms();
    let start = vantage_core::GridPose::new(nalgebra::Point2::new(40.0, 80.0), 0.0);
    let burger = RobotProfile::turtlebot3_burger();
    let cfg = EpisodeConfig::preset(Preset::Default, 0.05).with_robot(burger, 0.05);
    let r = run_episode(
        &world,
        start,
        &mut SamplingPlanner::uniform(10),
        &cfg,
        &mut ChaCha8Rng::seed_from_u64(5),
        &mut |_| {},
    )
    .expect("episode runs");
    eprintln!(
        "burger uniform N=10 on the scan-map rooms: {:?} at {:.1} min, {:.3} explored, {} steps, {:.1} m",
        r.end_reason,
        r.end_time_s / 60.0,
        r.explored_fraction(),
        r.local_steps,
        r.distance_m()
    );
    // The audit holds the body to its radius from every wall (the profile's radius_m > 0).
    check_consistent(&r, &world.truth);
    // Every crossing of the dividing wall is through the door.
    let mut crossings = 0;
    for w in r.trajectory.windows(2) {
        let (a, b) = (w[0].pose.position, w[1].pose.position);
        if (a.x - 80.5) * (b.x - 80.5) < 0.0 {
            crossings += 1;
            let y = a.y + (b.y - a.y) * (80.5 - a.x) / (b.x - a.x);
            assert!(
                (20.0..40.0).contains(&y),
                "crossed the wall at y = {y}, not the door"
            );
        }
    }
    assert!(
        crossings > 0,
        "the second room is explored through the door"
    );
    assert_eq!(r.end_reason, EndReason::Complete);
    assert!(r.explored_fraction() > 0.9, "{}", r.explored_fraction());
}

#[test]
fn a_start_where_the_body_overlaps_a_wall_is_refused_by_name() {
    let world = scan_map_rooms();
    let cfg = EpisodeConfig::preset(Preset::Default, 0.05).with_robot(
        vantage_core::motion::RobotProfile::turtlebot3_burger(),
        0.05,
    );
    // Two cells from the border wall: a free cell, but the 2.1-cell disc overlaps the wall.
    let start = vantage_core::GridPose::new(nalgebra::Point2::new(3.0, 60.0), 0.0);
    let err = run_episode(
        &world,
        start,
        &mut SamplingPlanner::uniform(10),
        &cfg,
        &mut ChaCha8Rng::seed_from_u64(1),
        &mut |_| {},
    )
    .expect_err("the body does not fit there");
    assert!(err.to_string().contains("body"), "{err}");
}

#[test]
fn frontiers_behind_gaps_narrower_than_the_body_end_the_run_as_out_of_reach() {
    use vantage_core::motion::RobotProfile;
    let mut world = scan_map_rooms();
    // Close the door: only the one-cell holes lead to the second room.
    for x in 80..=81 {
        for y in 20..40 {
            world.truth.set(x, y, vantage_core::Cell::Occupied);
        }
    }
    let start = vantage_core::GridPose::new(nalgebra::Point2::new(40.0, 80.0), 0.0);
    let run_with = |profile: RobotProfile| {
        let cfg = EpisodeConfig::preset(Preset::Default, 0.05).with_robot(profile, 0.05);
        run_episode(
            &world,
            start,
            &mut SamplingPlanner::uniform(10),
            &cfg,
            &mut ChaCha8Rng::seed_from_u64(6),
            &mut |_| {},
        )
        .expect("episode runs")
    };
    let burger = run_with(RobotProfile::turtlebot3_burger());
    check_consistent(&burger, &world.truth);
    assert_eq!(burger.end_reason, EndReason::OutOfReach);
    assert!(
        burger.trajectory.iter().all(|p| p.pose.position.x < 80.0),
        "the body never leaves the first room"
    );
    // A point robot with the same lidar and drive squeezes through a hole and finishes.
    let point = run_with(RobotProfile {
        radius_m: 0.0,
        safety_margin_m: 0.0,
        ..RobotProfile::turtlebot3_burger()
    });
    assert_eq!(point.end_reason, EndReason::Complete);
    assert!(point.explored_fraction() > burger.explored_fraction());
}

#[test]
fn a_burger_explores_five_office_floors_at_5_cm() {
    use vantage_core::motion::RobotProfile;
    let burger = RobotProfile::turtlebot3_burger();
    for seed in 1..=5 {
        let (world, start) = generated("building", seed).expect("building");
        assert_eq!(world.truth.resolution_m(), 0.05);
        let cfg = EpisodeConfig::preset(Preset::Default, 0.05).with_robot(burger.clone(), 0.05);
        let r = run_episode(
            &world,
            start,
            &mut SamplingPlanner::uniform(10),
            &cfg,
            &mut ChaCha8Rng::seed_from_u64(seed),
            &mut |_| {},
        )
        .expect("episode runs");
        eprintln!(
            "burger on {}: {:?} at {:.1} min, {:.3} explored, t90 {:.1} min, {:.0} m, {} steps, {:.2} ms a step",
            world.name,
            r.end_reason,
            r.end_time_s / 60.0,
            r.explored_fraction(),
            r.time_to_fraction(0.9).unwrap_or(f64::NAN) / 60.0,
            r.distance_m(),
            r.local_steps,
            r.mean_plan_ms()
        );
        // The audit holds the body to its radius from every wall of the ground truth.
        check_consistent(&r, &world.truth);
        assert_eq!(r.end_reason, EndReason::Complete, "{}", world.name);
        assert!(
            r.explored_fraction() > 0.97,
            "{}: {}",
            world.name,
            r.explored_fraction()
        );
    }
}
