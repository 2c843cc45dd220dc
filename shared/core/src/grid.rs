//! Occupancy grids: free / occupied / unknown cells with a metric origin and resolution.
//!
//! Cells are indexed `(x, y)` with `x` the first index, exactly as the authors' `map[x, y]`; storage is
//! x-major (`index = x * size_y + y`). Inside the core, positions are *grid coordinates* in voxels: the
//! centre of cell `(i, j)` is at grid coordinate `(i, j)` and a point belongs to the cell given by
//! rounding (half to even, like `numpy.round`). At every interface positions are metres in the map frame;
//! [`OccupancyGrid::grid_from_map`] and [`OccupancyGrid::map_from_grid`] convert between the two.

use nalgebra::{Isometry2, Point2, Vector2};
use serde::{Deserialize, Serialize};

/// State of one cell, with the authors' numeric codes (0 free, 1 occupied, 2 unknown).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum Cell {
    /// Known traversable space.
    Free = 0,
    /// Known obstacle.
    Occupied = 1,
    /// Not observed yet.
    Unknown = 2,
}

impl Cell {
    /// The authors' numeric code of this cell (0 free, 1 occupied, 2 unknown).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// This cell as an occupancy value (`nav_msgs/OccupancyGrid`, Vantage's wire map): 0 free,
    /// 100 occupied, −1 unknown.
    pub fn occupancy(self) -> i8 {
        match self {
            Cell::Free => 0,
            Cell::Occupied => 100,
            Cell::Unknown => -1,
        }
    }

    /// The cell of an occupancy value: negative unknown, at least [`OCCUPIED_FROM`] occupied,
    /// anything else free.
    pub fn from_occupancy(v: i8) -> Self {
        if v < 0 {
            Cell::Unknown
        } else if v >= OCCUPIED_FROM {
            Cell::Occupied
        } else {
            Cell::Free
        }
    }
}

/// Occupancy values at or above this are occupied (map_server's 0.65 threshold, in percent).
pub const OCCUPIED_FROM: i8 = 65;

/// Counts of each cell state in a grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellCounts {
    /// Number of free cells.
    pub free: usize,
    /// Number of occupied cells.
    pub occupied: usize,
    /// Number of unknown cells.
    pub unknown: usize,
}

/// A rectangle of grid cells: columns `x0 .. x0 + w`, rows `y0 .. y0 + h` (cell indices).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellRect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Number of columns.
    pub w: usize,
    /// Number of rows.
    pub h: usize,
}

impl CellRect {
    /// Every cell of a `nx × ny` grid.
    pub fn whole(nx: usize, ny: usize) -> Self {
        Self {
            x0: 0,
            y0: 0,
            w: nx,
            h: ny,
        }
    }

    /// Whether cell `(x, y)` lies in the rectangle.
    pub fn holds(&self, x: usize, y: usize) -> bool {
        x >= self.x0 && x - self.x0 < self.w && y >= self.y0 && y - self.y0 < self.h
    }

    /// The rectangle with its first column and row rounded down to even indices (its far edges
    /// kept): a crop from there shifts coordinates by even numbers, so rounding half to even is
    /// the same in the crop as in the map.
    pub fn with_even_origin(&self) -> Self {
        let (ex, ey) = (self.x0 % 2, self.y0 % 2);
        Self {
            x0: self.x0 - ex,
            y0: self.y0 - ey,
            w: self.w + ex,
            h: self.h + ey,
        }
    }

    /// Whether `other` lies inside this rectangle.
    pub fn holds_rect(&self, other: &CellRect) -> bool {
        other.x0 >= self.x0
            && other.y0 >= self.y0
            && other.x0 + other.w <= self.x0 + self.w
            && other.y0 + other.h <= self.y0 + self.h
    }

    /// The rectangle grown by `margin` cells on every side, clipped to a `nx × ny` grid.
    pub fn grown(&self, margin: usize, nx: usize, ny: usize) -> Self {
        let x0 = self.x0.saturating_sub(margin);
        let y0 = self.y0.saturating_sub(margin);
        let x1 = (self.x0.saturating_add(self.w).saturating_add(margin)).min(nx);
        let y1 = (self.y0.saturating_add(self.h).saturating_add(margin)).min(ny);
        Self {
            x0,
            y0,
            w: x1.saturating_sub(x0),
            h: y1.saturating_sub(y0),
        }
    }

