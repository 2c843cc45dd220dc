//! The camera as 2-D ray casting on the ground truth (sim bridge) and the inverse model that fuses a
//! scan into an occupancy grid (mapper).
//!
//! Both walk every cell a ray passes through with the core's exact traversal
//! ([`vantage_core::sensor::traverse_cells`], the `default` preset's sensor model). A ray's range is
//! the distance along it to where it enters the first occupied cell (a laser's range), or `+inf`
//! for no return within range; fusing marks the cells before that point free and the cell entered
//! there occupied, so a fused scan reproduces what the core's `Sensor::measure` copies from the
//! truth.

use nalgebra::Isometry2;
use vantage_core::sensor::traverse_cells;
use vantage_core::{Cell, OccupancyGrid};
use vantage_msgs::LaserScan;

/// Slack (voxels) when matching a transmitted `f32` range to a cell boundary.
const RANGE_EPS_VOX: f64 = 1e-3;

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

/// The rays of a scan: origin (grid coordinates) and unit directions.
struct Rays {
    ox: f64,
    oy: f64,
    yaw: f64,
    angle_min: f64,
    inc: f64,
}

impl Rays {
    fn new(
        grid: &OccupancyGrid,
        map_from_sensor: &Isometry2<f64>,
        angle_min: f64,
        inc: f64,
    ) -> Self {
        let t = map_from_sensor.translation.vector;
        let o = grid.grid_from_map(nalgebra::Point2::new(t.x, t.y));
        Self {
            ox: o.x,
            oy: o.y,
            yaw: map_from_sensor.rotation.angle(),
            angle_min,
            inc,
        }
    }

    fn dir(&self, i: usize) -> (f64, f64) {
        let phi = self.yaw + self.angle_min + i as f64 * self.inc;
        let (s, c) = phi.sin_cos();
        (c, s)
    }
}

/// Ranges (metres; `+inf` = no return) of `n_rays` rays spread evenly over `fov_rad` around the
/// sensor's x axis, cast on `truth` up to `range_m`. Ray 0 is at `-fov/2`.
pub fn cast(
    truth: &OccupancyGrid,
    map_from_sensor: &Isometry2<f64>,
    fov_rad: f64,
    n_rays: usize,
    range_m: f64,
) -> Vec<f32> {
    let n = n_rays.max(2);
    let (angle_min, inc) = angles(fov_rad, n);
    let rays = Rays::new(truth, map_from_sensor, angle_min, inc);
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

/// `(angle_min_rad, angle_increment_rad)` of `n ≥ 2` rays over `fov_rad` (a 360° ring does not repeat
/// its first ray).
pub fn angles(fov_rad: f64, n: usize) -> (f64, f64) {
    if fov_rad >= std::f64::consts::TAU - 1e-9 {
        (-std::f64::consts::PI, std::f64::consts::TAU / n as f64)
    } else {
        (-fov_rad / 2.0, fov_rad / (n - 1) as f64)
    }
}

/// Fuses `scan` into `map` (the sensor pose is in the scan); returns the cells that were unknown
/// before and are known now.
pub fn fuse(map: &mut OccupancyGrid, scan: &LaserScan) -> usize {
    let res = map.resolution_m();
    let rays = Rays::new(
        map,
        &scan.map_from_sensor,
        scan.angle_min_rad,
        scan.angle_increment_rad,
    );
    let max_vox = f64::from(scan.range_max_m) / res;
    let mut newly = 0;
    for (i, r) in scan.ranges_m.iter().enumerate() {
        let (dx, dy) = rays.dir(i);
        let hit_vox = if r.is_finite() {
            Some(f64::from(*r) / res)
        } else {
            None
        };
        let length = hit_vox.map_or(max_vox, |h| h + RANGE_EPS_VOX);
        let mut cells = Vec::new();
        traverse_cells(map, rays.ox, rays.oy, dx, dy, length, |x, y| {
            let occupied = hit_vox
                .is_some_and(|h| entry_t(x, y, rays.ox, rays.oy, dx, dy) >= h - RANGE_EPS_VOX);
            cells.push((x, y, occupied));
            !occupied
        });
        for (x, y, occupied) in cells {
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
    use nalgebra::{Point2, Vector2};
    use vantage_core::sensor::{Sensor, SensorModel};
    use vantage_core::GridPose;
    use vantage_msgs::{frames, Header, Stamp};

    fn scan_msg(
        pose: Isometry2<f64>,
        fov: f64,
        n: usize,
        range_m: f64,
        truth: &OccupancyGrid,
    ) -> LaserScan {
        let (amin, inc) = angles(fov, n);
        LaserScan {
            header: Header::new("r", 0, Stamp::sim(0.0), frames::SENSOR),
            map_from_sensor: pose,
            angle_min_rad: amin,
            angle_max_rad: amin + inc * (n - 1) as f64,
            angle_increment_rad: inc,
            time_increment_s: 0.0,
            scan_time_s: 0.2,
            range_min_m: 0.0,
            range_max_m: range_m as f32,
            ranges_m: cast(truth, &pose, fov, n, range_m),
        }
    }

    #[test]
    fn a_fused_scan_matches_the_core_measurement() {
        let (world, _) = vantage_core::builtin::demo_maze().expect("demo maze");
        let truth = &world.truth;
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
            let sensor = Sensor::new(90.0, 5.0, 0.2, SensorModel::ExactTraversal);
            let mut lab = truth.like(Cell::Unknown);
            sensor.measure(truth, &mut lab, &p);
            let iso = truth.map_pose_from_grid(&p);
            let msg = scan_msg(iso, sensor.fov_rad, sensor.n_rays, 5.0, truth);
            let mut rt = truth.like(Cell::Unknown);
            fuse(&mut rt, &msg);
            let differ = (0..lab.cells().len())
                .filter(|&i| lab.at(i) != rt.at(i))
                .count();
            assert!(differ <= 2, "pose ({x}, {y}): {differ} cells differ");
        }
    }

    #[test]
    fn rays_stop_at_walls_and_report_metres() {
        let mut g = OccupancyGrid::new(20, 20, 0.2, Point2::origin(), Cell::Free);
        for y in 0..20 {
            g.set(10, y, Cell::Occupied);
        }
        let pose = g.map_pose_from_grid(&GridPose::new(Point2::new(5.0, 5.0), 0.0));
        let r = cast(&g, &pose, 0.1, 2, 5.0);
        // Cell 10 spans grid x 9.5..10.5: 4.5 voxels from x = 5.
        assert!((r[0] as f64 - 4.5 * 0.2).abs() < 0.01, "{r:?}");
        let far = Isometry2::new(Vector2::new(0.3, 0.3), std::f64::consts::PI);
        assert!(cast(&g, &far, 0.1, 2, 5.0)[0].is_infinite());
    }
}
