//! The robot's body: a disc of the profile's radius, the configuration space it makes of a map, and
//! the exact test of a disc sweeping along a straight move.
//!
//! A robot with a body cannot go wherever its centre could: its disc must stay clear of walls and,
//! while planning, of unknown space. [`free_space`] turns a map into the grid of cells the centre may
//! be in — a cell is free only when the disc, centred *anywhere* in the cell's square, overlaps
//! known-free cells only — so every check the planners already make (straight segments, Dijkstra,
//! sample positions) runs unchanged on that grid and stays conservative for continuous positions.
//! [`disc_sweep_clear`] is the simulator's collision rule: the disc swept along the segment
//! overlaps no blocked cell (touching is not overlapping).
//!
//! Radius 0, the paper's point robot, leaves every map as it is (no copy), so golden values stay
//! exact. Units: radii in voxels of the grid at hand (`metres / resolution`), positions in grid
//! coordinates (cell centres at integers, see [`crate::grid`]).

use crate::grid::{Cell, OccupancyGrid};
use crate::motion::RobotProfile;
use nalgebra::{Point2, Vector2};
use std::borrow::Cow;

/// Below this (voxels) a distance counts as equal to the radius: touching, not overlapping.
pub(crate) const TOUCH_TOLERANCE_VOX: f64 = 1e-9;

/// A swept disc wider than this (voxels) is refused outright (never clear): no robot profile comes
/// near it, and the test's cost grows with the square of the radius.
const MAX_SWEEP_RADIUS_VOX: f64 = 1e4;

/// The planning inflation of `profile` on a grid of `resolution_m` metres per cell: (radius +
/// safety margin) in voxels.
pub fn planning_radius_vox(profile: &RobotProfile, resolution_m: f64) -> f64 {
    profile.inflation_m() / resolution_m
}

/// The body radius of `profile` in voxels of a `resolution_m` grid (no margin): what collides.
pub fn body_radius_vox(profile: &RobotProfile, resolution_m: f64) -> f64 {
    profile.radius_m / resolution_m
}

/// Distance (voxels) between the squares of two cells `dx` columns and `dy` rows apart: 0 for the
/// same, an edge-sharing or a corner-sharing cell.
pub(crate) fn square_gap(dx: i64, dy: i64) -> f64 {
    let gx = (dx.abs() - 1).max(0) as f64;
    let gy = (dy.abs() - 1).max(0) as f64;
    gx.hypot(gy)
}

/// The disc's reach in cells for a grid of `nx` × `ny`: `ceil(radius_vox)`, never more than the
/// grid's larger side plus one (past that every answer is the same).
pub(crate) fn reach_cells(radius_vox: f64, nx: usize, ny: usize) -> i64 {
    let cap = nx.max(ny) as f64 + 1.0;
    radius_vox.ceil().clamp(0.0, cap) as i64
}

/// [`grow`]'s test per row offset `dy` in `-reach..=reach`: "a set cell `k` columns away touches"
/// holds for `k = 0 ..= k_max[dy]` (−1: for no `k`; the gap between the squares grows with `k`).
fn touch_table(radius_vox: f64, reach: i64) -> Vec<i64> {
    (-reach..=reach)
        .map(|dy| {
            (0..=reach)
                .take_while(|&k| {
                    k == 0 && dy == 0 || square_gap(k, dy) < radius_vox - TOUCH_TOLERANCE_VOX
                })
                .last()
                .unwrap_or(-1)
        })
        .collect()
}

/// The cells one set cell sets when a mask is [`grow`]n by `radius_vox` (finite, > 0), as offsets
/// `(dx, dy)` from it (itself included): what a [`crate::global::GlobalPlanner`] adds or takes
/// away where one cell of the mask changes.
pub(crate) fn grow_offsets(radius_vox: f64) -> Vec<(i64, i64)> {
    let reach = radius_vox.ceil().max(0.0) as i64;
    (-reach..=reach)
        .zip(touch_table(radius_vox, reach))
        .flat_map(|(dy, k)| (-k..=k).map(move |dx| (dx, dy)))
        .collect()
}

