//! Motion and time model: rest-to-rest trapezoidal ramps for translation and yaw (docs/original-code.md §2.1–2.2)
//! and the robot profiles that set their limits.
//!
//! An omnidirectional robot (the paper's) translates and rotates simultaneously and independently; a
//! move takes `T = max(T_pos(distance), T_yaw(|Δψ|))`. A differential-drive robot (a TurtleBot3) is
//! a unicycle: it turns in place to the heading of travel, drives straight, and turns in place to the
//! goal's yaw, each rest to rest, so `T = T_yaw(|Δψ₁|) + T_pos(distance) + T_yaw(|Δψ₂|)`
//! ([`MoveTiming`]; the lab simulator executes exactly this and the runtime's tracker drives it).
//! Inside the core distances are in voxels, so the position ramp's limits are divided by the grid
//! resolution ([`MotionModel::for_resolution`]).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// How a robot's base moves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// Translation in any direction and rotation at once, independently (the paper's robot).
    #[default]
    Omnidirectional,
    /// A unicycle (differential drive, e.g. a TurtleBot3): forward speed and yaw rate only, no
    /// sideways motion. A move turns in place to its heading, drives straight, turns to its yaw.
    Differential,
}

/// A 1-D rest-to-rest velocity ramp (trapezoidal, or triangular for short goals).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VelocityRamp {
    /// Velocity limit (units/s).
    pub v_max: f64,
    /// Acceleration limit (units/s²).
    pub a_max: f64,
}

impl VelocityRamp {
    /// Time (s) to travel `goal ≥ 0` units from rest to rest.
    pub fn duration(&self, goal: f64) -> f64 {
        let (v, a) = (self.v_max, self.a_max);
        if goal > v * v / a {
            v / a + goal / v
        } else {
            2.0 * (goal / a).sqrt()
        }
    }

    /// Distance travelled (units) at time `t` (s) on the ramp towards `goal`.
    pub fn position_at(&self, goal: f64, t: f64) -> f64 {
        let (v, a) = (self.v_max, self.a_max);
        if goal > v * v / a {
            let t1 = v / a;
            let t_max = t1 + goal / v;
            let t2 = t_max - t1;
            let x1 = v * v / (2.0 * a);
            let x2 = goal - x1;
            if t <= t1 {
                a * t * t / 2.0
            } else if t <= t2 {
                x1 + v * (t - t1)
            } else if t < t_max {
                x2 + v * (t - t2) - a * (t - t2) * (t - t2) / 2.0
            } else {
                goal
            }
        } else {
            let t1 = (goal / a).sqrt();
            let x1 = goal / 2.0;
            if t <= t1 {
                a * t * t / 2.0
            } else if t < 2.0 * t1 {
                x1 + a * t1 * (t - t1) - a * (t - t1) * (t - t1) / 2.0
            } else {
                goal
            }
        }
    }
}

/// Shortest signed yaw difference `target − current` in (−π, π] (the authors' rule: fmod, then one wrap).
pub fn shortest_yaw_diff(current_rad: f64, target_rad: f64) -> f64 {
    let mut d = (target_rad - current_rad) % TAU;
    if d.abs() > PI {
        d -= d.signum() * TAU;
    }
    d
}

/// The largest body radius and safety margin a profile may have (m): a ground robot, not a building.
pub const MAX_BODY_M: f64 = 5.0;

/// Speed and acceleration limits of a robot, its body and its camera (metres, radians, seconds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotProfile {
    /// Profile name (`paper`, `turtlebot3`, `turtlebot3-burger`, `turtlebot3-waffle`).
    pub name: String,
    /// Radius of the disc the robot's body fits in (m; 0 = the paper's point robot). Every
    /// feasibility check runs in the configuration space this disc (plus the margin) makes
    /// ([`crate::footprint`]).
    #[serde(default)]
    pub radius_m: f64,
    /// Clearance kept on top of the radius when planning (m); the simulator's collision test uses
    /// the radius alone.
    #[serde(default)]
    pub safety_margin_m: f64,
    /// How the base moves (omnidirectional for the paper's robot).
    #[serde(default)]
    pub drive: Drive,
    /// Maximum linear speed (m/s).
    pub max_speed_mps: f64,
    /// Linear acceleration limit (m/s²).
    pub max_accel_mps2: f64,
    /// Maximum yaw rate (rad/s).
    pub max_yaw_rate_radps: f64,
    /// Yaw acceleration limit (rad/s²).
    pub max_yaw_accel_radps2: f64,
    /// Camera horizontal field of view (degrees; 360 = lidar).
    pub fov_deg: f64,
    /// Camera range (m).
    pub range_m: f64,
    /// Camera rate (Hz): measurements are taken at this rate while moving.
    pub camera_rate_hz: f64,
}

