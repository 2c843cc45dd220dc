//! The simulated robot in a ground-truth world (docs/original-code.md §1.5, §2.3–2.4): its observed map, start-up
//! scans, straight moves executed on the ramps with a measurement at every camera tick, teleports, and
//! the segment checks that decide whether a move is safe (known free) or collides (ground truth).

use crate::grid::{clamp_round, Cell, GridPose, OccupancyGrid};
use crate::motion::MotionModel;
use crate::sensor::{traverse_cells, Sensor, SensorModel};
use crate::world::World;
use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

/// How a straight segment is checked against a map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SegmentCheck {
    /// The authors' check: points every 0.1 voxel (start excluded, end included), each rounded
    /// half-to-even and clamped.
    PaperSampled,
    /// Every cell the segment touches, start and end cells included (no corner cutting).
    ExactTraversal,
}

/// Whether `pred` holds for every cell of the segment from `from` by `delta` (grid coordinates).
/// Segments that end outside the map fail.
pub fn segment_all(
    grid: &OccupancyGrid,
    from: Point2<f64>,
    delta: Vector2<f64>,
    check: SegmentCheck,
    mut pred: impl FnMut(Cell) -> bool,
) -> bool {
    let to = from + delta;
    let (tx, ty) = (to.x.round_ties_even(), to.y.round_ties_even());
    if !(tx >= 0.0 && ty >= 0.0 && tx < grid.size_x() as f64 && ty < grid.size_y() as f64) {
        return false;
    }
    // The end cell is part of every check: test it first, it rejects most random samples at once.
    let (ex, ey) = grid.clamp_cell(to.x, to.y);
    if !pred(grid.get(ex, ey)) {
        return false;
    }
    let dist = delta.norm();
    match check {
        SegmentCheck::PaperSampled => {
            let n = (dist / 0.1).ceil() as usize;
            (0..n).all(|i| {
                let f = (i + 1) as f64 / n as f64;
                let (x, y) = grid.clamp_cell(from.x + delta.x * f, from.y + delta.y * f);
                pred(grid.get(x, y))
            })
        }
        SegmentCheck::ExactTraversal => {
            let (sx, sy) = grid.clamp_cell(from.x, from.y);
            if !pred(grid.get(sx, sy)) {
                return false;
            }
            if dist == 0.0 {
                return true;
            }
            let mut ok = true;
            traverse_cells(
                grid,
                from.x,
                from.y,
                delta.x / dist,
                delta.y / dist,
                dist,
                |x, y| {
                    ok = pred(grid.get(x, y));
                    ok
                },
            );
            ok
        }
    }
}

/// Whether a move by `delta` from `from` stays in known free space of `observed`.
pub fn is_safe(
    observed: &OccupancyGrid,
    from: Point2<f64>,
    delta: Vector2<f64>,
    check: SegmentCheck,
) -> bool {
    segment_all(observed, from, delta, check, |c| c == Cell::Free)
}

/// What executing one straight move did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MoveOutcome {
    /// Duration (s); 0 if the move was refused.
    pub duration_s: f64,
    /// Travelled distance (voxels).
    pub distance_vox: f64,
    /// Cells that were unknown before and are known after.
    pub newly_observed: usize,
    /// The segment crossed a ground-truth obstacle and the move was refused (the robot stays).
    pub collided: bool,
}

/// The robot in its world: pose, observed map and the sensor and motion models.
#[derive(Clone, Debug)]
pub struct Robot {
    /// Current pose (grid coordinates).
    pub pose: GridPose,
    /// The robot's map (free / occupied / unknown).
    pub observed: OccupancyGrid,
    /// The camera.
    pub sensor: Sensor,
    /// Ramps and camera rate.
    pub motion: MotionModel,
    /// How moves are checked against the ground truth.
    pub segment_check: SegmentCheck,
    /// Radius of the robot's body (voxels; 0 = a point). A body collides when its disc, swept along
    /// a move, overlaps an occupied ground-truth cell ([`crate::footprint::disc_sweep_clear`]).
    pub body_radius_vox: f64,
    known_cells: usize,
}

