//! The sim bridge: stands in for the robot. A ground-truth world, the profile's kinematics
//! (holonomic, or a unicycle for a differential drive) within its velocity and acceleration limits
//! integrated at a fixed step, collisions of the profile's body (a disc), the camera as ray casting
//! at the camera rate, and a sim clock running `real_time_factor` times faster than the wall clock.
//!
//! Subscribes `cmd_vel` (base-frame velocity; braking to rest when none arrives for `cmd_timeout_s`,
//! like a real base's watchdog) and `cmd_pose` (teleport); publishes `scan`, `odom`, `clock`.
//!
//! The clock holds at 0 until the first command, so starting the services costs no simulated time;
//! meanwhile it republishes the start-up scans (a 360° ring of `startup_scan_m` and the camera) so a
//! mapper that starts late still sees them. When the host cannot keep up with the real-time factor,
//! the sim slows down (it never integrates more than two odometry periods without publishing odom).

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use nalgebra::{Isometry2, Rotation2, Vector2};
use serde::Deserialize;
use vantage_bus::{Service, ServiceContext, ServiceError, ServicePorts, Settings};
use vantage_core::motion::{Drive, RobotProfile};
use vantage_core::scan::{laser_ranges, ScanAngles};
use vantage_core::sensor::{Sensor, SensorModel};
use vantage_core::{Cell, World};
use vantage_msgs::{frames, topics, Clock, Header, LaserScan, Odometry, Stamp};

use vantage_runtime::settings::{positive, robot_profile, section};
use vantage_runtime::world::WorldSpec;
use vantage_runtime::RuntimeError;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    world: String,
    seed: u64,
    size_m: f64,
    start: Vec<f64>,
    real_time_factor: f64,
    step_s: f64,
    odom_rate_hz: f64,
    clock_rate_hz: f64,
    cmd_timeout_s: f64,
    startup_scan_m: f64,
    paused_publish_period_s: f64,
}

/// `[sim_bridge]`, validated.
#[derive(Debug, Clone)]
pub struct SimBridgeConfig {
    /// The world and start.
    pub world: WorldSpec,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// Integration step, simulated seconds.
    pub step_s: f64,
    /// Odometry rate, per simulated second.
    pub odom_rate_hz: f64,
    /// Clock rate, per simulated second.
    pub clock_rate_hz: f64,
    /// No `cmd_vel` for this long (simulated s): brake.
    pub cmd_timeout_s: f64,
    /// Range of the start-up 360° scan, metres (0: none).
    pub startup_scan_m: f64,
    /// Wall period of the start-up republishing while the clock holds.
    pub paused_publish_period_s: f64,
    /// Limits and camera.
    pub profile: RobotProfile,
}

impl SimBridgeConfig {
    /// Reads and checks `[sim_bridge]` and `[robot]`.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        let r: Raw = section(s, "sim_bridge")?;
        let cfg = Self {
            world: WorldSpec::new(r.world, r.seed, r.size_m, &r.start)?,
            real_time_factor: positive("sim_bridge.real_time_factor", r.real_time_factor)?,
            step_s: positive("sim_bridge.step_s", r.step_s)?,
            odom_rate_hz: positive("sim_bridge.odom_rate_hz", r.odom_rate_hz)?,
            clock_rate_hz: positive("sim_bridge.clock_rate_hz", r.clock_rate_hz)?,
            cmd_timeout_s: positive("sim_bridge.cmd_timeout_s", r.cmd_timeout_s)?,
            startup_scan_m: if r.startup_scan_m >= 0.0 && r.startup_scan_m.is_finite() {
                r.startup_scan_m
            } else {
                return Err(RuntimeError::config(
                    "sim_bridge.startup_scan_m",
                    "must be ≥ 0",
                ));
            },
            paused_publish_period_s: positive(
                "sim_bridge.paused_publish_period_s",
                r.paused_publish_period_s,
            )?,
            profile: robot_profile(s)?,
        };
        if cfg.step_s > 1.0 / cfg.odom_rate_hz {
            return Err(RuntimeError::config(
                "sim_bridge.step_s",
                format!(
                    "{} s is longer than the odometry period 1/{} s",
                    cfg.step_s, cfg.odom_rate_hz
                ),
            ));
        }
        Ok(cfg)
    }
}