impl RobotProfile {
    /// The authors' simulated robot: 1 m/s, 1 m/s², π rad/s, 2π rad/s², 90° FoV, 5 m range, 5 Hz.
    pub fn paper() -> Self {
        Self {
            name: "paper".into(),
            radius_m: 0.0,
            safety_margin_m: 0.0,
            drive: Drive::Omnidirectional,
            max_speed_mps: 1.0,
            max_accel_mps2: 1.0,
            max_yaw_rate_radps: PI,
            max_yaw_accel_radps2: TAU,
            fov_deg: 90.0,
            range_m: 5.0,
            camera_rate_hz: 5.0,
        }
    }

    /// The paper's real-robot experiment: a TurtleBot3 at 0.08 m/s and 0.3 rad/s with an 87° depth
    /// camera of 2.5 m range. The paper gives no accelerations; 0.5 m/s² and 1.5 rad/s² are
    /// conservative values for a TurtleBot3 Burger. A point, as in the paper's simulation of it; the
    /// real body is [`RobotProfile::turtlebot3_burger`].
    pub fn turtlebot3() -> Self {
        Self {
            name: "turtlebot3".into(),
            radius_m: 0.0,
            safety_margin_m: 0.0,
            drive: Drive::Omnidirectional,
            max_speed_mps: 0.08,
            max_accel_mps2: 0.5,
            max_yaw_rate_radps: 0.3,
            max_yaw_accel_radps2: 1.5,
            fov_deg: 87.0,
            range_m: 2.5,
            camera_rate_hz: 5.0,
        }
    }

    /// A TurtleBot3 Burger as ROBOTIS specifies it: differential drive, 0.22 m/s, 2.84 rad/s, a body of 0.105 m radius
    /// (turtlebot3_navigation2 `robot_radius`), the LDS-01 lidar (360°, 3.5 m, 5 Hz). Accelerations
    /// are turtlebot3_navigation2's controller limits (2.5 m/s², 3.2 rad/s²). 2 cm safety margin.
    pub fn turtlebot3_burger() -> Self {
        Self {
            name: "turtlebot3-burger".into(),
            radius_m: 0.105,
            safety_margin_m: 0.02,
            drive: Drive::Differential,
            max_speed_mps: 0.22,
            max_accel_mps2: 2.5,
            max_yaw_rate_radps: 2.84,
            max_yaw_accel_radps2: 3.2,
            fov_deg: 360.0,
            range_m: 3.5,
            camera_rate_hz: 5.0,
        }
    }

    /// A TurtleBot3 Waffle (Pi) as ROBOTIS specifies it: 0.26 m/s, 1.82 rad/s, a body of 0.22 m
    /// radius (turtlebot3_navigation2 `robot_radius`), the LDS-01 lidar; accelerations and margin as
    /// [`RobotProfile::turtlebot3_burger`].
    pub fn turtlebot3_waffle() -> Self {
        Self {
            name: "turtlebot3-waffle".into(),
            radius_m: 0.22,
            max_speed_mps: 0.26,
            max_yaw_rate_radps: 1.82,
            ..Self::turtlebot3_burger()
        }
    }

    /// The names [`RobotProfile::by_name`] knows, for error messages and `--help`.
    pub const NAMES: &'static str = "paper, turtlebot3, turtlebot3-burger, turtlebot3-waffle";

