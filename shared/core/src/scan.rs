//! A planar range scan: the rays of a laser on the ground truth (what a robot's scanner reports) and
//! the inverse model that fuses a scan back into an occupancy grid (what a mapper does).
//!
//! Both walk every cell a ray passes through with the exact traversal ([`traverse_cells`], the
//! `default` preset's sensor model). A ray's range is the distance along it to where it *enters* the
//! first occupied cell (a laser's range), or `+inf` for no return within range; fusing marks the
//! cells before that point free and the cell entered there occupied, so a fused scan reproduces what
//! [`crate::sensor::Sensor::measure`] copies from the truth.
//!
//! Poses here are metric (`map_from_sensor`, metres and radians in the map frame); ranges are metres.

use crate::grid::{Cell, OccupancyGrid};
use crate::sensor::traverse_cells;
use nalgebra::{Isometry2, Point2};

/// Slack (voxels) when matching a transmitted `f32` range to a cell boundary.
const RANGE_EPS_VOX: f64 = 1e-3;

/// The angles of a scan's rays: ray `i` points at `angle_min_rad + i · angle_increment_rad` in the
/// sensor frame (radians, counter-clockwise from the sensor's x axis).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScanAngles {
    /// Angle of ray 0 (rad, sensor frame).
    pub angle_min_rad: f64,
    /// Angle between consecutive rays (rad).
    pub angle_increment_rad: f64,
}

impl ScanAngles {
    /// `n ≥ 2` rays spread evenly over `fov_rad` around the sensor's x axis, ray 0 at `−fov/2`; a full
    /// 360° ring does not repeat its first ray (ray 0 at −π).
    pub fn spread(fov_rad: f64, n: usize) -> Self {
        let n = n.max(2);
        if fov_rad >= std::f64::consts::TAU - 1e-9 {
            Self {
                angle_min_rad: -std::f64::consts::PI,
                angle_increment_rad: std::f64::consts::TAU / n as f64,
            }
        } else {
            Self {
                angle_min_rad: -fov_rad / 2.0,
                angle_increment_rad: fov_rad / (n - 1) as f64,
            }
        }
    }
}

/// Distance (voxels) along the ray from `(ox, oy)` in direction `(dx, dy)` at which it enters cell
/// `(cx, cy)` (0 for the cell holding the origin).
fn entry_t(cx: usize, cy: usize, ox: f64, oy: f64, dx: f64, dy: f64) -> f64 {
    let axis = |c: f64, o: f64, d: f64| {
        if d == 0.0 {
            if o >= c - 0.5 && o < c + 0.5 {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            }
        } else {
            ((c - 0.5 - o) / d).min((c + 0.5 - o) / d)
        }
    };
    axis(cx as f64, ox, dx)
        .max(axis(cy as f64, oy, dy))
        .max(0.0)
}

/// The rays of a scan on one grid: origin (grid coordinates), heading and angles.
struct Rays {
    ox: f64,
    oy: f64,
    yaw: f64,
    angles: ScanAngles,
}

impl Rays {
    fn new(grid: &OccupancyGrid, map_from_sensor: &Isometry2<f64>, angles: ScanAngles) -> Self {
        let t = map_from_sensor.translation.vector;
        let o = grid.grid_from_map(Point2::new(t.x, t.y));
        Self {
            ox: o.x,
            oy: o.y,
            yaw: map_from_sensor.rotation.angle(),
            angles,
        }
    }

    /// Unit direction (map axes) of ray `i`.
    fn dir(&self, i: usize) -> (f64, f64) {
        let phi = self.yaw + self.angles.angle_min_rad + i as f64 * self.angles.angle_increment_rad;
        let (s, c) = phi.sin_cos();
        (c, s)
    }
}

/// Ranges (metres; `+inf` = no return) of `n` rays at `angles` from `map_from_sensor`, cast on
/// `truth` up to `range_m`.
pub fn laser_ranges(
    truth: &OccupancyGrid,
    map_from_sensor: &Isometry2<f64>,
    angles: ScanAngles,
    n: usize,
    range_m: f64,
) -> Vec<f32> {
    let rays = Rays::new(truth, map_from_sensor, angles);
    let res = truth.resolution_m();
    let range_vox = range_m / res;
    (0..n)
        .map(|i| {
            let (dx, dy) = rays.dir(i);
            let mut hit = None;
            traverse_cells(truth, rays.ox, rays.oy, dx, dy, range_vox, |x, y| {
                if truth.get(x, y) == Cell::Occupied {
                    hit = Some((x, y));
                    false
                } else {
                    true
                }
            });
            match hit {
                Some((x, y)) => (entry_t(x, y, rays.ox, rays.oy, dx, dy) * res) as f32,
                None => f32::INFINITY,
            }
        })
        .collect()
}