/// Whether the body of a robot of profile `p` moving from `from` (map frame) to `to_grid` (grid
/// coordinates of `truth`) stays clear of walls: its disc swept along the step overlaps no occupied
/// cell (always true for a point robot, whose cell the caller checks).
fn body_clear(
    p: &RobotProfile,
    truth: &vantage_core::OccupancyGrid,
    from: &Isometry2<f64>,
    to_grid: nalgebra::Point2<f64>,
) -> bool {
    let radius = vantage_core::footprint::body_radius_vox(p, truth.resolution_m());
    if radius <= 0.0 {
        return true;
    }
    let t = from.translation.vector;
    let a = truth.grid_from_map(nalgebra::Point2::new(t.x, t.y));
    vantage_core::footprint::disc_sweep_clear(truth, a, to_grid - a, radius, |c| c != Cell::Free)
}

/// Planar state in the map frame (a unicycle's velocity is always along its heading).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Pose in the map frame.
    pub map_from_robot: Isometry2<f64>,
    /// Velocity in the map frame, m/s.
    pub velocity_map_mps: Vector2<f64>,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}

impl Kinematics {
    /// At rest at `pose`.
    pub fn at_rest(pose: Isometry2<f64>) -> Self {
        Self {
            map_from_robot: pose,
            velocity_map_mps: Vector2::zeros(),
            yaw_rate_radps: 0.0,
        }
    }

    /// One step of `dt_s` towards the commanded base-frame velocity, within the limits; a step whose
    /// end lies in an occupied or outside cell of `truth` is refused (the robot stops). Returns whether
    /// it was refused.
    pub fn step(
        &mut self,
        cmd_base_mps: Vector2<f64>,
        cmd_yaw_radps: f64,
        dt_s: f64,
        p: &RobotProfile,
        truth: &vantage_core::OccupancyGrid,
    ) -> bool {
        let yaw = self.map_from_robot.rotation.angle();
        // A unicycle moves along its heading only: the sideways part of a command is dropped and
        // the speed along the heading ramps within the limits.
        let cmd_base_mps = match p.drive {
            Drive::Omnidirectional => cmd_base_mps,
            Drive::Differential => Vector2::new(cmd_base_mps.x, 0.0),
        };
        let mut want = Rotation2::new(yaw) * cmd_base_mps;
        if want.norm() > p.max_speed_mps {
            want *= p.max_speed_mps / want.norm();
        }
        let current = match p.drive {
            Drive::Omnidirectional => self.velocity_map_mps,
            Drive::Differential => {
                let heading = Rotation2::new(yaw) * Vector2::x();
                heading * self.velocity_map_mps.dot(&heading)
            }
        };
        let mut dv = want - current;
        let dv_max = p.max_accel_mps2 * dt_s;
        if dv.norm() > dv_max {
            dv *= dv_max / dv.norm();
        }
        self.velocity_map_mps = current + dv;
        let w_want = cmd_yaw_radps.clamp(-p.max_yaw_rate_radps, p.max_yaw_rate_radps);
        let dw_max = p.max_yaw_accel_radps2 * dt_s;
        self.yaw_rate_radps += (w_want - self.yaw_rate_radps).clamp(-dw_max, dw_max);
        let t = self.map_from_robot.translation.vector + self.velocity_map_mps * dt_s;
        let g = truth.grid_from_map(nalgebra::Point2::new(t.x, t.y));
        let inside = g.x > -0.5
            && g.y > -0.5
            && g.x < truth.size_x() as f64 - 0.5
            && g.y < truth.size_y() as f64 - 0.5;
        let (cx, cy) = truth.clamp_cell(g.x, g.y);
        let new_yaw = yaw + self.yaw_rate_radps * dt_s;
        if !inside
            || truth.get(cx, cy) != Cell::Free
            || !body_clear(p, truth, &self.map_from_robot, g)
        {
            self.velocity_map_mps = Vector2::zeros();
            self.map_from_robot = Isometry2::new(self.map_from_robot.translation.vector, new_yaw);
            return true;
        }
        self.map_from_robot = Isometry2::new(t, new_yaw);
        if p.drive == Drive::Differential {
            // The wheels turn with the body: the speed stays along the new heading.
            let speed = self.velocity_map_mps.norm().copysign(
                self.velocity_map_mps
                    .dot(&(Rotation2::new(yaw) * Vector2::x())),
            );
            self.velocity_map_mps = Rotation2::new(new_yaw) * Vector2::new(speed, 0.0);
        }
        false
    }

