//! The camera as 2-D ray casting (docs/original-code.md §3): one pattern of rays over the field of view, used
//! both to observe the ground truth (a measurement) and to predict the information gain of a candidate
//! view on the robot's own map.
//!
//! Two traversal models:
//! * [`SensorModel::PaperSampled`] — the authors' code: `n_rays = ceil(1.5 · range · 2π · fov/360 / res)`,
//!   samples at integer radii `r = 1 … floor(range/res) + 1`, each rounded half-to-even and clamped to the
//!   grid (cells can be skipped on diagonals). Reproduces the golden values exactly.
//! * [`SensorModel::ExactTraversal`] — every cell a ray passes through, in order, up to the range
//!   (Amanatides–Woo), starting at the robot's own cell; rays end at the map edge.
//!
//! Rays stop at the first occupied cell (which is itself seen). For the gain, unknown cells are
//! transparent (optimistic) and only known-occupied cells stop a ray.

use crate::grid::{clamp_round, round_half_even_index, Cell, GridPose, OccupancyGrid};
use serde::{Deserialize, Serialize};

/// How a ray visits the cells along it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SensorModel {
    /// The authors' sampling at integer radii with half-to-even rounding (may skip cells).
    PaperSampled,
    /// Exact cell traversal: no skipped cells.
    ExactTraversal,
}

/// The camera in grid units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// Field of view (rad).
    pub fov_rad: f64,
    /// Range (voxels).
    pub range_vox: f64,
    /// Number of rays across the field of view (both edges included).
    pub n_rays: usize,
    /// Cell traversal model.
    pub model: SensorModel,
}

/// What a ray visitor tells the traversal after a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RayStep {
    Continue,
    Stop,
}

impl Sensor {
    /// Whether the sensor sees all around (a 360° lidar): then a view's yaw does not matter.
    pub fn is_panoramic(&self) -> bool {
        self.fov_rad >= std::f64::consts::TAU - 1e-9
    }

    /// The camera of `fov_deg` degrees and `range_m` metres on a grid of `resolution_m` m per cell, with
    /// the authors' ray count.
    pub fn new(fov_deg: f64, range_m: f64, resolution_m: f64, model: SensorModel) -> Self {
        let n_rays = (1.5 * range_m * 2.0 * std::f64::consts::PI * fov_deg / 360.0 / resolution_m)
            .ceil()
            .max(2.0) as usize;
        Self {
            fov_rad: fov_deg / 180.0 * std::f64::consts::PI,
            range_vox: range_m / resolution_m,
            n_rays,
            model,
        }
    }

    /// Samples per ray of the paper pattern: the authors' `r = 0; while r <= range: r += 1` loop gives
    /// radii 1 … floor(range) + 1.
    fn samples_per_ray(&self) -> usize {
        let mut r = 0.0;
        let mut n = 0;
        while r <= self.range_vox {
            r += 1.0;
            n += 1;
        }
        n
    }

    /// Angle (rad, map frame) of ray `i` for a camera heading `yaw_rad`.
    #[inline]
    fn ray_angle(&self, yaw_rad: f64, i: usize) -> f64 {
        let dphi = self.fov_rad / (self.n_rays - 1) as f64;
        yaw_rad - self.fov_rad / 2.0 + i as f64 * dphi
    }

    /// Calls `visit(flat_index)` for the cells of every ray from `pose` on `grid`'s shape; a ray ends when
    /// `visit` says stop.
    #[inline]
    fn cast<F: FnMut(usize) -> RayStep>(
        &self,
        grid: &OccupancyGrid,
        pose: &GridPose,
        mut visit: F,
    ) {
        let n_samples = self.samples_per_ray();
        for i in 0..self.n_rays {
            let phi = self.ray_angle(pose.yaw_rad, i);
            match self.model {
                SensorModel::PaperSampled => {
                    self.cast_sampled(grid, pose, phi, n_samples, &mut visit)
                }
                SensorModel::ExactTraversal => self.cast_exact(grid, pose, phi, &mut visit),
            }
        }
    }

    fn cast_sampled<F: FnMut(usize) -> RayStep>(
        &self,
        grid: &OccupancyGrid,
        pose: &GridPose,
        phi: f64,
        n_samples: usize,
        visit: &mut F,
    ) {
        let (s, c) = phi.sin_cos();
        let (px, py) = (pose.position.x, pose.position.y);
        let (nx, ny) = (grid.size_x(), grid.size_y());
        // Samples inside the grid need no clamping; the grid is convex, so once a ray has left it, it
        // stays out and every later sample is clamped onto the border.
        let (max_x, max_y) = ((nx - 1) as f64, (ny - 1) as f64);
        for k in 1..=n_samples {
            let r = k as f64;
            let (fx, fy) = (px + r * c, py + r * s);
            let index = if fx >= 0.0 && fx <= max_x && fy >= 0.0 && fy <= max_y {
                round_half_even_index(fx) * ny + round_half_even_index(fy)
            } else {
                clamp_round(fx, nx) * ny + clamp_round(fy, ny)
            };
            if visit(index) == RayStep::Stop {
                return;
            }
        }
    }

