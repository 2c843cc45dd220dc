//! The local map L_t and every encoding of it that a planner or a network reads (docs/original-code.md §4, §8.1).
//! Kept in one place so that the learning crate, the dataset files and the planners can never disagree.
//!
//! * [`LocalMap::crop`]: world-aligned `size × size` window starting at `floor(p − size/2)`, cells
//!   outside the map unknown.
//! * [`pool_priority`]: block pooling with priority occupied > unknown > free (10×10 of 5×5 blocks for the
//!   CVAE condition, 25×25 of 2×2 blocks for the CNN).
//! * [`condition_one_hot`]: the 200-value condition (100 free flags, then 100 occupied flags).
//! * [`gain_mlp_pose`], [`cnn_pose`]: the pose inputs of the gain networks.

use crate::grid::{Cell, GridPose, OccupancyGrid};
use nalgebra::Point2;

/// Version tag of the encodings below; stored in datasets and model cards.
pub const ENCODING_VERSION: &str = "vantage-enc-1 (L_t world-aligned floor crop; pool occ>unk>free; one-hot free|occ; no robot yaw)";

/// The world-aligned local map L_t around the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalMap {
    /// Cell index in the full map of local cell (0, 0) (may be negative near the border).
    pub start: (i64, i64),
    /// The crop as a grid (its origin is placed at the window start in the map frame).
    pub grid: OccupancyGrid,
}

impl LocalMap {
    /// Cuts the `size × size` window of `map` whose start is `floor(p − size/2)` for robot position `p`
    /// (grid coordinates); cells outside `map` are unknown.
    pub fn crop(map: &OccupancyGrid, pose: &GridPose, size: usize) -> Self {
        let half = size as f64 / 2.0;
        let x0 = (pose.position.x - half).floor() as i64;
        let y0 = (pose.position.y - half).floor() as i64;
        let origin =
            map.origin_m() + nalgebra::Vector2::new(x0 as f64, y0 as f64) * map.resolution_m();
        let mut grid = OccupancyGrid::new(
            size,
            size,
            map.resolution_m(),
            Point2::from(origin.coords),
            Cell::Unknown,
        );
        for i in 0..size {
            let x = x0 + i as i64;
            if x < 0 || x >= map.size_x() as i64 {
                continue;
            }
            for j in 0..size {
                if let Some(c) = map.get_checked(x, y0 + j as i64) {
                    grid.set(i, j, c);
                }
            }
        }
        Self {
            start: (x0, y0),
            grid,
        }
    }

    /// Edge length in cells.
    pub fn size(&self) -> usize {
        self.grid.size_x()
    }
}

/// Pools `grid` (square, edge divisible by `block`) into blocks of `block × block` cells; a block is
/// occupied if any cell is, else unknown if any cell is, else free. Row-major (`k = bx · n + by`, bx = x
/// block), values are the cell codes 0 / 1 / 2.
pub fn pool_priority(grid: &OccupancyGrid, block: usize) -> Vec<u8> {
    let nb_x = grid.size_x() / block;
    let nb_y = grid.size_y() / block;
    let mut out = vec![0u8; nb_x * nb_y];
    for bx in 0..nb_x {
        for by in 0..nb_y {
            let mut v = Cell::Free;
            'block: for i in 0..block {
                for j in 0..block {
                    match grid.get(bx * block + i, by * block + j) {
                        Cell::Occupied => {
                            v = Cell::Occupied;
                            break 'block;
                        }
                        Cell::Unknown => v = Cell::Unknown,
                        Cell::Free => {}
                    }
                }
            }
            out[bx * nb_y + by] = v.code();
        }
    }
    out
}

/// The one-hot condition of pooled values: `out[k] = 1` if block `k` is free, `out[n + k] = 1` if it is
/// occupied, unknown blocks are all zero (`2n` values).
pub fn condition_one_hot(pooled: &[u8]) -> Vec<f32> {
    let n = pooled.len();
    let mut out = vec![0.0f32; 2 * n];
    for (k, v) in pooled.iter().enumerate() {
        match v {
            0 => out[k] = 1.0,
            1 => out[n + k] = 1.0,
            _ => {}
        }
    }
    out
}

/// The CVAE / G / imitation condition of a 50×50 L_t: 10×10 priority pooling, one-hot (200 values).
pub fn cvae_condition(local: &LocalMap) -> Vec<f32> {
    let block = local.size() / 10;
    condition_one_hot(&pool_priority(&local.grid, block.max(1)))
}

/// The CNN map input of a 50×50 L_t: 25×25 priority pooling of 2×2 blocks, raw codes 0 / 1 / 2 as f32.
pub fn cnn_map(local: &LocalMap) -> Vec<f32> {
    let block = (local.size() / 25).max(1);
    pool_priority(&local.grid, block)
        .into_iter()
        .map(f32::from)
        .collect()
}

/// The gain MLP's pose input `(r, θ, ψ)` for a robot-relative offset (voxels) and absolute yaw (rad):
/// `r = |(dx, dy)|`, `θ = atan2(dy, dx)`, `ψ = yaw − θ`, minus 2π once if `ψ ≥ 2π` (the authors'
/// `coord_transform`, no other wrapping).
pub fn gain_mlp_pose(dx_vox: f64, dy_vox: f64, yaw_rad: f64) -> [f64; 3] {
    let r = (dx_vox * dx_vox + dy_vox * dy_vox).sqrt();
    let theta = dy_vox.atan2(dx_vox);
    let mut psi = yaw_rad - theta;
    if psi >= std::f64::consts::TAU {
        psi -= std::f64::consts::TAU;
    }
    [r, theta, psi]
}

/// The CNN's pose input `[dx, dy, cos yaw, sin yaw]` (voxels, unnormalised).
pub fn cnn_pose(dx_vox: f64, dy_vox: f64, yaw_rad: f64) -> [f64; 4] {
    [dx_vox, dy_vox, yaw_rad.cos(), yaw_rad.sin()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_is_world_aligned_and_pads_with_unknown() {
        let mut map = OccupancyGrid::new(30, 30, 0.2, Point2::origin(), Cell::Free);
        map.set(0, 0, Cell::Occupied);
        let l = LocalMap::crop(&map, &GridPose::new(Point2::new(3.0, 4.0), 1.0), 10);
        assert_eq!(l.start, (-2, -1));
        assert_eq!(l.grid.get(2, 1), Cell::Occupied);
        assert_eq!(l.grid.get(1, 5), Cell::Unknown);
        assert_eq!(l.grid.get(9, 9), Cell::Free);
    }

    #[test]
    fn pooling_priority_is_occupied_then_unknown_then_free() {
        let mut g = OccupancyGrid::new(4, 4, 1.0, Point2::origin(), Cell::Free);
        g.set(0, 0, Cell::Unknown);
        g.set(0, 2, Cell::Unknown);
        g.set(1, 3, Cell::Occupied);
        g.set(3, 3, Cell::Unknown);
        assert_eq!(pool_priority(&g, 2), vec![2, 1, 0, 2]);
        assert_eq!(
            condition_one_hot(&[2, 1, 0, 2]),
            vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn coord_transform_wraps_once_from_above() {
        let [r, t, p] = gain_mlp_pose(0.0, 5.0, 1.0);
        assert_eq!(r, 5.0);
        assert!((t - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((p - (1.0 - std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
        let [_, _, p] = gain_mlp_pose(1.0, -1.0, 6.0);
        assert!((p - (6.0 + std::f64::consts::FRAC_PI_4 - std::f64::consts::TAU)).abs() < 1e-12);
    }
}