    /// The smallest rectangle holding this one and cell `(x, y)`.
    pub fn with_cell(&self, x: usize, y: usize) -> Self {
        let x0 = self.x0.min(x);
        let y0 = self.y0.min(y);
        let x1 = (self.x0 + self.w).max(x + 1);
        let y1 = (self.y0 + self.h).max(y + 1);
        Self {
            x0,
            y0,
            w: x1 - x0,
            h: y1 - y0,
        }
    }
}

/// A 2-D occupancy grid with a metric placement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGrid {
    size_x: usize,
    size_y: usize,
    resolution_m: f64,
    /// Map-frame position (m) of the outer corner of cell (0, 0) (ROS map_server `origin`, yaw 0).
    origin_m: Point2<f64>,
    cells: Vec<Cell>,
}

impl OccupancyGrid {
    /// A grid of `size_x × size_y` cells, all set to `fill`, with the given resolution (m/cell) and the
    /// map-frame position of the corner of cell (0, 0) (m).
    pub fn new(
        size_x: usize,
        size_y: usize,
        resolution_m: f64,
        origin_m: Point2<f64>,
        fill: Cell,
    ) -> Self {
        Self {
            size_x,
            size_y,
            resolution_m,
            origin_m,
            cells: vec![fill; size_x * size_y],
        }
    }

    /// Number of cells along x (the first index).
    pub fn size_x(&self) -> usize {
        self.size_x
    }

    /// Number of cells along y (the second index).
    pub fn size_y(&self) -> usize {
        self.size_y
    }

    /// Cell edge length in metres.
    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    /// Map-frame position (m) of the outer corner of cell (0, 0).
    pub fn origin_m(&self) -> Point2<f64> {
        self.origin_m
    }

    /// The cells as occupancy values ([`Cell::occupancy`]), row-major from cell (0, 0) as
    /// `nav_msgs/OccupancyGrid` and Vantage's wire map have them (`index = y * size_x + x`).
    pub fn occupancy_row_major(&self) -> Vec<i8> {
        let (w, h) = (self.size_x, self.size_y);
        let mut data = vec![Cell::Unknown.occupancy(); w * h];
        for x in 0..w {
            for y in 0..h {
                data[y * w + x] = self.cells[self.index(x, y)].occupancy();
            }
        }
        data
    }

    /// A grid of row-major occupancy values ([`Cell::from_occupancy`]); `None` if `data` does not
    /// hold `size_x × size_y` values.
    pub fn from_occupancy_row_major(
        size_x: usize,
        size_y: usize,
        resolution_m: f64,
        origin_m: Point2<f64>,
        data: &[i8],
    ) -> Option<Self> {
        if size_x.checked_mul(size_y) != Some(data.len()) {
            return None;
        }
        let mut g = Self::new(size_x, size_y, resolution_m, origin_m, Cell::Unknown);
        for y in 0..size_y {
            for x in 0..size_x {
                g.set(x, y, Cell::from_occupancy(data[y * size_x + x]));
            }
        }
        Some(g)
    }

    /// All cells, x-major (`index = x * size_y + y`).
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// Flat index of cell `(x, y)`; the caller guarantees it is inside.
    #[inline]
    pub fn index(&self, x: usize, y: usize) -> usize {
        x * self.size_y + y
    }

    /// Whether the signed cell index `(x, y)` lies inside the grid.
    #[inline]
    pub fn contains(&self, x: i64, y: i64) -> bool {
        x >= 0 && y >= 0 && (x as usize) < self.size_x && (y as usize) < self.size_y
    }