/// Fuses the ranges of one scan taken from `map_from_sensor` into `map`: the cells a ray passes
/// before its return become free, the cell it enters there occupied; a ray with no finite range
/// clears up to `range_max_m`. Returns the cells that were unknown before and are known now.
pub fn fuse_scan(
    map: &mut OccupancyGrid,
    map_from_sensor: &Isometry2<f64>,
    angles: ScanAngles,
    range_max_m: f64,
    ranges_m: &[f32],
) -> usize {
    let res = map.resolution_m();
    let rays = Rays::new(map, map_from_sensor, angles);
    let max_vox = range_max_m / res;
    let mut newly = 0;
    let mut cells = Vec::new();
    for (i, r) in ranges_m.iter().enumerate() {
        let (dx, dy) = rays.dir(i);
        let hit_vox = r.is_finite().then(|| f64::from(*r) / res);
        let length = hit_vox.map_or(max_vox, |h| h + RANGE_EPS_VOX);
        cells.clear();
        traverse_cells(map, rays.ox, rays.oy, dx, dy, length, |x, y| {
            let occupied = hit_vox
                .is_some_and(|h| entry_t(x, y, rays.ox, rays.oy, dx, dy) >= h - RANGE_EPS_VOX);
            cells.push((x, y, occupied));
            !occupied
        });
        for &(x, y, occupied) in &cells {
            if map.get(x, y) == Cell::Unknown {
                newly += 1;
            }
            map.set(x, y, if occupied { Cell::Occupied } else { Cell::Free });
        }
    }
    newly
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridPose;
    use crate::sensor::{Sensor, SensorModel};
    use nalgebra::Vector2;

    #[test]
    fn a_fused_scan_matches_the_camera_measurement() {
        let (world, _) = crate::builtin::demo_maze().expect("demo maze");
        let truth = &world.truth;
        let mut compared = 0;
        for (x, y, yaw) in [
            (87.3, 31.1, 3.39),
            (120.0, 120.0, 0.7),
            (40.5, 200.25, -2.0),
        ] {
            let p = GridPose::new(
                Point2::new(x, y),
                f64::rem_euclid(yaw, std::f64::consts::TAU),
            );
            if truth.get(x.round() as usize, y.round() as usize) != Cell::Free {
                continue;
            }
            compared += 1;
            let sensor = Sensor::new(90.0, 5.0, 0.2, SensorModel::ExactTraversal);
            let mut lab = truth.like(Cell::Unknown);
            sensor.measure(truth, &mut lab, &p);
            let iso = truth.map_pose_from_grid(&p);
            let angles = ScanAngles::spread(sensor.fov_rad, sensor.n_rays);
            let ranges = laser_ranges(truth, &iso, angles, sensor.n_rays, 5.0);
            let mut fused = truth.like(Cell::Unknown);
            let newly = fuse_scan(&mut fused, &iso, angles, 5.0, &ranges);
            assert!(newly > 50, "pose ({x}, {y}): only {newly} cells fused");
            let differ = (0..lab.cells().len())
                .filter(|&i| lab.at(i) != fused.at(i))
                .count();
            assert!(differ <= 2, "pose ({x}, {y}): {differ} cells differ");
        }
        assert!(compared >= 2, "only {compared} poses were on free cells");
    }

    #[test]
    fn rays_stop_at_walls_and_report_metres() {
        let mut g = OccupancyGrid::new(20, 20, 0.2, Point2::origin(), Cell::Free);
        for y in 0..20 {
            g.set(10, y, Cell::Occupied);
        }
        let pose = g.map_pose_from_grid(&GridPose::new(Point2::new(5.0, 5.0), 0.0));
        let narrow = ScanAngles::spread(0.1, 2);
        let r = laser_ranges(&g, &pose, narrow, 2, 5.0);
        // Cell 10 spans grid x 9.5..10.5: 4.5 voxels from x = 5.
        assert!((r[0] as f64 - 4.5 * 0.2).abs() < 0.01, "{r:?}");
        let far = Isometry2::new(Vector2::new(0.3, 0.3), std::f64::consts::PI);
        assert!(laser_ranges(&g, &far, narrow, 2, 5.0)[0].is_infinite());
    }

    #[test]
    fn a_ring_does_not_repeat_its_first_ray() {
        let a = ScanAngles::spread(std::f64::consts::TAU, 360);
        assert!((a.angle_min_rad + std::f64::consts::PI).abs() < 1e-12);
        assert!((a.angle_increment_rad * 360.0 - std::f64::consts::TAU).abs() < 1e-9);
        let cam = ScanAngles::spread(std::f64::consts::FRAC_PI_2, 3);
        assert!((cam.angle_min_rad + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!((cam.angle_increment_rad - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    }
}