    fn cast_exact<F: FnMut(usize) -> RayStep>(
        &self,
        grid: &OccupancyGrid,
        pose: &GridPose,
        phi: f64,
        visit: &mut F,
    ) {
        let (dy, dx) = phi.sin_cos();
        traverse_cells(
            grid,
            pose.position.x,
            pose.position.y,
            dx,
            dy,
            self.range_vox,
            |x, y| visit(grid.index(x, y)) == RayStep::Continue,
        );
    }

    /// Takes a measurement of the ground truth `truth` from `pose`, copying what is seen into `observed`.
    /// Returns the number of cells that were unknown in `observed` before and are known now.
    pub fn measure(
        &self,
        truth: &OccupancyGrid,
        observed: &mut OccupancyGrid,
        pose: &GridPose,
    ) -> usize {
        let mut newly = 0;
        self.cast(truth, pose, |i| {
            let t = truth.at(i);
            if observed.at(i) == Cell::Unknown {
                newly += 1;
            }
            observed.set_at(i, t);
            if t == Cell::Occupied {
                RayStep::Stop
            } else {
                RayStep::Continue
            }
        });
        newly
    }

    /// The gain of a view: number of distinct unknown cells of `observed` the camera would see from
    /// `pose`, treating unknown cells as transparent. `scratch` deduplicates cells between rays.
    pub fn visible_unknown(
        &self,
        observed: &OccupancyGrid,
        pose: &GridPose,
        scratch: &mut GainScratch,
    ) -> usize {
        let stamp = scratch.next_stamp(observed.cells().len());
        let marks = &mut scratch.marks;
        let mut count = 0;
        self.cast(observed, pose, |i| {
            let cell = observed.at(i);
            if marks[i] != stamp {
                marks[i] = stamp;
                if cell == Cell::Unknown {
                    count += 1;
                }
            }
            if cell == Cell::Occupied {
                RayStep::Stop
            } else {
                RayStep::Continue
            }
        });
        count
    }
}

/// Reusable per-cell marks for deduplicating cells across rays without clearing the whole map.
#[derive(Clone, Debug, Default)]
pub struct GainScratch {
    marks: Vec<u32>,
    stamp: u32,
}

impl GainScratch {
    fn next_stamp(&mut self, len: usize) -> u32 {
        if self.marks.len() != len || self.stamp == u32::MAX {
            self.marks = vec![0; len];
            self.stamp = 0;
        }
        self.stamp += 1;
        self.stamp
    }
}