/// `mask` grown by a disc of `radius_vox` (finite, > 0): a cell is set when some set cell's square
/// lies closer than `radius_vox` to its square (or is the cell itself). With `outside_set`, the
/// cells beyond the grid's edge count as set. Grid layout as [`OccupancyGrid::index`]
/// (`x * ny + y`). A gap within 1e-9 voxel of the radius counts as touching (not set). Cost: two
/// passes along x plus `2·ceil(r) + 1` reads a cell.
pub(crate) fn grow(
    mask: &[bool],
    nx: usize,
    ny: usize,
    radius_vox: f64,
    outside_set: bool,
) -> Vec<bool> {
    let reach = reach_cells(radius_vox, nx, ny);
    let far = reach + 1;
    // Per cell: columns (x) to the nearest set cell in the same row (y), capped at `far`. Both
    // passes walk x outermost so that the inner loop over y is contiguous.
    // u32: half the memory of i64 (fresh pages are much of the cost on a big map); `far` is at
    // most the grid's side plus two.
    let far32 = far as u32;
    let mut along_x = vec![far32; nx * ny];
    let mut last: Vec<i64> = vec![if outside_set { -1 } else { i64::MIN / 2 }; ny];
    for x in 0..nx {
        let row = x * ny;
        for y in 0..ny {
            if mask[row + y] {
                last[y] = x as i64;
            }
            along_x[row + y] = (x as i64).saturating_sub(last[y]).min(far) as u32;
        }
    }
    let mut next: Vec<i64> = vec![if outside_set { nx as i64 } else { i64::MAX / 2 }; ny];
    for x in (0..nx).rev() {
        let row = x * ny;
        for y in 0..ny {
            if mask[row + y] {
                next[y] = x as i64;
            }
            let d = next[y].saturating_sub(x as i64).min(far) as u32;
            along_x[row + y] = along_x[row + y].min(d);
        }
    }
    // The test per row offset dy, "a set cell k columns away touches": the gap between the squares
    // grows with k, so it holds for k = 0 ..= k_max[dy] (−1: for no k). A table, not a square root
    // per read.
    let k_max = touch_table(radius_vox, reach);
    let mut out = vec![false; nx * ny];
    for x in 0..nx {
        let col = &along_x[x * ny..(x + 1) * ny];
        for y in 0..ny {
            out[x * ny + y] = (-reach..=reach).zip(&k_max).any(|(dy, &k_max)| {
                let row = y as i64 + dy;
                let k = if row < 0 || row >= ny as i64 {
                    if !outside_set {
                        return false;
                    }
                    0
                } else {
                    i64::from(col[row as usize])
                };
                k <= k_max
            });
        }
    }
    out
}

