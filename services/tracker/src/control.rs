//! The tracker's control law: the velocity command that drives the robot rest to rest along a
//! straight line to a goal pose within the profile's limits, and the ramp time such a move takes.
//! Pure functions of the pose, the goal and the profile (metres, radians, seconds; map frame in,
//! base frame out).
//!
//! An omnidirectional robot translates and turns at once. A differential-drive robot (a TurtleBot3)
//! gets forward speed and yaw rate only — the `linear.x` and `angular.z` of a ROS `cmd_vel` — and
//! moves as the core's motion model times it ([`MotionModel::plan_move`]): it turns in place
//! towards the goal, drives forward steering at it, then turns in place to the goal's yaw.

use nalgebra::{Isometry2, Rotation2, Vector2};
use vantage_core::motion::{shortest_yaw_diff, Drive, MotionModel, RobotProfile};

/// A differential-drive robot drives at full speed (steering) when it heads within this of the
/// goal (rad); between this and [`TURN_IN_PLACE_RAD`] its speed fades linearly to 0, so a heading
/// that wobbles around the threshold never switches the speed on and off.
pub const HEADING_TOLERANCE_RAD: f64 = 0.05;

/// Beyond this heading error (rad) a differential-drive robot turns in place.
pub const TURN_IN_PLACE_RAD: f64 = 0.3;

const _: () = assert!(TURN_IN_PLACE_RAD > HEADING_TOLERANCE_RAD);

/// Yaw rate (rad/s) that turns by `error_rad` rest to rest within the profile's limits without
/// overshooting within one control period; 0 inside `deadband_rad`.
fn turn_rate(p: &RobotProfile, error_rad: f64, period_s: f64, deadband_rad: f64) -> f64 {
    if error_rad.abs() < deadband_rad {
        return 0.0;
    }
    error_rad.signum()
        * p.max_yaw_rate_radps
            .min(0.9 * (2.0 * p.max_yaw_accel_radps2 * error_rad.abs()).sqrt())
            .min(error_rad.abs() / (2.0 * period_s))
}

/// Speed (m/s) that covers `distance_m` rest to rest within the profile's limits without
/// overshooting within one control period; 0 inside `deadband_m`.
fn drive_speed(p: &RobotProfile, distance_m: f64, period_s: f64, deadband_m: f64) -> f64 {
    if distance_m < deadband_m {
        return 0.0;
    }
    p.max_speed_mps
        .min(0.9 * (2.0 * p.max_accel_mps2 * distance_m).sqrt())
        .min(distance_m / (2.0 * period_s))
}

/// The command (base frame: forward speed in `x`, never sideways; yaw rate) that drives a
/// differential-drive robot at `pose` to `goal`: turn in place while the heading error exceeds
/// [`TURN_IN_PLACE_RAD`], drive forward steering at it (full speed within
/// [`HEADING_TOLERANCE_RAD`], fading to 0 between the two), and at the goal (within half the tolerance `tol_m`, or within it and
/// not facing it) turn in place to its yaw.
pub fn control_differential(
    p: &RobotProfile,
    pose: &Isometry2<f64>,
    goal: &Isometry2<f64>,
    period_s: f64,
    tol_m: f64,
    tol_rad: f64,
) -> (Vector2<f64>, f64) {
    let e = goal.translation.vector - pose.translation.vector;
    let d = e.norm();
    let yaw = pose.rotation.angle();
    let heading_error = shortest_yaw_diff(yaw, e.y.atan2(e.x));
    // At the goal — or inside its tolerance and not facing it, where turning to face it only to
    // turn back would waste time — the last turn, in place.
    if d < tol_m * 0.5 || (d < tol_m && heading_error.abs() > HEADING_TOLERANCE_RAD) {
        let dpsi = shortest_yaw_diff(yaw, goal.rotation.angle());
        return (
            Vector2::zeros(),
            turn_rate(p, dpsi, period_s, tol_rad * 0.5),
        );
    }
    let w = turn_rate(p, heading_error, period_s, 0.0);
    let fade = ((TURN_IN_PLACE_RAD - heading_error.abs())
        / (TURN_IN_PLACE_RAD - HEADING_TOLERANCE_RAD))
        .clamp(0.0, 1.0);
    let v = drive_speed(p, d, period_s, 0.0) * fade * heading_error.cos();
    (Vector2::new(v, 0.0), w)
}

