//! The time a move takes, three ways that must agree: the core's motion model (what the planners
//! divide gains by), the tracker's control law driving the sim bridge's kinematics (what the
//! runtime does), and the lab simulator (which executes the motion model itself). For every
//! profile — the paper's omnidirectional point and the differential-drive TurtleBot3s — and a set
//! of moves ahead, sideways, behind and in place.
//!
//! Stated tolerance: the driven time is within 8 % + 0.1 s of the predicted one (the control law
//! ramps at 90 % of the acceleration limit, decides once per 20 ms control period and counts a goal
//! reached within 5 cm / 0.05 rad, and a unicycle starts driving as its heading error falls below
//! 0.3 rad; measured: 0.4–7 % faster than predicted), the driven path
//! stays within 2 cm (the TurtleBot3 profiles' safety margin) of the straight segment the planners
//! checked, and a unicycle never moves sideways.

use nalgebra::{Isometry2, Vector2};
use vantage_core::motion::{shortest_yaw_diff, Drive, RobotProfile};
use vantage_sim_bridge::Kinematics;
use vantage_tracker::control::{control, ramp_time_s};

/// Control period (s): the tracker's, at the sim bridge's default 50 Hz odometry.
const PERIOD_S: f64 = 0.02;
/// Integration step of the sim bridge (s), its default.
const STEP_S: f64 = 0.01;
/// The tracker's default goal tolerances (m, rad).
const TOL_M: f64 = 0.05;
const TOL_RAD: f64 = 0.05;

/// What driving one move with the tracker on the sim bridge gave.
struct Driven {
    time_s: f64,
    /// Largest sideways (base-frame y) speed seen (m/s).
    max_sideways_mps: f64,
    /// Largest distance from the straight segment start → goal (m): what the planners checked.
    max_off_line_m: f64,
}

/// Drives from `start` to `goal` in an empty world: the tracker's command once per period, the
/// sim bridge's kinematics every step, until the tracker's arrival rule holds (within the
/// tolerances and at rest).
fn drive(p: &RobotProfile, start: Isometry2<f64>, goal: Isometry2<f64>) -> Driven {
    let world = vantage_core::OccupancyGrid::new(
        400,
        400,
        0.05,
        nalgebra::Point2::new(-10.0, -10.0),
        vantage_core::Cell::Free,
    );
    let mut k = Kinematics::at_rest(start);
    let from = start.translation.vector;
    let mut t = 0.0;
    let mut max_sideways: f64 = 0.0;
    let mut max_off_line: f64 = 0.0;
    let line = goal.translation.vector - from;
    let off_line = |p: Vector2<f64>| {
        let len2 = line.norm_squared();
        let t = if len2 > 0.0 {
            ((p - from).dot(&line) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (from + line * t)).norm()
    };
    let steps = (PERIOD_S / STEP_S).round() as usize;
    while t < 120.0 {
        let d = (goal.translation.vector - k.map_from_robot.translation.vector).norm();
        let dpsi = shortest_yaw_diff(k.map_from_robot.rotation.angle(), goal.rotation.angle());
        let at_rest = k.velocity_map_mps.norm() < 0.05 && k.yaw_rate_radps.abs() < 0.1;
        if d < TOL_M && dpsi.abs() < TOL_RAD && at_rest {
            break;
        }
        let (v, w) = control(
            p,
            &k.map_from_robot,
            k.yaw_rate_radps,
            &from,
            &goal,
            PERIOD_S,
            TOL_M,
            TOL_RAD,
        );
        for _ in 0..steps {
            assert!(!k.step(v, w, STEP_S, p, &world), "nothing to hit here");
            max_sideways = max_sideways.max(k.velocity_base_mps().y.abs());
            max_off_line = max_off_line.max(off_line(k.map_from_robot.translation.vector));
            t += STEP_S;
        }
    }
    Driven {
        time_s: t,
        max_sideways_mps: max_sideways,
        max_off_line_m: max_off_line,
    }
}

#[test]
fn the_tracker_on_the_sim_bridge_takes_the_time_the_motion_model_predicts() {
    let start = Isometry2::new(Vector2::new(0.0, 0.0), 0.0);
    let moves = [
        ("1 m ahead", Vector2::new(1.0, 0.0), 0.0),
        (
            "1 m to the left, ending backwards",
            Vector2::new(0.0, 1.0),
            3.0,
        ),
        ("0.6 m behind", Vector2::new(-0.6, 0.0), 0.0),
        ("2 m diagonally", Vector2::new(1.4, 1.4), 0.8),
        ("a turn in place", Vector2::new(0.0, 0.0), -2.0),
    ];
    for p in [
        RobotProfile::paper(),
        RobotProfile::turtlebot3_burger(),
        RobotProfile::turtlebot3_waffle(),
    ] {
        for (what, offset, yaw) in moves {
            let goal = Isometry2::new(offset, yaw);
            let predicted = ramp_time_s(&p, &start, &goal);
            let driven = drive(&p, start, goal);
            eprintln!(
                "{:18} {what:34} predicted {predicted:6.2} s, driven {:6.2} s",
                p.name, driven.time_s
            );
            assert!(
                (driven.time_s - predicted).abs() <= 0.08 * predicted + 0.1,
                "{} {what}: predicted {predicted:.2} s, driven {:.2} s",
                p.name,
                driven.time_s
            );
            // The planners checked the straight segment with the safety margin (2 cm for the
            // TurtleBot3s): the driven path stays within it.
            assert!(
                driven.max_off_line_m < 0.02,
                "{} {what}: {:.3} m off the planned line",
                p.name,
                driven.max_off_line_m
            );
            if p.drive == Drive::Differential {
                assert!(
                    driven.max_sideways_mps < 1e-9,
                    "{} {what}: a unicycle moved sideways at {} m/s",
                    p.name,
                    driven.max_sideways_mps
                );
            }
        }
    }
}

#[test]
fn a_differential_robot_is_slower_than_an_omnidirectional_one_where_it_must_turn() {
    // The same limits, the two drives: a sideways goal costs the unicycle two turns.
    let burger = RobotProfile::turtlebot3_burger();
    let omni = RobotProfile {
        drive: Drive::Omnidirectional,
        ..burger.clone()
    };
    let start = Isometry2::new(Vector2::new(0.0, 0.0), 0.0);
    let goal = Isometry2::new(Vector2::new(0.0, 1.0), 0.0);
    let (d, o) = (drive(&burger, start, goal), drive(&omni, start, goal));
    assert!(
        d.time_s > o.time_s + 0.5,
        "unicycle {:.2} s, omnidirectional {:.2} s",
        d.time_s,
        o.time_s
    );
    assert!(
        o.max_sideways_mps > 0.1,
        "the omnidirectional robot slides sideways"
    );
}