    /// Base-frame linear velocity, m/s.
    pub fn velocity_base_mps(&self) -> Vector2<f64> {
        Rotation2::new(-self.map_from_robot.rotation.angle()) * self.velocity_map_mps
    }
}

/// The sim bridge service.
pub struct SimBridge {
    cfg: SimBridgeConfig,
    world: World,
    start: Isometry2<f64>,
}

impl SimBridge {
    /// Builds the world; fails with the key at fault.
    pub fn new(cfg: SimBridgeConfig) -> Result<Self, RuntimeError> {
        let (world, start) = cfg.world.load()?;
        let start = world.truth.map_pose_from_grid(&start);
        Ok(Self { cfg, world, start })
    }

    /// From settings.
    pub fn from_settings(s: &Settings) -> Result<Self, RuntimeError> {
        Self::new(SimBridgeConfig::from_settings(s)?)
    }

    /// The world it simulates.
    pub fn world(&self) -> &World {
        &self.world
    }
}

fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

struct Pubs {
    scan: vantage_bus::Publisher<LaserScan>,
    odom: vantage_bus::Publisher<Odometry>,
    clock: vantage_bus::Publisher<Clock>,
    robot: String,
    scan_seq: u64,
    odom_seq: u64,
    clock_seq: u64,
}

impl Pubs {
    #[allow(clippy::too_many_arguments)]
    fn scan(
        &mut self,
        truth: &vantage_core::OccupancyGrid,
        pose: &Isometry2<f64>,
        fov_rad: f64,
        n: usize,
        range_m: f64,
        period_s: f64,
        t: f64,
    ) {
        let n = n.max(2);
        let angles = ScanAngles::spread(fov_rad, n);
        let (amin, inc) = (angles.angle_min_rad, angles.angle_increment_rad);
        let msg = LaserScan {
            header: Header::new(&self.robot, self.scan_seq, Stamp::sim(t), frames::SENSOR),
            map_from_sensor: *pose,
            angle_min_rad: amin,
            angle_max_rad: amin + inc * (n - 1) as f64,
            angle_increment_rad: inc,
            time_increment_s: 0.0,
            scan_time_s: period_s,
            range_min_m: 0.0,
            range_max_m: range_m as f32,
            ranges_m: laser_ranges(truth, pose, angles, n, range_m),
        };
        self.scan_seq += 1;
        self.scan.publish_or_count(&msg);
    }

    fn odom(&mut self, k: &Kinematics, t: f64) {
        let msg = Odometry {
            header: Header::new(&self.robot, self.odom_seq, Stamp::sim(t), frames::MAP),
            child_frame_id: frames::BASE_LINK.into(),
            map_from_robot: k.map_from_robot,
            linear_mps: k.velocity_base_mps(),
            angular_radps: k.yaw_rate_radps,
        };
        self.odom_seq += 1;
        self.odom.publish_or_count(&msg);
    }

    fn clock(&mut self, t: f64, rtf: f64) {
        let msg = Clock {
            header: Header::new(
                &self.robot,
                self.clock_seq,
                Stamp::wall(wall_s()),
                frames::MAP,
            ),
            sim_time_s: t,
            real_time_factor: rtf,
        };
        self.clock_seq += 1;
        self.clock.publish_or_count(&msg);
    }
}

impl Service for SimBridge {
    fn name(&self) -> &str {
        "sim-bridge"
    }

    fn ports(&self) -> ServicePorts {
        ServicePorts {
            subscribes: vec![topics::CMD_VEL.name(), topics::CMD_POSE.name()],
            publishes: vec![
                topics::SCAN.name(),
                topics::ODOM.name(),
                topics::CLOCK.name(),
            ],
            waits_for: vec![
                "the first cmd_vel / cmd_pose (the sim clock holds at 0 until then)".into(),
            ],
        }
    }