    /// The cell at `(x, y)`; panics if outside (internal use with checked indices).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Cell {
        self.cells[x * self.size_y + y]
    }

    /// The cell at signed `(x, y)`, or `None` outside the grid.
    #[inline]
    pub fn get_checked(&self, x: i64, y: i64) -> Option<Cell> {
        self.contains(x, y)
            .then(|| self.cells[x as usize * self.size_y + y as usize])
    }

    /// Sets the cell at `(x, y)` (inside the grid).
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, cell: Cell) {
        let i = x * self.size_y + y;
        self.cells[i] = cell;
    }

    /// The cell at a flat index.
    #[inline]
    pub fn at(&self, index: usize) -> Cell {
        self.cells[index]
    }

    /// Sets the cell at a flat index.
    #[inline]
    pub fn set_at(&mut self, index: usize, cell: Cell) {
        self.cells[index] = cell;
    }

    /// Counts of free, occupied and unknown cells.
    pub fn counts(&self) -> CellCounts {
        let mut c = CellCounts::default();
        for cell in &self.cells {
            match cell {
                Cell::Free => c.free += 1,
                Cell::Occupied => c.occupied += 1,
                Cell::Unknown => c.unknown += 1,
            }
        }
        c
    }

    /// The same area at `factor` times finer cells (each cell copied into `factor × factor`), same
    /// origin; `factor` 0 or 1 gives a copy. For benchmarks and tests of fine maps: the caller
    /// bounds the size (`size × factor` cells a side).
    pub fn refined(&self, factor: usize) -> Self {
        let f = factor.max(1);
        let mut out = Self::new(
            self.size_x * f,
            self.size_y * f,
            self.resolution_m / f as f64,
            self.origin_m,
            Cell::Unknown,
        );
        for y in 0..out.size_y {
            for x in 0..out.size_x {
                out.set(x, y, self.get(x / f, y / f));
            }
        }
        out
    }

    /// The same area at `factor` times coarser cells (planning resolution): coarse cell `(i, j)`
    /// covers fine cells `factor·i … factor·i + factor − 1` on each axis and is conservative:
    /// occupied if any of them is, else unknown if any is (ground beyond the fine grid's edge,
    /// which the last row and column may cover, counts as unknown), else free. Same origin;
    /// `factor` 0 or 1 gives a copy.
    pub fn coarsened(&self, factor: usize) -> Self {
        if factor <= 1 {
            return self.clone();
        }
        let (cx, cy) = (self.size_x.div_ceil(factor), self.size_y.div_ceil(factor));
        let mut out = Self::new(
            cx,
            cy,
            self.resolution_m * factor as f64,
            self.origin_m,
            Cell::Free,
        );
        // Coarse cells that reach past the fine grid's edge start unknown.
        if !self.size_x.is_multiple_of(factor) {
            for y in 0..cy {
                out.cells[(cx - 1) * cy + y] = Cell::Unknown;
            }
        }
        if !self.size_y.is_multiple_of(factor) {
            for x in 0..cx {
                out.cells[x * cy + cy - 1] = Cell::Unknown;
            }
        }
        for x in 0..self.size_x {
            for y in 0..self.size_y {
                let c = self.cells[x * self.size_y + y];
                let i = (x / factor) * cy + y / factor;
                let merged = match (out.cells[i], c) {
                    (Cell::Occupied, _) | (_, Cell::Occupied) => Cell::Occupied,
                    (Cell::Unknown, _) | (_, Cell::Unknown) => Cell::Unknown,
                    _ => Cell::Free,
                };
                out.cells[i] = merged;
            }
        }
        out
    }

    /// The smallest rectangle of cells holding every known (free or occupied) cell; `None` when
    /// every cell is unknown. One read of each cell, a whole column at a time.
    pub fn known_bounds(&self) -> Option<CellRect> {
        let ny = self.size_y;
        let known = |c: &Cell| *c != Cell::Unknown;
        let column = |x: usize| &self.cells[x * ny..(x + 1) * ny];
        // Whole chunks without an early exit inside: the compiler's vector loop, on a map that is
        // mostly unknown.
        let any_known = |x: usize| {
            column(x)
                .chunks(256)
                .any(|ch| ch.iter().fold(false, |a, c| a | known(c)))
        };
        let x0 = (0..self.size_x).find(|&x| any_known(x))?;
        let x1 = (x0..self.size_x).rev().find(|&x| any_known(x))?;
        let (mut y0, mut y1) = (ny, 0);
        for x in x0..=x1 {
            let col = column(x);
            // Only the cells outside the rows found so far can widen them.
            if let Some(y) = col[..y0].iter().position(known) {
                y0 = y;
            }
            let from = (y1 + 1).max(y0);
            if from < ny {
                if let Some(y) = col[from..].iter().rposition(known) {
                    y1 = from + y;
                }
            }
            y1 = y1.max(y0);
        }
        Some(CellRect {
            x0,
            y0,
            w: x1 - x0 + 1,
            h: y1 - y0 + 1,
        })
    }

    /// The cells of `rect` (clipped to the grid) as a grid of their own, placed where they lie in
    /// the map frame: cell (x, y) of the result is cell (x0 + x, y0 + y) of this one. A rectangle
    /// wholly outside the grid gives a 0 × 0 grid (whose cells nothing can look up).
    pub fn cropped(&self, rect: CellRect) -> Self {
        let x0 = rect.x0.min(self.size_x);
        let y0 = rect.y0.min(self.size_y);
        let w = rect.w.min(self.size_x - x0);
        let h = rect.h.min(self.size_y - y0);
        let origin = self.origin_m + Vector2::new(x0 as f64, y0 as f64) * self.resolution_m;
        let mut cells = Vec::with_capacity(w * h);
        for x in x0..x0 + w {
            let start = x * self.size_y + y0;
            cells.extend_from_slice(&self.cells[start..start + h]);
        }
        Self {
            size_x: w,
            size_y: h,
            resolution_m: self.resolution_m,
            origin_m: origin,
            cells,
        }
    }

    /// A grid of the same shape and placement with every cell set to `fill`.
    pub fn like(&self, fill: Cell) -> Self {
        Self::new(
            self.size_x,
            self.size_y,
            self.resolution_m,
            self.origin_m,
            fill,
        )
    }

    /// Grid coordinate (voxels; cell centres at integers) of a map-frame point (m).
    pub fn grid_from_map(&self, p_map_m: Point2<f64>) -> Point2<f64> {
        let v = (p_map_m - self.origin_m) / self.resolution_m;
        Point2::new(v.x - 0.5, v.y - 0.5)
    }

    /// Map-frame point (m) of a grid coordinate (voxels; cell centres at integers).
    pub fn map_from_grid(&self, p_grid: Point2<f64>) -> Point2<f64> {
        self.origin_m + Vector2::new(p_grid.x + 0.5, p_grid.y + 0.5) * self.resolution_m
    }

    /// Cell containing a grid coordinate: round half to even (like `numpy.round`), clamped to the grid.
    #[inline]
    pub fn clamp_cell(&self, gx: f64, gy: f64) -> (usize, usize) {
        (clamp_round(gx, self.size_x), clamp_round(gy, self.size_y))
    }

    /// Pose in grid coordinates of a map-frame pose (m, rad).
    pub fn grid_pose_from_map(&self, map_from_robot: &Isometry2<f64>) -> GridPose {
        let t = map_from_robot.translation.vector;
        GridPose::new(
            self.grid_from_map(Point2::new(t.x, t.y)),
            map_from_robot
                .rotation
                .angle()
                .rem_euclid(std::f64::consts::TAU),
        )
    }

    /// Map-frame pose (m, rad) of a pose in grid coordinates.
    pub fn map_pose_from_grid(&self, pose: &GridPose) -> Isometry2<f64> {
        let p = self.map_from_grid(pose.position);
        Isometry2::new(Vector2::new(p.x, p.y), pose.yaw_rad)
    }
}