/// The velocity command (base frame) that drives `pose` from `from` along the straight line to
/// `goal` within the profile's limits (a differential-drive profile: [`control_differential`]). `period_s` is the control period: speeds never overshoot
/// within one period, and the base-frame command is rotated for the yaw the robot will have while
/// it applies it (`yaw_rate_radps` × 1.5 periods ahead), so turning while driving stays on the line.
/// A cross-track error is pulled back at 5 /s.
#[allow(clippy::too_many_arguments)]
pub fn control(
    p: &RobotProfile,
    pose: &Isometry2<f64>,
    yaw_rate_radps: f64,
    from: &Vector2<f64>,
    goal: &Isometry2<f64>,
    period_s: f64,
    tol_m: f64,
    tol_rad: f64,
) -> (Vector2<f64>, f64) {
    if p.drive == Drive::Differential {
        return control_differential(p, pose, goal, period_s, tol_m, tol_rad);
    }
    let here = pose.translation.vector;
    let e = goal.translation.vector - here;
    let d = e.norm();
    let speed = drive_speed(p, d, period_s, tol_m * 0.5);
    let mut v_map = if d > 0.0 {
        e * (speed / d)
    } else {
        Vector2::zeros()
    };
    let line = goal.translation.vector - from;
    if line.norm() > 1e-6 && speed > 0.0 {
        let u = line / line.norm();
        let off = here - from;
        let cross = off - u * off.dot(&u);
        v_map = u * v_map.dot(&u) - cross * 5.0;
        if v_map.norm() > p.max_speed_mps {
            v_map *= p.max_speed_mps / v_map.norm();
        }
    }
    let yaw = pose.rotation.angle();
    let dpsi = shortest_yaw_diff(yaw, goal.rotation.angle());
    let w = turn_rate(p, dpsi, period_s, tol_rad * 0.5);
    let yaw_ahead = yaw + yaw_rate_radps * 1.5 * period_s;
    (Rotation2::new(-yaw_ahead) * v_map, w)
}

/// Ramp time (s) of a rest-to-rest move from `a` to `b` with the profile's limits and drive: the
/// core's motion model ([`MotionModel::plan_move`]) in metres (a grid of 1 m cells).
pub fn ramp_time_s(p: &RobotProfile, a: &Isometry2<f64>, b: &Isometry2<f64>) -> f64 {
    let delta = b.translation.vector - a.translation.vector;
    MotionModel::for_resolution(p, 1.0)
        .plan_move(delta, a.rotation.angle(), b.rotation.angle())
        .duration_s
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_points_at_the_goal_within_the_limits_and_stops_there() {
        let p = RobotProfile::paper();
        let here = Isometry2::new(Vector2::new(1.0, 1.0), 0.0);
        let goal = Isometry2::new(Vector2::new(3.0, 1.0), 0.0);
        let from = here.translation.vector;
        let (v, w) = control(&p, &here, 0.0, &from, &goal, 0.02, 0.05, 0.05);
        assert!(v.x > 0.0 && v.y.abs() < 1e-9 && w == 0.0, "{v:?} {w}");
        assert!(v.norm() <= p.max_speed_mps + 1e-12);
        let (v, w) = control(&p, &goal, 0.0, &from, &goal, 0.02, 0.05, 0.05);
        assert_eq!((v.norm(), w), (0.0, 0.0));
        // Only a turn left to do: a turn rate towards the goal's heading, no translation.
        let turn = Isometry2::new(Vector2::new(3.0, 1.0), 1.0);
        let (v, w) = control(&p, &goal, 0.0, &from, &turn, 0.02, 0.05, 0.05);
        assert!(v.norm() == 0.0 && w > 0.0 && w <= p.max_yaw_rate_radps);
    }

    #[test]
    fn ramp_time_is_the_longer_of_translation_and_rotation() {
        let p = RobotProfile::paper();
        let a = Isometry2::new(Vector2::new(0.0, 0.0), 0.0);
        let far = Isometry2::new(Vector2::new(10.0, 0.0), 0.0);
        let turn = Isometry2::new(Vector2::new(0.0, 0.0), 3.0);
        assert!(ramp_time_s(&p, &a, &far) > ramp_time_s(&p, &a, &turn));
        assert!(ramp_time_s(&p, &a, &turn) > 0.0);
        assert_eq!(ramp_time_s(&p, &a, &a), 0.0);
    }

    #[test]
    fn a_differential_robot_turns_first_never_moves_sideways_and_turns_at_the_goal() {
        let p = RobotProfile::turtlebot3_burger();
        let here = Isometry2::new(Vector2::new(1.0, 1.0), 0.0);
        // The goal is to the left (+y): turn in place first.
        let goal = Isometry2::new(Vector2::new(1.0, 2.0), 0.0);
        let (v, w) = control(
            &p,
            &here,
            0.0,
            &here.translation.vector,
            &goal,
            0.02,
            0.05,
            0.05,
        );
        assert_eq!(v, Vector2::zeros());
        assert!(w > 0.0 && w <= p.max_yaw_rate_radps, "{w}");
        // Facing it: forward only.
        let facing = Isometry2::new(Vector2::new(1.0, 1.0), std::f64::consts::FRAC_PI_2 - 0.01);
        let (v, w) = control(
            &p,
            &facing,
            0.0,
            &here.translation.vector,
            &goal,
            0.02,
            0.05,
            0.05,
        );
        assert!(v.x > 0.0 && v.y == 0.0 && v.x <= p.max_speed_mps, "{v:?}");
        assert!(w > 0.0, "steers towards the goal: {w}");
        // At the goal: the last turn, in place.
        let at = Isometry2::new(Vector2::new(1.0, 2.0), std::f64::consts::FRAC_PI_2);
        let (v, w) = control(
            &p,
            &at,
            0.0,
            &here.translation.vector,
            &goal,
            0.02,
            0.05,
            0.05,
        );
        assert_eq!(v, Vector2::zeros());
        assert!(w < 0.0);
        // The tracker's move budget follows the same model: the turn adds to the drive.
        let omni = RobotProfile {
            drive: Drive::Omnidirectional,
            ..p.clone()
        };
        assert!(ramp_time_s(&p, &here, &goal) > ramp_time_s(&omni, &here, &goal));
    }
}
