//! Small, valid example messages for tests and benchmarks in any crate (deterministic, no RNG).

use nalgebra::{Isometry2, Point2, Vector2};

use crate::control::{
    GainEvaluator, GainSwapAck, GainSwapRequest, Heartbeat, ServiceState, SwapOutcome,
};
use crate::header::{frames, Header, Stamp};
use crate::map::{CellChange, LocalMap, MapMetaData, OccupancyGrid, OccupancyGridDelta};
use crate::plan::{
    Exploration, ExploreCommand, ExploreRequest, NextBestView, Path, PathKind, PlanReason,
    PlanRequest, PlanScope, PoseArray, TrackState, TrackerStatus,
};
use crate::sensor::{Clock, LaserScan, Odometry, PoseStamped, Twist};

fn header(robot_id: &str, seq: u64, frame: &str) -> Header {
    Header::new(robot_id, seq, Stamp::sim(12.5 + seq as f64 * 0.1), frame)
}

fn pose(x: f64, y: f64, yaw: f64) -> Isometry2<f64> {
    Isometry2::new(Vector2::new(x, y), yaw)
}

/// A 90° field-of-view scan of `rays` rays (≥ 2).
pub fn laser_scan(robot_id: &str, seq: u64, rays: usize) -> LaserScan {
    let rays = rays.max(2);
    let fov = std::f64::consts::FRAC_PI_2;
    LaserScan {
        header: header(robot_id, seq, frames::SENSOR),
        map_from_sensor: pose(1.5, -2.0, 0.3),
        angle_min_rad: -fov / 2.0,
        angle_max_rad: fov / 2.0,
        angle_increment_rad: fov / (rays - 1) as f64,
        time_increment_s: 0.0,
        scan_time_s: 0.1,
        range_min_m: 0.1,
        range_max_m: 5.2,
        ranges_m: (0..rays)
            .map(|i| {
                if i % 7 == 0 {
                    f32::INFINITY
                } else {
                    0.5 + (i % 40) as f32 * 0.1
                }
            })
            .collect(),
    }
}

/// A `width × height` local map with a wall, free space and unknown space.
pub fn local_map(robot_id: &str, seq: u64, width: u32, height: u32) -> LocalMap {
    let cells = (0..width * height)
        .map(|i| {
            if i % width == width / 2 {
                1
            } else if i < width * height / 2 {
                0
            } else {
                2
            }
        })
        .collect();
    LocalMap {
        header: header(robot_id, seq, frames::MAP),
        source_map_seq: seq,
        origin_m: Point2::new(-2.5, -2.5),
        resolution_m: 0.1,
        width,
        height,
        cells,
        map_from_robot: pose(0.0, 0.0, 1.0),
        has_reachable_unknown: true,
    }
}

/// A 20 × 10 occupancy grid.
pub fn occupancy_grid(robot_id: &str, seq: u64) -> OccupancyGrid {
    OccupancyGrid {
        header: header(robot_id, seq, frames::MAP),
        info: MapMetaData {
            resolution_m: 0.05,
            width: 20,
            height: 10,
            map_from_grid: pose(-1.0, -0.5, 0.0),
        },
        data: (0..200).map(|i| [-1i8, 0, 100][i % 3]).collect(),
    }
}

/// A delta with three changed cells on the grid of [`occupancy_grid`].
pub fn occupancy_grid_delta(robot_id: &str, seq: u64) -> OccupancyGridDelta {
    OccupancyGridDelta {
        header: header(robot_id, seq, frames::MAP),
        base_seq: seq.saturating_sub(1),
        base_stamp: Stamp::sim(seq.saturating_sub(1) as f64 * 0.2),
        info: occupancy_grid(robot_id, seq).info,
        cells: vec![
            CellChange { index: 0, value: 0 },
            CellChange {
                index: 57,
                value: 100,
            },
            CellChange {
                index: 199,
                value: -1,
            },
        ],
    }
}

/// Odometry at (1, 2) heading 45°.
pub fn odometry(robot_id: &str, seq: u64) -> Odometry {
    Odometry {
        header: header(robot_id, seq, frames::MAP),
        child_frame_id: frames::BASE_LINK.into(),
        map_from_robot: pose(1.0, 2.0, std::f64::consts::FRAC_PI_4),
        linear_mps: Vector2::new(0.4, 0.0),
        angular_radps: -0.2,
    }
}

/// A pose command.
pub fn pose_stamped(robot_id: &str, seq: u64) -> PoseStamped {
    PoseStamped {
        header: header(robot_id, seq, frames::MAP),
        pose: pose(3.0, -1.0, -2.0),
    }
}

