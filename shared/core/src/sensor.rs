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

    /// Calls `visit(x, y, flat_index)` for the cells of every ray from `pose` on `grid`'s shape; a
    /// ray ends when `visit` says stop.
    #[inline]
    fn cast<F: FnMut(usize, usize, usize) -> RayStep>(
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

    fn cast_sampled<F: FnMut(usize, usize, usize) -> RayStep>(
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
            let (x, y) = if fx >= 0.0 && fx <= max_x && fy >= 0.0 && fy <= max_y {
                (round_half_even_index(fx), round_half_even_index(fy))
            } else {
                (clamp_round(fx, nx), clamp_round(fy, ny))
            };
            if visit(x, y, x * ny + y) == RayStep::Stop {
                return;
            }
        }
    }

    fn cast_exact<F: FnMut(usize, usize, usize) -> RayStep>(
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
            |x, y| visit(x, y, grid.index(x, y)) == RayStep::Continue,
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
        self.cast(truth, pose, |_, _, i| {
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
        let mut view = scratch.begin_view(observed, pose, self.range_vox);
        let mut count = 0;
        self.cast(observed, pose, |x, y, i| {
            let cell = observed.at(i);
            if view.first_visit(x, y, i) && cell == Cell::Unknown {
                count += 1;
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

/// Reusable marks for deduplicating the cells of a view across its rays without clearing them
/// between views: one stamp a cell of the square a view can reach (around the pose, ⌈range⌉ + 2
/// cells each way, cut to the grid), not one a cell of the map, so its size is the sensor's, not
/// the map's: the LDS-01 at 0.05 m (70 voxels) keeps 145² stamps (82 KiB) on any map, where a
/// stamp a map cell was 400 MB on a 10 000² map.
#[derive(Clone, Debug, Default)]
pub struct GainScratch {
    marks: Vec<u32>,
    stamp: u32,
    /// Cells of a view found outside its square (none, by the reach argument in
    /// [`GainScratch::begin_view`]; kept so that the count stays exact if that argument failed).
    spill: Vec<usize>,
}

/// One view's use of a [`GainScratch`]: its square of cells and its stamp.
struct ViewMarks<'a> {
    marks: &'a mut [u32],
    spill: &'a mut Vec<usize>,
    stamp: u32,
    /// The square's lowest cell (grid cells) and its size (cells).
    x0: usize,
    y0: usize,
    width: usize,
    height: usize,
}

impl GainScratch {
    /// Starts a view from `pose` on `grid` by a sensor of `range_vox` voxels. For a finite yaw,
    /// every cell a ray visits lies in the grid within `⌈range⌉ + 2` cells of the pose's cell
    /// clamped to the grid (a yaw that is not a number sends the paper samples to cell (0, 0):
    /// the spill keeps such a count exact): a
    /// paper sample at radius r ≤ ⌊range⌋ + 1 rounds to within r + ½ of the pose, one clamped onto
    /// the border moves no further from the clamped pose (clamping to the grid shortens every
    /// distance), and the exact traversal's cells hold points within the range; the pose's own
    /// cell adds ½.
    fn begin_view(
        &mut self,
        grid: &OccupancyGrid,
        pose: &GridPose,
        range_vox: f64,
    ) -> ViewMarks<'_> {
        let half = (range_vox.max(0.0).ceil() as usize).saturating_add(2);
        let (x0, width) = window(pose.position.x, half, grid.size_x());
        let (y0, height) = window(pose.position.y, half, grid.size_y());
        let len = width * height;
        if self.marks.len() < len || self.stamp == u32::MAX {
            self.marks = vec![0; len.max(self.marks.len())];
            self.stamp = 0;
        }
        self.stamp += 1;
        self.spill.clear();
        ViewMarks {
            marks: &mut self.marks[..len],
            spill: &mut self.spill,
            stamp: self.stamp,
            x0,
            y0,
            width,
            height,
        }
    }
}

/// The cells `[lo, lo + len)` of an axis of `size` cells within `half` of `position`'s cell,
/// `position` clamped to the axis first (NaN counts as 0).
fn window(position: f64, half: usize, size: usize) -> (usize, usize) {
    let last = size.saturating_sub(1);
    let centre = (position.clamp(0.0, last as f64).round() as usize).min(last);
    let lo = centre.saturating_sub(half);
    let hi = centre.saturating_add(half).min(last);
    (lo, hi + 1 - lo)
}

impl ViewMarks<'_> {
    /// Whether cell `(x, y)` (flat `index`) is visited for the first time in this view.
    #[inline]
    fn first_visit(&mut self, x: usize, y: usize, index: usize) -> bool {
        let (lx, ly) = (x.wrapping_sub(self.x0), y.wrapping_sub(self.y0));
        if lx < self.width && ly < self.height {
            let mark = &mut self.marks[lx * self.height + ly];
            let first = *mark != self.stamp;
            *mark = self.stamp;
            first
        } else if self.spill.contains(&index) {
            false
        } else {
            self.spill.push(index);
            true
        }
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

    /// The gain counted with the view's square of marks equals a count of distinct cells in a
    /// set, for both traversals, cameras and lidars, ranges beyond the map, and poses at and past
    /// the borders; and no cell falls outside the square (the spill stays empty), so the reach
    /// argument of `begin_view` holds.
    #[test]
    fn windowed_gain_counts_every_distinct_unknown_cell_once() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut scratch = GainScratch::default();
        let mut checked = 0;
        for (nx, ny) in [(40, 25), (9, 60), (1, 30), (120, 120)] {
            let mut map = OccupancyGrid::new(nx, ny, 0.2, Point2::origin(), Cell::Unknown);
            for i in 0..nx * ny {
                let roll: f64 = rng.gen();
                map.set_at(
                    i,
                    if roll < 0.1 {
                        Cell::Occupied
                    } else if roll < 0.5 {
                        Cell::Free
                    } else {
                        Cell::Unknown
                    },
                );
            }
            for (fov, range_m) in [(90.0, 4.0), (360.0, 3.5), (360.0, 30.0), (60.0, 0.1)] {
                for model in [SensorModel::PaperSampled, SensorModel::ExactTraversal] {
                    let s = Sensor::new(fov, range_m, 0.2, model);
                    for _ in 0..25 {
                        let x = rng.gen_range(-6.0..nx as f64 + 6.0);
                        let y = rng.gen_range(-6.0..ny as f64 + 6.0);
                        let pose = GridPose::new(Point2::new(x, y), rng.gen_range(-4.0..4.0));
                        let mut seen = std::collections::HashSet::new();
                        s.cast(&map, &pose, |_, _, i| {
                            if map.at(i) == Cell::Unknown {
                                seen.insert(i);
                            }
                            if map.at(i) == Cell::Occupied {
                                RayStep::Stop
                            } else {
                                RayStep::Continue
                            }
                        });
                        let counted = s.visible_unknown(&map, &pose, &mut scratch);
                        assert_eq!(
                            counted,
                            seen.len(),
                            "{nx}x{ny} {fov}° {range_m} m {model:?} at {x:.2},{y:.2}"
                        );
                        assert!(
                            scratch.spill.is_empty(),
                            "a cell outside the square at {x:.2},{y:.2}"
                        );
                        checked += usize::from(!seen.is_empty());
                    }
                }
            }
        }
        assert!(
            checked > 300,
            "views with unknown cells in sight: {checked}"
        );
        // A yaw that is not a number puts every paper sample on cell (0, 0), far outside the
        // square of a view from the middle: the spill counts it, once.
        let map = OccupancyGrid::new(120, 120, 0.2, Point2::origin(), Cell::Unknown);
        let s = Sensor::new(90.0, 4.0, 0.2, SensorModel::PaperSampled);
        let pose = GridPose::new(Point2::new(60.0, 60.0), f64::NAN);
        assert_eq!(s.visible_unknown(&map, &pose, &mut scratch), 1);
        assert_eq!(scratch.spill, vec![0], "cell (0, 0), through the spill");
        let lidar = Sensor::new(360.0, 3.5, 0.05, SensorModel::ExactTraversal);
        let big = OccupancyGrid::new(2000, 2000, 0.05, Point2::origin(), Cell::Unknown);
        let pose = GridPose::new(Point2::new(1000.0, 1000.0), 0.0);
        assert!(lidar.visible_unknown(&big, &pose, &mut scratch) > 10_000);
        assert!(
            scratch.marks.len() <= 145 * 145,
            "{} stamps for a 70-voxel lidar",
            scratch.marks.len()
        );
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