    /// A profile by name, or `None` if unknown.
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "turtlebot3" => Some(Self::turtlebot3()),
            "turtlebot3-burger" => Some(Self::turtlebot3_burger()),
            "turtlebot3-waffle" => Some(Self::turtlebot3_waffle()),
            _ => None,
        }
    }

    /// Radius plus safety margin (m): how far from any occupied or unknown cell the robot's centre
    /// must stay when planning.
    pub fn inflation_m(&self) -> f64 {
        self.radius_m + self.safety_margin_m
    }

    /// Checks that every limit is finite and positive (and the FoV in (0, 360]).
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("max_speed_mps", self.max_speed_mps),
            ("max_accel_mps2", self.max_accel_mps2),
            ("max_yaw_rate_radps", self.max_yaw_rate_radps),
            ("max_yaw_accel_radps2", self.max_yaw_accel_radps2),
            ("range_m", self.range_m),
            ("camera_rate_hz", self.camera_rate_hz),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "robot profile `{}`: {key} must be finite and > 0, got {v}",
                    self.name
                ));
            }
        }
        for (key, v) in [
            ("radius_m", self.radius_m),
            ("safety_margin_m", self.safety_margin_m),
        ] {
            if !(0.0..=MAX_BODY_M).contains(&v) {
                return Err(format!(
                    "robot profile `{}`: {key} must be in [0, {MAX_BODY_M}] m, got {v}",
                    self.name
                ));
            }
        }
        if !(self.fov_deg > 0.0 && self.fov_deg <= 360.0) {
            return Err(format!(
                "robot profile `{}`: fov_deg must be in (0, 360], got {}",
                self.name, self.fov_deg
            ));
        }
        Ok(())
    }
}

/// The ramps in grid units: position in voxels, yaw in radians.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionModel {
    /// Position ramp (voxel/s, voxel/s²).
    pub position: VelocityRamp,
    /// Yaw ramp (rad/s, rad/s²).
    pub yaw: VelocityRamp,
    /// Camera rate (Hz).
    pub camera_rate_hz: f64,
    /// How the base moves.
    #[serde(default)]
    pub drive: Drive,
}

/// The timing of one straight move from rest to rest ([`MotionModel::plan_move`]): what turns and
/// drives happen when, and where the robot is at any time of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveTiming {
    /// Signed turn in place before driving (rad; 0 for an omnidirectional robot).
    pub turn_before_rad: f64,
    /// Straight distance driven (voxels).
    pub distance_vox: f64,
    /// Signed turn after driving (rad): the whole yaw change for an omnidirectional robot, which
    /// makes it while driving.
    pub turn_after_rad: f64,
    /// Duration of the move (s).
    pub duration_s: f64,
    model: MotionModel,
}

impl MoveTiming {
    /// Distance along the segment (voxels) and yaw change since the start (rad, unwrapped) at time
    /// `t_s` of the move (held at the end after it).
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        let m = &self.model;
        let turn = |angle: f64, t: f64| angle.signum() * m.yaw.position_at(angle.abs(), t);
        match m.drive {
            Drive::Omnidirectional => (
                m.position.position_at(self.distance_vox, t_s),
                turn(self.turn_after_rad, t_s),
            ),
            Drive::Differential => {
                let t1 = m.yaw.duration(self.turn_before_rad.abs());
                let t2 = m.position.duration(self.distance_vox);
                if t_s < t1 {
                    (0.0, turn(self.turn_before_rad, t_s))
                } else if t_s < t1 + t2 {
                    (
                        m.position.position_at(self.distance_vox, t_s - t1),
                        self.turn_before_rad,
                    )
                } else {
                    (
                        self.distance_vox,
                        self.turn_before_rad + turn(self.turn_after_rad, t_s - t1 - t2),
                    )
                }
            }
        }
    }
}

impl MotionModel {
    /// The motion model of `profile` on a grid of `resolution_m` metres per cell.
    pub fn for_resolution(profile: &RobotProfile, resolution_m: f64) -> Self {
        Self {
            position: VelocityRamp {
                v_max: profile.max_speed_mps / resolution_m,
                a_max: profile.max_accel_mps2 / resolution_m,
            },
            yaw: VelocityRamp {
                v_max: profile.max_yaw_rate_radps,
                a_max: profile.max_yaw_accel_radps2,
            },
            camera_rate_hz: profile.camera_rate_hz,
            drive: profile.drive,
        }
    }