/// A velocity command.
pub fn twist(robot_id: &str, seq: u64) -> Twist {
    Twist {
        header: header(robot_id, seq, frames::BASE_LINK),
        linear_mps: Vector2::new(0.3, 0.0),
        angular_radps: 0.5,
    }
}

/// A clock tick at 20× real time.
pub fn clock(robot_id: &str, seq: u64) -> Clock {
    Clock {
        header: Header::new(robot_id, seq, Stamp::wall(1.7e9), frames::MAP),
        sim_time_s: seq as f64 * 0.05,
        real_time_factor: 20.0,
    }
}

/// Ten candidate poses.
pub fn pose_array(robot_id: &str, seq: u64) -> PoseArray {
    PoseArray {
        header: header(robot_id, seq, frames::MAP),
        plan_seq: seq,
        local_map_seq: seq,
        poses: (0..10)
            .map(|i| pose(i as f64 * 0.3, 1.0 - i as f64 * 0.2, i as f64 * 0.6))
            .collect(),
    }
}

/// A next-best view scored by ray casting.
pub fn next_best_view(robot_id: &str, seq: u64) -> NextBestView {
    NextBestView {
        header: header(robot_id, seq, frames::MAP),
        plan_seq: seq,
        map_from_goal: pose(2.0, 1.0, 0.5),
        gain_m2: 3.25,
        time_to_reach_s: 6.5,
        utility_m2_per_s: 0.5,
        evaluator: GainEvaluator::RayCast,
    }
}

/// A three-waypoint frontier path.
pub fn path(robot_id: &str, seq: u64) -> Path {
    Path {
        header: header(robot_id, seq, frames::MAP),
        plan_seq: seq,
        kind: PathKind::GlobalFrontier,
        poses: vec![
            pose(0.0, 0.0, 0.0),
            pose(1.0, 0.0, 0.0),
            pose(1.0, 1.0, std::f64::consts::FRAC_PI_2),
        ],
    }
}

/// A local plan request after reaching a goal.
pub fn plan_request(robot_id: &str, seq: u64) -> PlanRequest {
    PlanRequest {
        header: header(robot_id, seq, frames::MAP),
        plan_seq: seq,
        reason: PlanReason::GoalReached,
        scope: PlanScope::Local,
        goal: None,
    }
}

/// A request home, to the start pose.
pub fn plan_request_home(robot_id: &str, seq: u64) -> PlanRequest {
    PlanRequest {
        header: header(robot_id, seq, frames::MAP),
        plan_seq: seq,
        reason: PlanReason::ReturnToStart,
        scope: PlanScope::Home,
        goal: Some(pose(0.5, -1.0, 1.0)),
    }
}

/// An operator's stop request.
pub fn explore_request(robot_id: &str, seq: u64) -> ExploreRequest {
    ExploreRequest {
        header: header(robot_id, seq, frames::MAP),
        request_id: seq.max(1),
        command: ExploreCommand::Stop,
    }
}

/// A request to switch to the gain CNN.
pub fn gain_swap_request(robot_id: &str, seq: u64) -> GainSwapRequest {
    GainSwapRequest {
        header: header(robot_id, seq, frames::MAP),
        request_id: seq,
        evaluator: GainEvaluator::LearnedCnn {
            model_path: "models/gain_cnn.onnx".into(),
        },
    }
}

/// A refusal of a swap.
pub fn gain_swap_ack(robot_id: &str, seq: u64) -> GainSwapAck {
    GainSwapAck {
        header: header(robot_id, seq, frames::MAP),
        request_id: seq,
        outcome: SwapOutcome::Refused {
            reason: "model file models/gain_cnn.onnx not found".into(),
        },
        active: GainEvaluator::RayCast,
    }
}

/// Tracker progress.
pub fn tracker_status(robot_id: &str, seq: u64) -> TrackerStatus {
    TrackerStatus {
        header: header(robot_id, seq, frames::MAP),
        plan_seq: seq,
        state: TrackState::Following,
        distance_to_goal_m: 1.25,
        stuck_moves: 2,
        exploration: Exploration::Global,
        request_id: 7,
        home: Some(pose(0.5, -1.0, 1.0)),
    }
}

/// A heartbeat of a degraded mapper.
pub fn heartbeat(robot_id: &str, seq: u64) -> Heartbeat {
    Heartbeat {
        header: Header::new(robot_id, seq, Stamp::wall(1.7e9), frames::MAP),
        service: "mapper".into(),
        state: ServiceState::Degraded {
            reason: "no scan for 2 s".into(),
        },
        uptime_s: 42.0,
        messages_in: 10,
        messages_out: 9,
        decode_errors: 1,
    }
}