impl Robot {
    /// Places the robot at `start` with an all-unknown map and runs the start-up procedure of §1.5: one
    /// measurement, own cell free, then (if `margin_m > 0`) a 360° measurement of range `margin_m`.
    pub fn start(
        world: &World,
        start: GridPose,
        sensor: Sensor,
        motion: MotionModel,
        segment_check: SegmentCheck,
        margin_m: f64,
    ) -> Self {
        Self::start_with_body(world, start, sensor, motion, segment_check, margin_m, 0.0)
    }

    /// [`Robot::start`] for a robot whose body is a disc of `body_radius_vox`: every cell under the
    /// disc is known free from the start (the robot stands on it), where a point robot knows only its
    /// own cell. The caller checks that the disc is clear of walls.
    pub fn start_with_body(
        world: &World,
        start: GridPose,
        sensor: Sensor,
        motion: MotionModel,
        segment_check: SegmentCheck,
        margin_m: f64,
        body_radius_vox: f64,
    ) -> Self {
        let mut robot = Self {
            pose: start,
            observed: world.truth.like(Cell::Unknown),
            sensor,
            motion,
            segment_check,
            body_radius_vox: body_radius_vox.max(0.0),
            known_cells: 0,
        };
        robot.measure(&world.truth);
        let under = if robot.body_radius_vox > 0.0 {
            crate::footprint::cells_under_disc(
                &robot.observed,
                start.position,
                robot.body_radius_vox,
            )
        } else {
            vec![start.cell(&robot.observed)]
        };
        for (x, y) in under {
            if robot.observed.get(x, y) == Cell::Unknown {
                robot.known_cells += 1;
            }
            robot.observed.set(x, y, Cell::Free);
        }
        if margin_m > 0.0 {
            let res = world.truth.resolution_m();
            let ring = Sensor::new(360.0, margin_m, res, sensor.model);
            robot.known_cells += ring.measure(&world.truth, &mut robot.observed, &robot.pose);
        }
        robot
    }

    /// Number of cells of the observed map that are not unknown (the authors' "explored area").
    pub fn known_cells(&self) -> usize {
        self.known_cells
    }

    /// Takes a measurement at the current pose; returns the newly observed cells.
    pub fn measure(&mut self, truth: &OccupancyGrid) -> usize {
        let n = self.sensor.measure(truth, &mut self.observed, &self.pose);
        self.known_cells += n;
        n
    }

    /// Executes a straight move by `delta` (voxels) to absolute yaw `target_yaw_rad`, on the ramps, with
    /// a measurement at every camera tick from the start pose to the goal (docs/original-code.md §2.3). A move
    /// whose segment crosses a ground-truth obstacle — for a robot with a body: whose swept disc
    /// overlaps one — is refused (`collided`, the robot does not move).
    pub fn execute_move(
        &mut self,
        truth: &OccupancyGrid,
        delta: Vector2<f64>,
        target_yaw_rad: f64,
    ) -> MoveOutcome {
        let start = self.pose;
        let clear = if self.body_radius_vox > 0.0 {
            crate::footprint::disc_sweep_clear(
                truth,
                start.position,
                delta,
                self.body_radius_vox,
                |c| c != Cell::Free,
            )
        } else {
            segment_all(truth, start.position, delta, self.segment_check, |c| {
                c == Cell::Free
            })
        };
        if !clear {
            return MoveOutcome {
                collided: true,
                ..MoveOutcome::default()
            };
        }
        let target_yaw = target_yaw_rad.rem_euclid(std::f64::consts::TAU);
        let timing = self.motion.plan_move(delta, start.yaw_rad, target_yaw);
        let (distance, duration) = (timing.distance_vox, timing.duration_s);
        let ticks = (duration * self.motion.camera_rate_hz).ceil() as usize;
        let mut newly = 0;
        for i in 0..=ticks {
            let t = i as f64 / self.motion.camera_rate_hz;
            let (x, turned) = timing.at(t);
            let position = if distance > 0.0 {
                start.position + delta * (x / distance)
            } else {
                start.position
            };
            self.pose = GridPose::new(position, start.yaw_rad + turned);
            newly += self.measure(truth);
        }
        self.pose.yaw_rad = self.pose.yaw_rad.rem_euclid(std::f64::consts::TAU);
        MoveOutcome {
            duration_s: duration,
            distance_vox: distance,
            newly_observed: newly,
            collided: false,
        }
    }