    /// How a move by `delta_vox` (map axes) from yaw `start_yaw_rad` to yaw `target_yaw_rad` runs
    /// for this robot: omnidirectional — translation and the shortest turn at once; differential —
    /// the shortest turn to the heading of `delta_vox`, the drive, the shortest turn to the target
    /// (no turn before a move shorter than 1e-9 voxel).
    pub fn plan_move(
        &self,
        delta_vox: Vector2<f64>,
        start_yaw_rad: f64,
        target_yaw_rad: f64,
    ) -> MoveTiming {
        let distance = delta_vox.norm();
        let (turn_before, turn_after, duration) = match self.drive {
            Drive::Omnidirectional => {
                let dyaw = shortest_yaw_diff(start_yaw_rad, target_yaw_rad);
                (0.0, dyaw, self.move_duration(distance, dyaw))
            }
            Drive::Differential => {
                let heading = if distance > 1e-9 {
                    delta_vox.y.atan2(delta_vox.x)
                } else {
                    start_yaw_rad
                };
                let before = shortest_yaw_diff(start_yaw_rad, heading);
                let after = shortest_yaw_diff(heading, target_yaw_rad);
                let t = self.yaw.duration(before.abs())
                    + self.position.duration(distance)
                    + self.yaw.duration(after.abs());
                (before, after, t)
            }
        };
        MoveTiming {
            turn_before_rad: turn_before,
            distance_vox: distance,
            turn_after_rad: turn_after,
            duration_s: duration,
            model: *self,
        }
    }

    /// Time (s) of a move of `distance_vox` voxels and a yaw change of `|yaw_change_rad|`, both from rest.
    pub fn move_duration(&self, distance_vox: f64, yaw_change_rad: f64) -> f64 {
        self.position
            .duration(distance_vox)
            .max(self.yaw.duration(yaw_change_rad.abs()))
    }