/// The configuration space of `map` for a disc of `radius_vox`: a cell is [`Cell::Free`] when the
/// disc centred anywhere in it overlaps only free cells of `map` and stays inside the grid;
/// [`Cell::Occupied`] when it may overlap an occupied cell; [`Cell::Unknown`] when it may overlap
/// only unknown cells or the outside. Being right for every point of a cell costs up to half a
/// cell diagonal (0.71 cell) of clearance on top of the radius: a straight gap must be at least
/// `2·radius + 1` whole cells wide (the disc's diameter plus one cell) for the centre to pass.
///
/// The cell of `robot` (grid coordinates), where the robot stands, is free whatever the map says —
/// the robot is there, so it can leave (planners still check every other cell of a move). Radius 0
/// returns `map` itself; a radius that is not a number blocks every cell but the robot's.
pub fn free_space(
    map: &OccupancyGrid,
    radius_vox: f64,
    robot: Option<Point2<f64>>,
) -> Cow<'_, OccupancyGrid> {
    // A radius within the touch tolerance is a point (as in [`disc_sweep_clear`]).
    if radius_vox <= TOUCH_TOLERANCE_VOX {
        return Cow::Borrowed(map);
    }
    let (nx, ny) = (map.size_x(), map.size_y());
    let mut out = map.like(Cell::Unknown);
    if radius_vox.is_finite() {
        let not_free: Vec<bool> = map.cells().iter().map(|c| *c != Cell::Free).collect();
        let occupied: Vec<bool> = map.cells().iter().map(|c| *c == Cell::Occupied).collect();
        let blocked = grow(&not_free, nx, ny, radius_vox, true);
        let hits_wall = grow(&occupied, nx, ny, radius_vox, false);
        for x in 0..nx {
            for y in 0..ny {
                let i = x * ny + y;
                if hits_wall[i] {
                    out.set(x, y, Cell::Occupied);
                } else if !blocked[i] {
                    out.set(x, y, Cell::Free);
                }
            }
        }
    }
    if let Some(p) = robot {
        set_free_at(&mut out, p);
    }
    Cow::Owned(out)
}

/// [`free_space`] computed only within `half_extent_vox` (+ 1) cells of `robot` (every other cell
/// unknown): what a local planning step's candidates need, at the cost of the window instead of
/// the map. Inside the window the cells are exactly [`free_space`]'s; outside it a planner sees
/// unknown, so a move that leaves the window (an RH-NBVP branch kept from an earlier step, a learned
/// sampler's offset past the local map) is refused — conservative, never unsafe.
pub fn local_free_space(
    map: &OccupancyGrid,
    radius_vox: f64,
    robot: Point2<f64>,
    half_extent_vox: i64,
) -> Cow<'_, OccupancyGrid> {
    if radius_vox <= TOUCH_TOLERANCE_VOX {
        return Cow::Borrowed(map);
    }
    let (nx, ny) = (map.size_x() as i64, map.size_y() as i64);
    let reach = reach_cells(radius_vox, map.size_x(), map.size_y());
    let mut out = map.like(Cell::Unknown);
    let far = (nx.max(ny) + half_extent_vox.max(0)) as f64 + 2.0;
    if !(robot.x.abs() < far && robot.y.abs() < far && radius_vox.is_finite()) {
        // Not a number, or so far outside the map that no window cell is in it.
        set_free_at(&mut out, robot);
        return Cow::Owned(out);
    }
    // The window is one cell wider than asked: every cell a move from the robot's position (any
    // rounding of it) to an offset within `half_extent_vox` can touch.
    let h = half_extent_vox.max(0).min(nx.max(ny)) + 1;
    let (rx, ry) = (robot.x.round() as i64, robot.y.round() as i64);
    // The window and the margin its cells' discs can reach.
    let win = |c: i64, n: i64| ((c - h).max(0), (c + h).min(n - 1));
    let (wx, wy) = (win(rx, nx), win(ry, ny));
    if wx.0 > wx.1 || wy.0 > wy.1 {
        return Cow::Owned(out);
    }
    let crop = |w: (i64, i64), n: i64| ((w.0 - reach - 1).max(0), (w.1 + reach + 1).min(n - 1));
    let (cx, cy) = (crop(wx, nx), crop(wy, ny));
    let (cw, ch) = ((cx.1 - cx.0 + 1) as usize, (cy.1 - cy.0 + 1) as usize);
    let mut sub = OccupancyGrid::new(cw, ch, map.resolution_m(), map.origin_m(), Cell::Unknown);
    for x in 0..cw {
        for y in 0..ch {
            sub.set(x, y, map.get(x + cx.0 as usize, y + cy.0 as usize));
        }
    }
    // The crop's edges count as the outside, but no window cell's disc reaches them unless they
    // are the map's own edges.
    let fs = free_space(&sub, radius_vox, None);
    for x in wx.0..=wx.1 {
        for y in wy.0..=wy.1 {
            let c = fs.get((x - cx.0) as usize, (y - cy.0) as usize);
            out.set(x as usize, y as usize, c);
        }
    }
    set_free_at(&mut out, robot);
    Cow::Owned(out)
}

