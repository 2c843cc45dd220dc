//! Golden tests against the authors' code: `tests/fixtures/reference/demo_maze/golden.json` (values computed
//! by their Python at the demo start pose, paper preset). Exact, not approximate.

use serde_json::Value;
use std::path::PathBuf;
use vantage_core::builtin::demo_maze;
use vantage_core::encoding::{cnn_map, cvae_condition, gain_mlp_pose, pool_priority, LocalMap};
use vantage_core::grid::{Cell, CellCounts};
use vantage_core::mapfile::{load_map_yaml, load_text_grid};
use vantage_core::motion::{MotionModel, RobotProfile};
use vantage_core::planner::{Candidate, PlanContext, RaycastGain};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::sim::{Robot, SegmentCheck};

fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/reference/demo_maze")
}

fn golden() -> Value {
    let path = reference_dir().join("golden.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "golden file {} is missing ({e}); it ships in the repository (tests/fixtures/reference)",
            path.display()
        )
    });
    serde_json::from_str(&text).expect("golden.json parses")
}

fn start_robot() -> (vantage_core::World, Robot) {
    let (world, start) = demo_maze().expect("built-in demo maze loads");
    let p = RobotProfile::paper();
    let sensor = Sensor::new(p.fov_deg, p.range_m, 0.2, SensorModel::PaperSampled);
    let motion = MotionModel::for_resolution(&p, 0.2);
    let robot = Robot::start(
        &world,
        start,
        sensor,
        motion,
        SegmentCheck::PaperSampled,
        2.0,
    );
    (world, robot)
}

fn as_usize(v: &Value) -> usize {
    v.as_u64().expect("integer") as usize
}

#[test]
fn builtin_demo_maze_matches_the_reference_files() {
    let (world, _) = demo_maze().unwrap();
    let g = golden();
    let counts = world.truth.counts();
    assert_eq!(counts.free, as_usize(&g["gt_counts"]["free"]));
    assert_eq!(counts.occupied, as_usize(&g["gt_counts"]["occupied"]));
    let from_yaml = load_map_yaml(&reference_dir().join("demo_maze.yaml")).unwrap();
    let from_text = load_text_grid(&reference_dir().join("ground_truth.txt"), 0.2).unwrap();
    assert_eq!(from_yaml.cells(), world.truth.cells());
    assert_eq!(from_text.cells(), world.truth.cells());
}

#[test]
fn startup_observed_map_matches_exactly() {
    let (world, robot) = start_robot();
    let g = golden();
    let c = &g["initial_observed_counts"];
    assert_eq!(
        robot.observed.counts(),
        CellCounts {
            free: as_usize(&c["free"]),
            occupied: as_usize(&c["occupied"]),
            unknown: as_usize(&c["unknown"]),
        }
    );
    let reference = load_text_grid(&reference_dir().join("initial_observed.txt"), 0.2).unwrap();
    assert_eq!(
        reference.cells(),
        robot.observed.cells(),
        "cell-by-cell start-up map"
    );
    assert_eq!(robot.known_cells(), 563 + 14);
    let (_, start) = demo_maze().unwrap();
    assert_eq!(
        world.explorable_area(&start),
        as_usize(&g["explorable_area"])
    );
}

#[test]
fn local_window_pooling_condition_and_downsample_match_exactly() {
    let (_, robot) = start_robot();
    let g = golden();
    let local = LocalMap::crop(&robot.observed, &robot.pose, 50);
    assert_eq!(
        local.start.0 as u64,
        g["local_submap_window"]["x_start"].as_u64().unwrap()
    );
    assert_eq!(
        local.start.1 as u64,
        g["local_submap_window"]["y_start"].as_u64().unwrap()
    );
    let pooled: Vec<u64> = pool_priority(&local.grid, 5)
        .into_iter()
        .map(u64::from)
        .collect();
    let want: Vec<u64> = g["pooled10_rowmajor"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(pooled, want);
    let cond = cvae_condition(&local);
    let want: Vec<f32> = g["cond200"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as f32)
        .collect();
    assert_eq!(cond, want);
    let down = cnn_map(&local);
    let want: Vec<f32> = g["downsample25_rowmajor"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap() as f32)
        .collect();
    assert_eq!(down, want);
    assert!(local.grid.cells().contains(&Cell::Free));
}

#[test]
fn raycast_gains_and_coord_transform_match_at_every_listed_pose() {
    let (_, robot) = start_robot();
    let g = golden();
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
    let mut raycast = RaycastGain::default();
    let poses = g["poses"].as_array().unwrap();
    assert_eq!(poses.len(), 8);
    for p in poses {
        let (dx, dy, yaw) = (
            p["x"].as_f64().unwrap(),
            p["y"].as_f64().unwrap(),
            p["yaw"].as_f64().unwrap(),
        );
        let gain = raycast.gain_of(&ctx, &Candidate::new(dx, dy, yaw));
        assert_eq!(
            gain,
            as_usize(&p["raycast_unknown_count"]),
            "ray-cast gain at ({dx}, {dy}, {yaw})"
        );
        let ct = gain_mlp_pose(dx, dy, yaw);
        for (k, want) in p["coord_transform"].as_array().unwrap().iter().enumerate() {
            assert!(
                (ct[k] - want.as_f64().unwrap()).abs() < 1e-12,
                "coord_transform[{k}] at ({dx}, {dy}, {yaw})"
            );
        }
    }
}