    /// Teleports to `goal` (the authors' global move: no time, no distance) and takes one measurement.
    pub fn teleport(&mut self, truth: &OccupancyGrid, goal: GridPose) -> usize {
        self.pose = goal;
        self.measure(truth)
    }

    /// The sensor this robot uses.
    pub fn sensor_model(&self) -> SensorModel {
        self.sensor.model
    }
}

/// Cell of a grid coordinate on `grid` (round half to even, clamped).
pub fn cell_of(grid: &OccupancyGrid, p: Point2<f64>) -> (usize, usize) {
    (
        clamp_round(p.x, grid.size_x()),
        clamp_round(p.y, grid.size_y()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frontier::tests::fixture;
    use crate::motion::RobotProfile;

    fn corridor() -> World {
        World {
            name: "corridor".into(),
            truth: fixture(
                "
                ############
                #..........#
                #..........#
                #....#.....#
                #..........#
                ############
                ",
            ),
        }
    }

    #[test]
    fn segment_checks_detect_walls_and_unknown() {
        let w = corridor();
        let from = Point2::new(3.0, 1.0);
        for check in [SegmentCheck::PaperSampled, SegmentCheck::ExactTraversal] {
            let row1 = Point2::new(1.0, 1.0);
            assert!(segment_all(
                &w.truth,
                row1,
                Vector2::new(0.0, 8.0),
                check,
                |c| c == Cell::Free
            ));
            assert!(
                !segment_all(&w.truth, from, Vector2::new(0.0, 5.0), check, |c| c
                    == Cell::Free),
                "{check:?}"
            );
            assert!(
                !segment_all(&w.truth, from, Vector2::new(0.0, 40.0), check, |_| true),
                "outside"
            );
        }
    }

    #[test]
    fn exact_check_refuses_to_cut_a_corner() {
        let w = World {
            name: "corner".into(),
            truth: fixture(
                "
                ....
                .#..
                ..#.
                ....
                ",
            ),
        };
        // The diagonal from (1, 2) to (2, 1) passes exactly between two obstacles.
        let ok = segment_all(
            &w.truth,
            Point2::new(1.0, 2.0),
            Vector2::new(1.0, -1.0),
            SegmentCheck::ExactTraversal,
            |c| c == Cell::Free,
        );
        assert!(!ok);
    }

    #[test]
    fn moves_take_the_ramp_time_and_scan_along_the_way() {
        let w = corridor();
        let profile = RobotProfile::paper();
        let sensor = Sensor::new(
            profile.fov_deg,
            profile.range_m,
            0.2,
            SensorModel::PaperSampled,
        );
        let motion = MotionModel::for_resolution(&profile, 0.2);
        let mut r = Robot::start(
            &w,
            GridPose::new(Point2::new(1.0, 1.0), 0.0),
            sensor,
            motion,
            SegmentCheck::PaperSampled,
            0.0,
        );
        let before = r.known_cells();
        let out = r.execute_move(
            &w.truth,
            Vector2::new(0.0, 5.0),
            std::f64::consts::FRAC_PI_2,
        );
        assert!(!out.collided);
        assert!((out.duration_s - 2.0).abs() < 1e-12);
        assert_eq!(r.pose.position, Point2::new(1.0, 6.0));
        assert!((r.pose.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(r.known_cells(), before + out.newly_observed);
        assert_eq!(
            r.known_cells(),
            w.truth.cells().len() - r.observed.counts().unknown
        );
        let blocked = r.execute_move(&w.truth, Vector2::new(2.0, -1.0), 0.0);
        assert!(blocked.collided);
        assert_eq!(r.pose.position, Point2::new(1.0, 6.0));
    }
}