/// Marks free the cell of `p` (grid coordinates) — every cell it touches when it lies on a cell
/// boundary, so that any rounding of the position finds it free — if inside the grid.
pub(crate) fn set_free_at(grid: &mut OccupancyGrid, p: Point2<f64>) {
    for (x, y) in cells_under_disc(grid, p, 0.0) {
        grid.set(x, y, Cell::Free);
    }
}

/// Distance (voxels) from point `p` to the square of cell `c` (0 inside it).
fn point_square_distance(p: Point2<f64>, c: (i64, i64)) -> f64 {
    let dx = ((p.x - c.0 as f64).abs() - 0.5).max(0.0);
    let dy = ((p.y - c.1 as f64).abs() - 0.5).max(0.0);
    dx.hypot(dy)
}

/// Distance (voxels) from point `p` to the segment `a`–`b`.
fn point_segment_distance(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Whether segment `a`–`b` meets the square of cell `c` (Liang–Barsky clipping).
fn segment_meets_square(a: Point2<f64>, b: Point2<f64>, c: (i64, i64)) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p0, dp, lo, hi) in [
        (a.x, d.x, c.0 as f64 - 0.5, c.0 as f64 + 0.5),
        (a.y, d.y, c.1 as f64 - 0.5, c.1 as f64 + 0.5),
    ] {
        if dp == 0.0 {
            if p0 < lo || p0 > hi {
                return false;
            }
        } else {
            let (mut ta, mut tb) = ((lo - p0) / dp, (hi - p0) / dp);
            if ta > tb {
                std::mem::swap(&mut ta, &mut tb);
            }
            t0 = t0.max(ta);
            t1 = t1.min(tb);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// Distance (voxels) between segment `a`–`b` and the square of cell `c`: 0 when they meet, else
/// the nearest of the segment's ends to the square and the square's corners to the segment.
pub fn segment_square_distance(a: Point2<f64>, b: Point2<f64>, c: (i64, i64)) -> f64 {
    if segment_meets_square(a, b, c) {
        return 0.0;
    }
    let corners = [(-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5)]
        .map(|(ox, oy)| Point2::new(c.0 as f64 + ox, c.1 as f64 + oy));
    corners
        .iter()
        .map(|&k| point_segment_distance(k, a, b))
        .fold(
            point_square_distance(a, c).min(point_square_distance(b, c)),
            f64::min,
        )
}

/// Whether a disc of `radius_vox` (> 0) swept from `from` by `delta` (grid coordinates) stays clear
/// of every cell of `grid` for which `blocked` holds and of the outside of the grid. A cell the disc
/// only touches (distance = radius) is clear.
pub fn disc_sweep_clear(
    grid: &OccupancyGrid,
    from: Point2<f64>,
    delta: Vector2<f64>,
    radius_vox: f64,
    blocked: impl Fn(Cell) -> bool,
) -> bool {
    let to = from + delta;
    if !(from.x.is_finite() && from.y.is_finite() && to.x.is_finite() && to.y.is_finite()) {
        return false;
    }
    if radius_vox.is_nan() || radius_vox >= MAX_SWEEP_RADIUS_VOX {
        return false;
    }
    // A radius within the touch tolerance is a point: its centre's cells collide.
    let r = if radius_vox > TOUCH_TOLERANCE_VOX {
        radius_vox
    } else {
        0.0
    };
    // The disc at either end must stay inside the grid (the outside blocks); this also bounds the
    // cells visited below by the grid's size.
    let inside = |p: Point2<f64>| {
        p.x - r >= -0.5 - TOUCH_TOLERANCE_VOX
            && p.y - r >= -0.5 - TOUCH_TOLERANCE_VOX
            && p.x + r <= grid.size_x() as f64 - 0.5 + TOUCH_TOLERANCE_VOX
            && p.y + r <= grid.size_y() as f64 - 0.5 + TOUCH_TOLERANCE_VOX
    };
    if !(inside(from) && inside(to)) {
        return false;
    }
    let span = |a: f64, b: f64| {
        (
            (a.min(b) - r - 0.5).floor() as i64,
            (a.max(b) + r + 0.5).ceil() as i64,
        )
    };
    let (x0, x1) = span(from.x, to.x);
    let (y0, y1) = span(from.y, to.y);
    for cx in x0..=x1 {
        for cy in y0..=y1 {
            let bad = grid.get_checked(cx, cy).is_none_or(&blocked);
            if bad && segment_square_distance(from, to, (cx, cy)) < r - TOUCH_TOLERANCE_VOX {
                return false;
            }
            // A point robot (r = 0) collides with the cells its centre passes through.
            if bad && r == 0.0 && segment_meets_square(from, to, (cx, cy)) {
                return false;
            }
        }
    }
    true
}

/// Whether a disc of `radius_vox` at `at` overlaps no occupied cell of `truth` and stays inside it
/// (the collision rule for a robot standing still, e.g. at its start).
pub fn disc_clear_of_walls(truth: &OccupancyGrid, at: Point2<f64>, radius_vox: f64) -> bool {
    disc_sweep_clear(truth, at, Vector2::zeros(), radius_vox, |c| c != Cell::Free)
}

/// The cells whose squares a disc of `radius_vox` at `at` overlaps (inside the grid): where a robot
/// standing at `at` is, and what it knows is free because it stands there.
pub fn cells_under_disc(
    grid: &OccupancyGrid,
    at: Point2<f64>,
    radius_vox: f64,
) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    if !(at.x.is_finite() && at.y.is_finite() && radius_vox.is_finite()) {
        return out;
    }
    let r = radius_vox.max(0.0);
    let lo = |v: f64| (v - r - 0.5).floor().max(0.0) as usize;
    let hi = |v: f64, n: usize| ((v + r + 0.5).ceil().max(-1.0) as i64).min(n as i64 - 1);
    let (xh, yh) = (hi(at.x, grid.size_x()), hi(at.y, grid.size_y()));
    if xh < 0 || yh < 0 {
        return out;
    }
    for cx in lo(at.x)..=xh as usize {
        for cy in lo(at.y)..=yh as usize {
            let d = point_square_distance(at, (cx as i64, cy as i64));
            if d < r - TOUCH_TOLERANCE_VOX || (d == 0.0) {
                out.push((cx, cy));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frontier::tests::fixture;
    use rand::{Rng, SeedableRng};

    fn brute_force_clearance(
        map: &OccupancyGrid,
        p: Point2<f64>,
        bad: impl Fn(Cell) -> bool,
    ) -> f64 {
        let mut best = f64::INFINITY;
        for cx in -3..map.size_x() as i64 + 3 {
            for cy in -3..map.size_y() as i64 + 3 {
                if map.get_checked(cx, cy).is_none_or(&bad) {
                    best = best.min(point_square_distance(p, (cx, cy)));
                }
            }
        }
        best
    }

    fn random_map(rng: &mut impl Rng, n: usize) -> OccupancyGrid {
        let mut g = OccupancyGrid::new(n, n, 0.05, Point2::origin(), Cell::Free);
        for x in 0..n {
            for y in 0..n {
                let v: f64 = rng.gen();
                if v < 0.05 {
                    g.set(x, y, Cell::Occupied);
                } else if v < 0.08 {
                    g.set(x, y, Cell::Unknown);
                }
            }
        }
        g
    }

    #[test]
    fn one_cells_grow_offsets_are_the_cells_it_grows_into() {
        let n = 31;
        let mut one = vec![false; n * n];
        one[15 * n + 15] = true;
        for radius in [0.3, 1.0, 1.5, 2.0, 2.5, 3.5, 3.9, 5.8, 7.0] {
            let grown = grow(&one, n, n, radius, false);
            let mut want: Vec<(i64, i64)> = (0..n * n)
                .filter(|&i| grown[i])
                .map(|i| ((i / n) as i64 - 15, (i % n) as i64 - 15))
                .collect();
            let mut got = grow_offsets(radius);
            want.sort_unstable();
            got.sort_unstable();
            assert_eq!(got, want, "radius {radius}");
            assert!(got.len() > 1, "radius {radius}: more than the cell itself");
        }
    }

    #[test]
    fn radius_zero_is_the_map_itself() {
        let g = fixture("..#\n.?.\n...");
        assert!(matches!(free_space(&g, 0.0, None), Cow::Borrowed(_)));
    }

    #[test]
    fn every_point_of_a_free_cell_keeps_the_disc_clear_of_unknown_walls_and_the_edge() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for radius in [0.3, 0.5, 1.0, 1.45, 2.1, 3.0] {
            let map = random_map(&mut rng, 24);
            let fs = free_space(&map, radius, None);
            let mut free_cells = 0;
            for x in 0..24 {
                for y in 0..24 {
                    if fs.get(x, y) != Cell::Free {
                        continue;
                    }
                    free_cells += 1;
                    // The corners and edge midpoints (where a wrong reach or `<` shows first),
                    // the centre, and random points.
                    let fixed = [-0.5, 0.0, 0.5]
                        .into_iter()
                        .flat_map(|a| [-0.5, 0.0, 0.5].into_iter().map(move |b| (a, b)));
                    let random: Vec<(f64, f64)> = (0..8)
                        .map(|_| (rng.gen_range(-0.5..=0.5), rng.gen_range(-0.5..=0.5)))
                        .collect();
                    for (ox, oy) in fixed.chain(random) {
                        let p = Point2::new(x as f64 + ox, y as f64 + oy);
                        let d = brute_force_clearance(&map, p, |c| c != Cell::Free);
                        assert!(
                            d >= radius - 1e-9,
                            "r {radius}: {p:?} is {d} from a blocked cell"
                        );
                    }
                }
            }
            assert!(free_cells > 0, "r {radius}: the test must check some cell");
        }
    }

    #[test]
    fn a_cell_is_blocked_only_where_some_point_of_it_overlaps_a_blocked_cell() {
        // The converse: a blocked cell (other than by the map) has a point whose disc overlaps.
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        let radius = 1.45;
        let map = random_map(&mut rng, 20);
        let fs = free_space(&map, radius, None);
        for x in 0..20i64 {
            for y in 0..20i64 {
                if fs.get(x as usize, y as usize) == Cell::Free {
                    continue;
                }
                // The nearest blocked square to the cell's square is closer than the radius.
                let mut nearest = f64::INFINITY;
                for cx in -3..23i64 {
                    for cy in -3..23i64 {
                        if map.get_checked(cx, cy).is_none_or(|c| c != Cell::Free) {
                            nearest = nearest.min(square_gap(cx - x, cy - y));
                        }
                    }
                }
                assert!(
                    nearest < radius,
                    "({x}, {y}) blocked but {nearest} from the nearest"
                );
            }
        }
    }

    #[test]
    fn walls_win_over_unknown_and_the_robot_cell_is_free() {
        let g = fixture(
            "
            .......
            .......
            ...#...
            .......
            .......
            ",
        );
        let fs = free_space(&g, 0.6, Some(Point2::new(3.0, 3.0)));
        // Around the wall: occupied; at the edge: unknown; the robot's cell: free.
        let wall = g.cells().iter().position(|c| *c == Cell::Occupied).unwrap();
        let (wx, wy) = (wall / g.size_y(), wall % g.size_y());
        assert_eq!(fs.get(wx - 1, wy), Cell::Occupied);
        assert_eq!(fs.get(0, 0), Cell::Unknown);
        assert_eq!(fs.get(3, 3), Cell::Free);
        // Next to the wall and at the edge at once: the wall wins.
        let mut edge = g.clone();
        edge.set(1, 0, Cell::Occupied);
        assert_eq!(free_space(&edge, 0.6, None).get(0, 0), Cell::Occupied);
        // Two cells from the wall and from the edge is clear (square gap 1 ≥ 0.6): no more than
        // the disc's reach is blocked.
        let far = free_space(&g, 0.6, None);
        assert_eq!(far.get(wx, wy + 2), Cell::Free);
        assert_eq!(far.get(wx, wy - 2), Cell::Free);
        assert_eq!(far.get(wx - 1, wy - 1), Cell::Occupied);
    }

    #[test]
    fn the_local_window_is_the_free_space_inside_it_and_unknown_outside() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(10);
        let map = random_map(&mut rng, 40);
        let cases = [
            (1.3, (20.0, 20.0), 6),
            (2.1, (3.0, 36.0), 10),
            (0.7, (12.5, 7.5), 4),
            (1.8, (-5.0, 10.0), 3),
            (1.0, (20.0, 20.0), -1),
            (6.0, (39.0, 0.0), 2),
        ];
        for (radius, robot, half) in cases {
            let robot = Point2::new(robot.0, robot.1);
            let full = free_space(&map, radius, Some(robot));
            let local = local_free_space(&map, radius, robot, half);
            // The window: one cell more than asked around the rounded position.
            let h = half.max(0) + 1;
            let (rx, ry) = (robot.x.round() as i64, robot.y.round() as i64);
            for x in 0..40i64 {
                for y in 0..40i64 {
                    let inside = (x - rx).abs() <= h && (y - ry).abs() <= h;
                    let c = local.get(x as usize, y as usize);
                    if inside {
                        assert_eq!(
                            c,
                            full.get(x as usize, y as usize),
                            "r {radius} {robot:?} ({x}, {y})"
                        );
                    } else {
                        assert_eq!(
                            c,
                            Cell::Unknown,
                            "r {radius} {robot:?} ({x}, {y}) outside the window"
                        );
                    }
                }
            }
        }
        // On a cell boundary both cells the position touches are the robot's.
        let walled = map.like(Cell::Occupied);
        let both = local_free_space(&walled, 1.0, Point2::new(12.5, 7.0), 3);
        assert_eq!((both.get(12, 7), both.get(13, 7)), (Cell::Free, Cell::Free));
    }

    #[test]
    fn absurd_radii_neither_hang_nor_panic() {
        let g = fixture("....\n....\n....");
        let all_blocked = free_space(&g, f64::INFINITY, Some(Point2::new(1.0, 1.0)));
        assert_eq!(all_blocked.counts().free, 1, "only the robot's cell");
        assert_eq!(free_space(&g, 1e300, None).counts().free, 0);
        assert_eq!(free_space(&g, f64::NAN, None).counts().free, 0);
        assert!(!disc_sweep_clear(
            &g,
            Point2::new(1.0, 1.0),
            Vector2::zeros(),
            1e300,
            |_| false
        ));
        assert!(!disc_sweep_clear(
            &g,
            Point2::new(1.0, 1.0),
            Vector2::new(1e300, 0.0),
            0.5,
            |_| false
        ));
        // A radius within the touch tolerance is a point, not a pass through walls.
        let mut wall = g.clone();
        wall.set(1, 2, Cell::Occupied);
        assert!(!disc_sweep_clear(
            &wall,
            Point2::new(1.0, 0.0),
            Vector2::new(0.0, 3.0),
            1e-12,
            |c| c == Cell::Occupied
        ));
        assert!(
            local_free_space(&g, 2.0, Point2::new(f64::NAN, 1.0), 3)
                .counts()
                .free
                == 0
        );
    }

    #[test]
    fn a_sweep_is_clear_exactly_when_no_sample_of_it_comes_closer_than_the_radius() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let mut disagreements = 0;
        let mut blocked = 0;
        for _ in 0..300 {
            let map = random_map(&mut rng, 16);
            let radius = rng.gen_range(0.2..2.5);
            let from = Point2::new(rng.gen_range(2.0..14.0), rng.gen_range(2.0..14.0));
            let delta = Vector2::new(rng.gen_range(-6.0..6.0), rng.gen_range(-6.0..6.0));
            let fast = disc_sweep_clear(&map, from, delta, radius, |c| c == Cell::Occupied);
            let samples = 400;
            let slow_min = (0..=samples)
                .map(|i| {
                    let p = from + delta * (i as f64 / samples as f64);
                    brute_force_clearance(&map, p, |c| c == Cell::Occupied)
                })
                .fold(f64::INFINITY, f64::min);
            // Sampling may miss the closest approach by a little: only a wide margin disagrees.
            let slow = slow_min >= radius;
            if fast != slow && (slow_min - radius).abs() > 0.05 {
                disagreements += 1;
            }
            blocked += usize::from(!fast);
        }
        assert_eq!(disagreements, 0);
        assert!(
            blocked > 30 && blocked < 270,
            "{blocked}: both outcomes must occur"
        );
    }

    #[test]
    fn a_disc_does_not_fit_through_a_gap_narrower_than_itself() {
        // A wall at y = 4 with a gap of one cell at x = 4.
        let mut g = OccupancyGrid::new(9, 9, 0.05, Point2::origin(), Cell::Free);
        for x in 0..9 {
            if x != 4 {
                g.set(x, 4, Cell::Occupied);
            }
        }
        let from = Point2::new(4.0, 1.0);
        let through = Vector2::new(0.0, 6.0);
        assert!(disc_sweep_clear(&g, from, through, 0.0, |c| c == Cell::Occupied));
        assert!(disc_sweep_clear(&g, from, through, 0.5, |c| c == Cell::Occupied));
        assert!(!disc_sweep_clear(&g, from, through, 0.51, |c| c == Cell::Occupied));
        assert!(!disc_sweep_clear(
            &g,
            from,
            Vector2::new(1.0, 6.0),
            0.0,
            |c| c == Cell::Occupied
        ));
        // The outside of the grid blocks.
        assert!(!disc_sweep_clear(
            &g,
            Point2::new(0.5, 1.0),
            Vector2::zeros(),
            1.2,
            |_| false
        ));
        // Non-finite input never passes.
        assert!(!disc_sweep_clear(
            &g,
            from,
            Vector2::new(f64::NAN, 0.0),
            0.5,
            |_| false
        ));
    }

    #[test]
    fn the_cells_under_a_disc_are_those_it_overlaps() {
        let g = OccupancyGrid::new(10, 10, 0.05, Point2::origin(), Cell::Unknown);
        assert_eq!(
            cells_under_disc(&g, Point2::new(3.0, 3.0), 0.0),
            vec![(3, 3)]
        );
        let under = cells_under_disc(&g, Point2::new(3.0, 3.0), 2.1);
        // Centre row: 3 ± 2 (1.5 away < 2.1, 3 ± 3 is 2.5 away); (5, 5) is √(1.5² + 1.5²) = 2.12
        // away, (5, 4) 1.58.
        assert!(under.contains(&(5, 3)) && under.contains(&(1, 3)));
        assert!(!under.contains(&(6, 3)) && !under.contains(&(0, 3)));
        assert!(!under.contains(&(5, 5)) && under.contains(&(5, 4)));
        assert_eq!(under.len(), 5 * 5 - 4);
        assert!(cells_under_disc(&g, Point2::new(0.0, 0.0), 1.0)
            .iter()
            .all(|&(x, y)| x < 10 && y < 10));
        assert!(cells_under_disc(&g, Point2::new(f64::NAN, 0.0), 1.0).is_empty());
    }
}