    /// Time (s) to reach a robot-relative offset (voxels) with absolute target yaw from
    /// `current_yaw_rad`, as this robot drives it ([`MotionModel::plan_move`]).
    pub fn time_to_reach(
        &self,
        dx_vox: f64,
        dy_vox: f64,
        current_yaw_rad: f64,
        target_yaw_rad: f64,
    ) -> f64 {
        self.plan_move(
            Vector2::new(dx_vox, dy_vox),
            current_yaw_rad,
            target_yaw_rad,
        )
        .duration_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_model() -> MotionModel {
        MotionModel::for_resolution(&RobotProfile::paper(), 0.2)
    }

    #[test]
    fn ramp_times_match_the_golden_values() {
        // docs/original-code.md Appendix A: T_pos(25) = 6 s, T_pos(5) = 2 s, T_pos(1) = 0.894 s,
        // T_yaw(π) = 1.5 s, T_yaw(π/2) = 1 s.
        let m = paper_model();
        assert!((m.position.duration(25.0) - 6.0).abs() < 1e-12);
        assert!((m.position.duration(5.0) - 2.0).abs() < 1e-12);
        assert!((m.position.duration(1.0) - 2.0 * (0.2f64).sqrt()).abs() < 1e-12);
        assert_eq!((m.position.duration(1.0) * 1000.0).round(), 894.0);
        assert!((m.yaw.duration(PI) - 1.5).abs() < 1e-12);
        assert!((m.yaw.duration(PI / 2.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ramp_position_is_continuous_and_reaches_the_goal() {
        let r = paper_model().position;
        for goal in [0.5, 5.0, 12.0, 35.36] {
            let t = r.duration(goal);
            let mut prev = 0.0;
            for i in 0..=1000 {
                let x = r.position_at(goal, t * i as f64 / 1000.0);
                assert!(x + 1e-9 >= prev, "ramp must be monotone");
                assert!(x - prev < goal / 100.0 + 0.2, "ramp must be continuous");
                prev = x;
            }
            assert!((r.position_at(goal, t) - goal).abs() < 1e-9);
        }
    }

    #[test]
    fn yaw_difference_is_shortest_arc() {
        assert!((shortest_yaw_diff(0.1, TAU - 0.1) + 0.2).abs() < 1e-12);
        assert!((shortest_yaw_diff(TAU - 0.1, 0.1) - 0.2).abs() < 1e-12);
        assert!((shortest_yaw_diff(0.0, PI) - PI).abs() < 1e-12);
        let m = paper_model();
        assert!((m.time_to_reach(0.0, 0.0, 0.0, PI) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn profiles_validate() {
        assert!(RobotProfile::paper().validate().is_ok());
        assert!(RobotProfile::turtlebot3().validate().is_ok());
        for name in RobotProfile::NAMES.split(", ") {
            let p = RobotProfile::by_name(name).expect(name);
            assert_eq!(p.name, name);
            assert!(p.validate().is_ok(), "{name}");
        }
        let burger = RobotProfile::turtlebot3_burger();
        assert_eq!((burger.radius_m, burger.max_speed_mps), (0.105, 0.22));
        let waffle = RobotProfile::turtlebot3_waffle();
        assert_eq!((waffle.radius_m, waffle.max_yaw_rate_radps), (0.22, 1.82));
        let mut neg = RobotProfile::paper();
        neg.radius_m = -0.1;
        assert!(neg.validate().unwrap_err().contains("radius_m"));
        let mut bad = RobotProfile::paper();
        bad.max_speed_mps = f64::NAN;
        assert!(bad.validate().unwrap_err().contains("max_speed_mps"));
    }

    #[test]
    fn an_omnidirectional_move_turns_while_it_drives() {
        let m = paper_model();
        let t = m.plan_move(Vector2::new(0.0, 25.0), 0.0, PI / 2.0);
        assert_eq!(t.turn_before_rad, 0.0);
        assert!(
            (t.duration_s - 6.0).abs() < 1e-12,
            "max(T_pos 6 s, T_yaw 1 s)"
        );
        assert!((t.duration_s - m.move_duration(25.0, PI / 2.0)).abs() < 1e-12);
        let (x, yaw) = t.at(1.0);
        assert!(
            x > 0.0 && (yaw - PI / 2.0).abs() < 1e-12,
            "turned within the first second"
        );
    }

    #[test]
    fn a_differential_move_turns_then_drives_then_turns() {
        let burger = RobotProfile::turtlebot3_burger();
        let m = MotionModel::for_resolution(&burger, 0.05);
        // 1 m along +y (20 voxels) from facing +x, ending facing −x: +π/2, drive, +π/2.
        let t = m.plan_move(Vector2::new(0.0, 20.0), 0.0, PI);
        assert!((t.turn_before_rad - PI / 2.0).abs() < 1e-12);
        assert!((t.turn_after_rad - PI / 2.0).abs() < 1e-12);
        let (t_turn, t_drive) = (m.yaw.duration(PI / 2.0), m.position.duration(20.0));
        assert!((t.duration_s - (2.0 * t_turn + t_drive)).abs() < 1e-12);
        // 1 m at 0.22 m/s is ≥ 4.5 s; each quarter turn ≥ π/2 / 2.84 s.
        assert!(t_drive > 1.0 / 0.22 && t_turn > FRAC_PI_2_OVER_2_84);
        // Nothing moves sideways: mid-drive the yaw is the heading; before the drive the robot is
        // where it started, and once it turns past the heading it is at the goal.
        let mut prev = (0.0, 0.0);
        for i in 0..=1000 {
            let now = t.at(t.duration_s * i as f64 / 1000.0);
            if now.0 > 0.0 && now.0 < 20.0 {
                assert!(
                    (now.1 - PI / 2.0).abs() < 1e-12,
                    "drives only along its heading"
                );
            }
            if now.1 < PI / 2.0 - 1e-12 {
                assert_eq!(now.0, 0.0, "turns before it drives");
            }
            if now.1 > PI / 2.0 + 1e-12 {
                assert!((now.0 - 20.0).abs() < 1e-12, "turns after it arrives");
            }
            assert!(now.0 >= prev.0 - 1e-12 && now.1 >= prev.1 - 1e-12);
            prev = now;
        }
        assert!((prev.0 - 20.0).abs() < 1e-9 && (prev.1 - PI).abs() < 1e-9);
        assert_eq!(m.time_to_reach(0.0, 20.0, 0.0, PI), t.duration_s);
        // Turning in place only: no turn towards a heading.
        let spin = m.plan_move(Vector2::zeros(), 0.0, -1.0);
        assert_eq!((spin.turn_before_rad, spin.distance_vox), (0.0, 0.0));
        assert!((spin.duration_s - m.yaw.duration(1.0)).abs() < 1e-12);
        // Slower than the omnidirectional robot with the same limits would be.
        let mut omni = burger.clone();
        omni.drive = Drive::Omnidirectional;
        let o = MotionModel::for_resolution(&omni, 0.05);
        assert!(o.time_to_reach(0.0, 20.0, 0.0, PI) < t.duration_s);
    }

    const FRAC_PI_2_OVER_2_84: f64 = PI / 2.0 / 2.84;
}