/// Visits, in order, every cell that the segment from grid coordinate `(x0, y0)` in direction
/// `(dx, dy)` (unit vector) passes through within `length` voxels, starting with the cell containing the
/// start. Cells are `[i − 0.5, i + 0.5)` around integer centres. Stops at the grid edge or when `visit`
/// returns `false`.
pub fn traverse_cells<F: FnMut(usize, usize) -> bool>(
    grid: &OccupancyGrid,
    x0: f64,
    y0: f64,
    dx: f64,
    dy: f64,
    length: f64,
    mut visit: F,
) {
    // Shift so that cell i spans [i, i + 1).
    let (sx, sy) = (x0 + 0.5, y0 + 0.5);
    let mut cx = sx.floor() as i64;
    let mut cy = sy.floor() as i64;
    let step_x: i64 = if dx > 0.0 { 1 } else { -1 };
    let step_y: i64 = if dy > 0.0 { 1 } else { -1 };
    let t_delta_x = if dx != 0.0 {
        1.0 / dx.abs()
    } else {
        f64::INFINITY
    };
    let t_delta_y = if dy != 0.0 {
        1.0 / dy.abs()
    } else {
        f64::INFINITY
    };
    let mut t_max_x = if dx > 0.0 {
        (cx as f64 + 1.0 - sx) * t_delta_x
    } else if dx < 0.0 {
        (sx - cx as f64) * t_delta_x
    } else {
        f64::INFINITY
    };
    let mut t_max_y = if dy > 0.0 {
        (cy as f64 + 1.0 - sy) * t_delta_y
    } else if dy < 0.0 {
        (sy - cy as f64) * t_delta_y
    } else {
        f64::INFINITY
    };
    loop {
        if !grid.contains(cx, cy) || !visit(cx as usize, cy as usize) {
            return;
        }
        let t_next = t_max_x.min(t_max_y);
        if t_next > length {
            return;
        }
        if t_max_x < t_max_y {
            cx += step_x;
            t_max_x += t_delta_x;
        } else if t_max_y < t_max_x {
            cy += step_y;
            t_max_y += t_delta_y;
        } else {
            // Exactly through a corner: the segment touches both side cells; visit them too so that a
            // safety check never slips diagonally between two obstacles.
            if grid.contains(cx + step_x, cy) && !visit((cx + step_x) as usize, cy as usize) {
                return;
            }
            if grid.contains(cx, cy + step_y) && !visit(cx as usize, (cy + step_y) as usize) {
                return;
            }
            cx += step_x;
            cy += step_y;
            t_max_x += t_delta_x;
            t_max_y += t_delta_y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;

    fn open_grid(n: usize) -> OccupancyGrid {
        OccupancyGrid::new(n, n, 0.2, Point2::origin(), Cell::Free)
    }

    #[test]
    fn ray_counts_match_the_original() {
        assert_eq!(
            Sensor::new(90.0, 5.0, 0.2, SensorModel::PaperSampled).n_rays,
            59
        );
        assert_eq!(
            Sensor::new(360.0, 2.0, 0.2, SensorModel::PaperSampled).n_rays,
            95
        );
    }

    #[test]
    fn paper_rays_sample_radii_one_to_twenty_six() {
        let truth = open_grid(100);
        let mut observed = truth.like(Cell::Unknown);
        let s = Sensor {
            n_rays: 2,
            fov_rad: 0.0,
            ..Sensor::new(90.0, 5.0, 0.2, SensorModel::PaperSampled)
        };
        let pose = GridPose::new(Point2::new(10.0, 50.0), 0.0);
        let newly = s.measure(&truth, &mut observed, &pose);
        assert_eq!(newly, 26);
        assert_eq!(observed.get(36, 50), Cell::Free);
        assert_eq!(observed.get(37, 50), Cell::Unknown);
        assert_eq!(
            observed.get(10, 50),
            Cell::Unknown,
            "own cell is not sampled"
        );
    }

    #[test]
    fn occupied_cells_stop_rays_and_are_seen() {
        let mut truth = open_grid(60);
        for y in 0..60 {
            truth.set(30, y, Cell::Occupied);
        }
        for model in [SensorModel::PaperSampled, SensorModel::ExactTraversal] {
            let mut observed = truth.like(Cell::Unknown);
            let s = Sensor::new(90.0, 5.0, 0.2, model);
            s.measure(
                &truth,
                &mut observed,
                &GridPose::new(Point2::new(20.0, 30.0), 0.0),
            );
            assert_eq!(observed.get(30, 30), Cell::Occupied, "{model:?}");
            for x in 31..60 {
                for y in 0..60 {
                    assert_eq!(
                        observed.get(x, y),
                        Cell::Unknown,
                        "{model:?} saw through the wall"
                    );
                }
            }
        }
    }

    #[test]
    fn exact_traversal_skips_no_cell_on_a_diagonal() {
        let g = open_grid(20);
        let mut cells = Vec::new();
        let d = std::f64::consts::FRAC_1_SQRT_2;
        traverse_cells(&g, 2.0, 2.0, d, d * 1.0001, 6.0, |x, y| {
            cells.push((x, y));
            true
        });
        for w in cells.windows(2) {
            let (a, b) = (w[0], w[1]);
            let step = (a.0 as i64 - b.0 as i64).abs() + (a.1 as i64 - b.1 as i64).abs();
            assert_eq!(
                step, 1,
                "consecutive cells must share an edge: {a:?} -> {b:?}"
            );
        }
        assert_eq!(cells[0], (2, 2));
        assert!(cells.contains(&(6, 6)));
    }

    #[test]
    fn gain_counts_distinct_unknown_cells_through_unknown_space() {
        let truth = open_grid(100);
        let observed = truth.like(Cell::Unknown);
        let s = Sensor::new(90.0, 5.0, 0.2, SensorModel::PaperSampled);
        let mut scratch = GainScratch::default();
        let pose = GridPose::new(Point2::new(50.0, 50.0), 0.3);
        let g1 = s.visible_unknown(&observed, &pose, &mut scratch);
        let g2 = s.visible_unknown(&observed, &pose, &mut scratch);
        assert_eq!(g1, g2, "scratch reuse must not change the result");
        assert!(
            g1 > 26 && g1 < 59 * 26,
            "distinct cells are fewer than samples: {g1}"
        );
        let mut seen = observed.clone();
        let newly = s.measure(&truth, &mut seen, &pose);
        assert_eq!(g1, newly, "on an open map the prediction is exact");
    }
}