/// Rounds half to even, like `numpy.round`. Exact for |v| < 2⁵¹ (adding and removing 1.5 · 2⁵² leaves
/// the rounding to the FPU's default round-half-even mode); much faster than `f64::round_ties_even`,
/// which is a library call on baseline x86-64. Larger magnitudes are returned by `round_ties_even`.
#[inline]
pub fn round_half_even(v: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    if v.abs() < 2_251_799_813_685_248.0 {
        (v + MAGIC) - MAGIC
    } else {
        v.round_ties_even()
    }
}

/// Round half to even of a value known to lie in `[0, 2³¹)`, straight to an index: after adding
/// 1.5 · 2⁵² the rounded integer sits in the low mantissa bits.
#[inline]
pub fn round_half_even_index(v: f64) -> usize {
    debug_assert!((0.0..2_147_483_648.0).contains(&v));
    ((v + 6_755_399_441_055_744.0).to_bits() as u32) as usize
}

/// Rounds half to even and clamps into `[0, size - 1]` (the authors' `bound_query_voxels`).
#[inline]
pub fn clamp_round(v: f64, size: usize) -> usize {
    let r = round_half_even(v);
    if r <= 0.0 || r.is_nan() {
        0
    } else if r >= (size - 1) as f64 {
        size - 1
    } else {
        r as usize
    }
}

