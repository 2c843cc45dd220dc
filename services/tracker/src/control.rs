//! The tracker's control law: the velocity command that drives the robot rest to rest along a
//! straight line to a goal pose within the profile's limits, and the ramp time such a move takes.
//! Pure functions of the pose, the goal and the profile (metres, radians, seconds; map frame in,
//! base frame out).

use nalgebra::{Isometry2, Rotation2, Vector2};
use vantage_core::motion::{shortest_yaw_diff, MotionModel, RobotProfile};

/// The velocity command (base frame) that drives `pose` from `from` along the straight line to
/// `goal` within the profile's limits. `period_s` is the control period: speeds never overshoot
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
    let here = pose.translation.vector;
    let e = goal.translation.vector - here;
    let d = e.norm();
    let speed = if d < tol_m * 0.5 {
        0.0
    } else {
        p.max_speed_mps
            .min(0.9 * (2.0 * p.max_accel_mps2 * d).sqrt())
            .min(d / (2.0 * period_s))
    };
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
    let w = if dpsi.abs() < tol_rad * 0.5 {
        0.0
    } else {
        dpsi.signum()
            * p.max_yaw_rate_radps
                .min(0.9 * (2.0 * p.max_yaw_accel_radps2 * dpsi.abs()).sqrt())
                .min(dpsi.abs() / (2.0 * period_s))
    };
    let yaw_ahead = yaw + yaw_rate_radps * 1.5 * period_s;
    (Rotation2::new(-yaw_ahead) * v_map, w)
}

/// Ramp time (s) of a rest-to-rest move from `a` to `b` with the profile's limits: the core's
/// motion model ([`MotionModel::move_duration`]) in metres (a grid of 1 m cells).
pub fn ramp_time_s(p: &RobotProfile, a: &Isometry2<f64>, b: &Isometry2<f64>) -> f64 {
    let d = (b.translation.vector - a.translation.vector).norm();
    let dpsi = shortest_yaw_diff(a.rotation.angle(), b.rotation.angle());
    MotionModel::for_resolution(p, 1.0).move_duration(d, dpsi)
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
}