    async fn run(self, ctx: ServiceContext) -> Result<(), ServiceError> {
        let bus = &ctx.bus;
        let cfg = &self.cfg;
        let p = &cfg.profile;
        let truth = &self.world.truth;
        let res = truth.resolution_m();
        let camera = Sensor::new(p.fov_deg, p.range_m, res, SensorModel::ExactTraversal);
        let ring = Sensor::new(
            360.0,
            cfg.startup_scan_m.max(res),
            res,
            SensorModel::ExactTraversal,
        );
        let mut pubs = Pubs {
            scan: bus.publisher(topics::SCAN).await?,
            odom: bus.publisher(topics::ODOM).await?,
            clock: bus.publisher(topics::CLOCK).await?,
            robot: bus.robot_id().to_string(),
            scan_seq: 0,
            odom_seq: 0,
            clock_seq: 0,
        };
        let mut cmd_vel = bus.subscriber(topics::CMD_VEL).await?;
        let mut cmd_pose = bus.subscriber(topics::CMD_POSE).await?;
        tracing::info!(world = %self.world.name, cells = %format!("{}×{}", truth.size_x(), truth.size_y()),
            start = ?vantage_runtime::convert::xy_yaw(&self.start), rtf = cfg.real_time_factor, "sim bridge ready");

        let camera_period = 1.0 / p.camera_rate_hz;
        let odom_period = 1.0 / cfg.odom_rate_hz;
        let clock_period = 1.0 / cfg.clock_rate_hz;
        let max_steps = ((2.0 * odom_period / cfg.step_s).ceil() as usize).max(1);
        let mut k = Kinematics::at_rest(self.start);
        let mut sim_t = 0.0f64;
        let mut started = false;
        let mut cmd = (Vector2::zeros(), 0.0f64);
        let mut cmd_t = f64::NEG_INFINITY;
        let (mut next_scan, mut next_odom, mut next_clock) = (0.0, 0.0, 0.0);
        let mut wall0 = Instant::now();
        let mut sim0 = 0.0;
        let mut collisions = 0u64;
        let mut last_lag_warn: Option<Instant> = None;
        loop {
            if ctx.shutdown.is_triggered() {
                break;
            }
            while let Some(tw) = cmd_vel.try_recv() {
                if !started {
                    started = true;
                    wall0 = Instant::now();
                    sim0 = sim_t;
                    tracing::info!("first command: the sim clock starts");
                }
                cmd = (tw.linear_mps, tw.angular_radps);
                cmd_t = sim_t;
            }
            while let Some(ps) = cmd_pose.try_recv() {
                let t = ps.pose.translation.vector;
                let g = truth.grid_from_map(nalgebra::Point2::new(t.x, t.y));
                let (cx, cy) = truth.clamp_cell(g.x, g.y);
                let radius = vantage_core::footprint::body_radius_vox(p, res);
                if truth.get(cx, cy) == Cell::Free
                    && vantage_core::footprint::disc_clear_of_walls(truth, g, radius)
                {
                    k = Kinematics::at_rest(ps.pose);
                    started = true;
                } else {
                    tracing::warn!(pose = ?vantage_runtime::convert::xy_yaw(&ps.pose), "cmd_pose into an obstacle refused");
                }
            }
            if !started {
                if cfg.startup_scan_m > 0.0 {
                    pubs.scan(
                        truth,
                        &k.map_from_robot,
                        ring.fov_rad,
                        ring.n_rays,
                        cfg.startup_scan_m,
                        camera_period,
                        0.0,
                    );
                }
                pubs.scan(
                    truth,
                    &k.map_from_robot,
                    camera.fov_rad,
                    camera.n_rays,
                    p.range_m,
                    camera_period,
                    0.0,
                );
                pubs.odom(&k, 0.0);
                pubs.clock(0.0, cfg.real_time_factor);
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs_f64(cfg.paused_publish_period_s)) => {}
                    _ = ctx.shutdown.wait() => break,
                }
                continue;
            }
            let target = sim0 + wall0.elapsed().as_secs_f64() * cfg.real_time_factor;
            let mut steps = 0;
            while sim_t + cfg.step_s <= target + 1e-12 && steps < max_steps {
                let (v, w) = if sim_t - cmd_t > cfg.cmd_timeout_s {
                    (Vector2::zeros(), 0.0)
                } else {
                    cmd
                };
                if k.step(v, w, cfg.step_s, p, truth) {
                    collisions += 1;
                    if collisions.is_power_of_two() {
                        tracing::warn!(collisions, pose = ?vantage_runtime::convert::xy_yaw(&k.map_from_robot), "step into an obstacle refused: robot stopped");
                    }
                }
                sim_t += cfg.step_s;
                steps += 1;
                if sim_t + 1e-9 >= next_scan {
                    next_scan += camera_period;
                    pubs.scan(
                        truth,
                        &k.map_from_robot,
                        camera.fov_rad,
                        camera.n_rays,
                        p.range_m,
                        camera_period,
                        sim_t,
                    );
                }
                if sim_t + 1e-9 >= next_odom {
                    next_odom += odom_period;
                    pubs.odom(&k, sim_t);
                }
                if sim_t + 1e-9 >= next_clock {
                    next_clock += clock_period;
                    pubs.clock(sim_t, cfg.real_time_factor);
                }
            }
            if target - sim_t > 0.5 {
                if last_lag_warn.is_none_or(|t| t.elapsed() > Duration::from_secs(10)) {
                    tracing::warn!(
                        behind_s = target - sim_t,
                        "host cannot keep up with the real-time factor: the sim slows down"
                    );
                    last_lag_warn = Some(Instant::now());
                }
                wall0 = Instant::now();
                sim0 = sim_t;
            }
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_millis(1)) => {}
                _ = ctx.shutdown.wait() => break,
            }
        }
        tracing::info!(sim_time_s = sim_t, collisions, "sim bridge stopping");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use vantage_core::OccupancyGrid;

    /// A free 4 m square with a wall at x = 3 m.
    fn room() -> OccupancyGrid {
        let mut g = OccupancyGrid::new(20, 20, 0.2, Point2::origin(), Cell::Free);
        for y in 0..20 {
            g.set(15, y, Cell::Occupied);
        }
        g
    }

    #[test]
    fn the_robot_accelerates_within_its_limits_and_never_enters_a_wall() {
        let p = RobotProfile::paper();
        let truth = room();
        let mut k = Kinematics::at_rest(Isometry2::new(nalgebra::Vector2::new(1.0, 2.0), 0.0));
        // Full speed ahead (+x, base frame), far more than the profile allows.
        let dt = 0.01;
        k.step(nalgebra::Vector2::new(10.0, 0.0), 0.0, dt, &p, &truth);
        assert!((k.velocity_map_mps.norm() - p.max_accel_mps2 * dt).abs() < 1e-12);
        let mut refused = false;
        for _ in 0..2000 {
            refused |= k.step(nalgebra::Vector2::new(10.0, 0.0), 0.0, dt, &p, &truth);
            assert!(k.velocity_map_mps.norm() <= p.max_speed_mps + 1e-12);
            let g = truth.grid_from_map(Point2::new(
                k.map_from_robot.translation.x,
                k.map_from_robot.translation.y,
            ));
            let (cx, cy) = truth.clamp_cell(g.x, g.y);
            assert_eq!(truth.get(cx, cy), Cell::Free, "entered the wall at {g:?}");
        }
        assert!(refused, "the wall stops the robot");
        assert_eq!(k.velocity_map_mps, nalgebra::Vector2::zeros());
        assert!(k.map_from_robot.translation.x < 3.0);
    }

    #[test]
    fn a_body_stops_its_radius_short_of_the_wall() {
        // The wall's cells span x = 3.0..3.2 m; a Burger's centre must stay 0.105 m before it.
        let p = RobotProfile::turtlebot3_burger();
        let truth = room();
        let mut k = Kinematics::at_rest(Isometry2::new(nalgebra::Vector2::new(2.0, 2.0), 0.0));
        let mut refused = false;
        for _ in 0..2000 {
            refused |= k.step(nalgebra::Vector2::new(1.0, 0.0), 0.0, 0.01, &p, &truth);
            assert!(k.map_from_robot.translation.x <= 3.0 - p.radius_m + 1e-9);
        }
        assert!(refused, "the wall stops the body");
        // It stops within one step of the wall (speed × step), not earlier.
        let one_step = p.max_speed_mps * 0.01;
        assert!(
            k.map_from_robot.translation.x > 3.0 - p.radius_m - one_step - 1e-9,
            "{k:?}"
        );
    }

    #[test]
    fn a_base_frame_command_turns_with_the_robot() {
        let p = RobotProfile::paper();
        let truth = room();
        let yaw = std::f64::consts::FRAC_PI_2;
        let mut k = Kinematics::at_rest(Isometry2::new(nalgebra::Vector2::new(1.0, 1.0), yaw));
        for _ in 0..100 {
            k.step(nalgebra::Vector2::new(0.5, 0.0), 0.0, 0.01, &p, &truth);
        }
        // Facing +y, "forward" is +y in the map and +x in the base frame.
        assert!(k.velocity_map_mps.x.abs() < 1e-9 && k.velocity_map_mps.y > 0.4);
        let v = k.velocity_base_mps();
        assert!((v.x - k.velocity_map_mps.y).abs() < 1e-9 && v.y.abs() < 1e-9);
    }
}