/// A robot pose in grid coordinates: position in voxels (cell centres at integers), yaw in radians in the
/// map frame (0 along +x). Used only inside the core; interfaces take [`Isometry2`] in metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridPose {
    /// Position in grid coordinates (voxels).
    pub position: Point2<f64>,
    /// Heading in radians, map frame, 0 along +x.
    pub yaw_rad: f64,
}

impl GridPose {
    /// A pose at `position` (voxels) with heading `yaw_rad`.
    pub fn new(position: Point2<f64>, yaw_rad: f64) -> Self {
        Self { position, yaw_rad }
    }

    /// The cell the pose lies in (round half to even, clamped), as the authors' code finds it.
    pub fn cell(&self, grid: &OccupancyGrid) -> (usize, usize) {
        grid.clamp_cell(self.position.x, self.position.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_bounds_hold_every_known_cell_and_a_crop_keeps_cells_and_placement() {
        let mut g = OccupancyGrid::new(9, 7, 0.05, Point2::new(1.0, -2.0), Cell::Unknown);
        assert_eq!(g.known_bounds(), None);
        g.set(3, 4, Cell::Free);
        assert_eq!(
            g.known_bounds(),
            Some(CellRect {
                x0: 3,
                y0: 4,
                w: 1,
                h: 1
            })
        );
        g.set(5, 1, Cell::Occupied);
        g.set(4, 6, Cell::Free);
        g.set(6, 2, Cell::Free);
        let b = g.known_bounds().expect("known cells");
        assert_eq!(
            b,
            CellRect {
                x0: 3,
                y0: 1,
                w: 4,
                h: 6
            }
        );
        let c = g.cropped(b);
        assert_eq!((c.size_x(), c.size_y()), (4, 6));
        // Every known cell is inside the box.
        assert_eq!(
            (c.counts().free, c.counts().occupied),
            (g.counts().free, g.counts().occupied)
        );
        for x in 0..4 {
            for y in 0..6 {
                assert_eq!(c.get(x, y), g.get(x + 3, y + 1));
            }
        }
        // The same map-frame point is in the same cell of both.
        let p = g.map_from_grid(Point2::new(5.0, 2.0));
        assert!((c.grid_from_map(p) - Point2::new(2.0, 1.0)).norm() < 1e-12);
        // Grown and clipped; a crop past the edge is clipped too.
        let grown = b.grown(2, 9, 7);
        assert_eq!(
            grown,
            CellRect {
                x0: 1,
                y0: 0,
                w: 8,
                h: 7
            }
        );
        assert_eq!(
            b.with_cell(0, 0),
            CellRect {
                x0: 0,
                y0: 0,
                w: 7,
                h: 7
            }
        );
        let edge = g.cropped(CellRect {
            x0: 7,
            y0: 5,
            w: 10,
            h: 10,
        });
        assert_eq!((edge.size_x(), edge.size_y()), (2, 2));
        let past = g.cropped(CellRect {
            x0: 20,
            y0: 20,
            w: 3,
            h: 3,
        });
        assert_eq!((past.size_x(), past.size_y()), (0, 0));
    }

    #[test]
    fn a_coarser_grid_keeps_every_obstacle_and_unknown_wins_over_free() {
        // 5 × 3 fine cells of 0.05 m → 3 × 2 coarse cells of 0.1 m (last column and row partial).
        let mut g = OccupancyGrid::new(5, 3, 0.05, Point2::new(1.0, -2.0), Cell::Free);
        g.set(1, 1, Cell::Occupied); // coarse (0, 0)
        g.set(2, 0, Cell::Unknown); // coarse (1, 0)
        g.set(3, 1, Cell::Occupied); // coarse (1, 0): occupied wins over unknown
        g.set(4, 2, Cell::Unknown); // coarse (2, 1), a partial cell
        g.set(0, 2, Cell::Occupied); // coarse (0, 1): a one-cell gap in a wall stays closed
        let c = g.coarsened(2);
        assert_eq!((c.size_x(), c.size_y(), c.resolution_m()), (3, 2, 0.1));
        assert_eq!(c.origin_m(), g.origin_m());
        use Cell::{Free as F, Occupied as O, Unknown as U};
        let cells: Vec<Cell> = [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
            .iter()
            .map(|&(x, y)| c.get(x, y))
            .collect();
        // The last column and row reach past the edge: unknown unless occupied.
        assert_eq!(cells, [O, O, U, O, U, U]);
        // A whole block of free cells is free.
        let mut even = OccupancyGrid::new(4, 4, 0.05, Point2::origin(), Cell::Free);
        even.set(3, 3, Cell::Unknown);
        let c2 = even.coarsened(2);
        assert_eq!(
            [c2.get(0, 0), c2.get(1, 0), c2.get(0, 1), c2.get(1, 1)],
            [F, F, F, U]
        );
        // A coarse cell's centre covers the same metres as the fine cells it merges.
        let fine = g.map_from_grid(Point2::new(0.5, 0.5));
        let coarse = c.map_from_grid(Point2::new(0.0, 0.0));
        assert!((fine - coarse).norm() < 1e-12, "{fine} vs {coarse}");
        assert_eq!(g.coarsened(1), g);
        // Refining copies each cell into factor × factor, and coarsening it back gives the grid.
        let r = g.refined(3);
        assert_eq!(
            (r.size_x(), r.size_y(), r.origin_m()),
            (15, 9, g.origin_m())
        );
        assert!((r.resolution_m() - 0.05 / 3.0).abs() < 1e-15);
        assert_eq!((r.get(3, 3), r.get(5, 5), r.get(2, 2)), (O, O, F));
        assert_eq!(r.coarsened(3), g);
        assert_eq!(g.refined(0), g);
    }

    #[test]
    fn metric_and_grid_coordinates_round_trip() {
        let g = OccupancyGrid::new(10, 20, 0.2, Point2::new(-1.0, 2.0), Cell::Unknown);
        let p = Point2::new(0.3, 3.1);
        let back = g.map_from_grid(g.grid_from_map(p));
        assert!((back - p).norm() < 1e-12);
        // Corner of cell (0, 0) is half a cell before its centre.
        assert_eq!(
            g.grid_from_map(Point2::new(-1.0, 2.0)),
            Point2::new(-0.5, -0.5)
        );
    }

    #[test]
    fn rounding_is_half_to_even_and_clamped() {
        assert_eq!(clamp_round(2.5, 10), 2);
        assert_eq!(clamp_round(3.5, 10), 4);
        assert_eq!(clamp_round(-3.0, 10), 0);
        assert_eq!(clamp_round(42.0, 10), 9);
        assert_eq!(clamp_round(f64::NAN, 10), 0);
    }

    #[test]
    fn fast_rounding_equals_round_ties_even() {
        let mut x = -1000.0f64;
        while x < 1000.0 {
            for v in [
                x,
                x + 0.5,
                x + 0.499_999_999_999,
                x + 0.500_000_000_001,
                -x - 0.5,
            ] {
                assert_eq!(round_half_even(v), v.round_ties_even(), "{v}");
            }
            x += 0.73;
        }
        assert_eq!(round_half_even(2.5), 2.0);
        assert_eq!(round_half_even(-2.5), -2.0);
        assert_eq!(round_half_even(1e300), 1e300);
        for v in [0.0, 0.5, 1.5, 2.5, 248.5, 249.49, 17.500_000_1] {
            assert_eq!(
                round_half_even_index(v),
                v.round_ties_even() as usize,
                "{v}"
            );
        }
    }

    #[test]
    fn counts_and_indexing_follow_x_major_layout() {
        let mut g = OccupancyGrid::new(3, 4, 1.0, Point2::origin(), Cell::Unknown);
        g.set(2, 1, Cell::Occupied);
        g.set(0, 3, Cell::Free);
        assert_eq!(g.index(2, 1), 9);
        assert_eq!(g.at(9), Cell::Occupied);
        assert_eq!(g.get_checked(-1, 0), None);
        assert_eq!(
            g.counts(),
            CellCounts {
                free: 1,
                occupied: 1,
                unknown: 10
            }
        );
    }

    #[test]
    fn pose_conversion_keeps_yaw_in_zero_two_pi() {
        let g = OccupancyGrid::new(10, 10, 0.5, Point2::origin(), Cell::Free);
        let iso = Isometry2::new(Vector2::new(1.25, 2.25), -0.5);
        let gp = g.grid_pose_from_map(&iso);
        assert!((gp.position - Point2::new(2.0, 4.0)).norm() < 1e-12);
        assert!((gp.yaw_rad - (std::f64::consts::TAU - 0.5)).abs() < 1e-12);
    }
}
